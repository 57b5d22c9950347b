"""Velocity estimator: from accelerometers, gyro and strokes to the control laws' velocities."""
import numpy as np

from mr_halfcar_ros.estimator import VelocityEstimator
from mr_halfcar_ros.params import load_controller_params, load_model_params
from mr_halfcar_ros.plant import PlantSimulator
from mr_halfcar_ros.road import BumpTrain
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
