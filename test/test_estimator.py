"""Velocity estimator: from accelerometers, gyro and strokes to the control laws' velocities."""
import numpy as np

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.control.estimator import VelocityEstimator
from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.params import load_controller_params, load_model_params
from mr_halfcar_ros.signals import Estimates


def run(mp, freq=2.0, antiphase=False, seconds=6.0, cur=0.4):
    cp = load_controller_params()
    plant = PlantSimulator(mp, BumpTrain([freq], [antiphase], mp.road.amplitude))
    est = VelocityEstimator(mp, cp, 1)
    n = int(seconds / mp.timing.dt)
    E, T = np.empty((n, len(Estimates.names()))), np.empty((n, len(Estimates.names())))
    for k in range(n):
        readings, truth = plant.sample()
        est.update(readings)
        E[k] = est.estimates.as_matrix()[0]
        T[k] = Estimates.from_truth(truth).as_matrix()[0]
        plant.apply_currents(np.full((1, 2), cur))
        plant.advance()
    return E, T


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_noise_free_estimates_track_the_true_velocities():
    mp = load_model_params()
    for freq, anti in ((2.0, False), (4.8, True)):
        E, T = run(mp, freq, anti)
        tail = slice(3000, None)
        for j, name in enumerate(Estimates.names()):
            err = rms(E[tail, j] - T[tail, j]) / rms(T[tail, j])
            # pitch rate and strokes are measured; the stroke observer's v_mr is near exact; the
            # leaky integrator's phase lead costs a few % on the absolute velocities at 2 Hz
            limit = {"w_s": 1e-12, "z_mr_f": 1e-12, "z_mr_r": 1e-12}.get(name, 0.1)
            assert err < limit, (freq, name, err)
            if name.startswith("v_mr"):
                assert err < 0.02, (freq, name, err)


def test_accelerometer_bias_gives_a_bounded_velocity_offset_not_a_drift():
    # The estimator is linear and the plant runs open loop here, so the biased minus the unbiased
    # estimate is the leaky integrator's response to a constant: d_k = lambda d_(k-1) + dt b,
    # which settles at dt b / (1 - lambda) ~ b / (2 pi f_hp) instead of growing like b t.
    b = 0.05
    clean = load_model_params()
    biased = load_model_params(overrides={"sensors": {"accel_bias": b}})
    E0, _ = run(clean, seconds=20.0)
    E1, _ = run(biased, seconds=20.0)
    cp = load_controller_params()
    dt = clean.timing.dt
    lam = np.exp(-2 * np.pi * cp.estimator_f_hp * dt)
    k = np.arange(1, E0.shape[0] + 1)
    expected = dt * b * (1 - lam ** k) / (1 - lam)
    d = E1[:, Estimates.names().index("v_s")] - E0[:, Estimates.names().index("v_s")]
    assert np.allclose(d, expected, rtol=1e-6, atol=1e-12)
    assert np.max(np.abs(d)) < dt * b / (1 - lam)
    # the same bias on body and axle accelerometers cancels in the stroke observers
    j = Estimates.names().index("v_mr_f")
    assert np.max(np.abs(E1[:, j] - E0[:, j])) < 1e-9


def _noisy_readings(n_samples=600, n=3):
    """Readings of n plant scenarios with sensor noise and a few implausible samples mixed in."""
    mp = load_model_params()
    plant = PlantSimulator(mp, BumpTrain([2.0, 4.8, 7.0][:n], [False, True, False][:n],
                                         mp.road.amplitude))
    rows = []
    for _ in range(n_samples):
        readings, _ = plant.sample_arrays()
        rows.append(readings.copy())
        plant.apply_currents(np.full((n, 2), 0.4))
        plant.advance()
    rows = np.array(rows)
    rows[100, 1, 0] = np.nan          # scenario 1 glitches here and there
    rows[101, 1, 5] = 0.5             # beyond the damper travel
    rows[300, :, 2] = np.inf          # every gyro at once
    rows[0, 2, 6] = np.nan            # scenario 2's very first sample is rejected
    return mp, rows


def test_compiled_and_numpy_estimators_agree_bit_for_bit():
    # the same source (estimator_update, readings_plausible) on rows and compiled per scenario:
    # pure arithmetic, so the states must be identical, rejected samples included
    mp, rows = _noisy_readings()
    cp = load_controller_params()
    a = VelocityEstimator(mp, cp, 3, kernels_for("numba"))
    b = VelocityEstimator(mp, cp, 3, kernels_for("numpy"))
    rejected = 0
    for k, m in enumerate(rows):
        if k == 400:                            # scenario 0 starts afresh mid-run
            for est in (a, b):
                est.reset(np.array([True, False, False]))
        va, vb = a.update(m), b.update(m)
        assert np.array_equal(va, vb)
        assert np.array_equal(a.state, b.state)
        assert np.array_equal(a.est, b.est)
        rejected += int((~va).sum())
        if k == 0:                              # a rejected first sample does not start it
            assert a.state[2, -1] == 0.0 and a.state[0, -1] == 1.0
    assert rejected == 6                       # the glitches: 1 + 1 + 1 + 3 scenario-samples
    assert np.all(np.isfinite(a.est))


def test_a_scenario_estimates_the_same_alone_and_in_a_batch():
    mp, rows = _noisy_readings()
    cp = load_controller_params()
    batch, single = VelocityEstimator(mp, cp, 3), VelocityEstimator(mp, cp, 1)
    for m in rows:
        batch.update(m)
        single.update(m[1:2])
        assert np.array_equal(batch.est[1], single.est[0])


def test_compiled_and_numpy_controller_runtimes_agree_open_loop():
    # the whole controller (estimator, each law, inverse tanh, output guard) on the same
    # recorded readings: the estimates are identical, the commands agree to the last bits of
    # tanh (numpy's vectorised tanh and the C library's may differ by one ulp)
    from mr_halfcar_ros.control.runtime import ControllerRuntime
    from mr_halfcar_ros.params import ALGORITHMS
    mp, rows = _noisy_readings()
    for algorithm in ALGORITHMS:
        cp = load_controller_params().replace(algorithm=algorithm)
        a = ControllerRuntime(cp, mp, 3, kernels_for("numba"))
        b = ControllerRuntime(cp, mp, 3, kernels_for("numpy"))
        n_cmd = 0
        for k, m in enumerate(rows):
            oa, ob = a.on_sample(k, m), b.on_sample(k, m)
            assert (oa is None) == (ob is None)
            if oa is not None:
                assert np.allclose(oa, ob, rtol=1e-9, atol=1e-9), (algorithm, k)
                n_cmd += 1
        assert np.array_equal(a.estimator.state, b.estimator.state)
        assert n_cmd == len(rows) // mp.timing.control_every and a.rejected == b.rejected == 6
