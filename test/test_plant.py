"""Half-car plant (eq. 1-5): rest, linear model, integrator convergence, backends, sensors."""
import numpy as np
import pytest

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.model.halfcar import N_STATE, HalfCarModel, half_car_rhs, plant_constants
from mr_halfcar_ros.model.linear import linear_model
from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.offline.batch import run_batch, sweep_scenarios
from mr_halfcar_ros.params import load_controller_params, load_model_params

MP = load_model_params()
CP = load_controller_params()


def test_at_rest_on_a_flat_road_it_stays_exactly_at_rest():
    # the bump train is flat before t = 0: step from t = -2 s to -1 s with the dampers energised
    road = BumpTrain([2.0, 5.0], [False, True], 0.3)
    for backend in ("numpy", "numba"):
        model = HalfCarModel(MP, kernels_for(backend))
        x = np.zeros((2, N_STATE))
        for k in range(1000):
            x = model.step(x, -2.0 + k * 1e-3, 1e-3, 4, road, np.full((2, 2), 0.8))
        assert np.all(x == 0.0), backend


def test_linear_model_eq_13_15_is_the_jacobian_of_the_equations_of_motion():
    # Independent path: differentiate half_car_rhs numerically (MR dampers removed, F* as the
    # input) and map it to the coordinates of eq. 11.
    P = plant_constants(MP)._replace(k_bw=0.0)
    def f(q, F):            # q = [z_s, phi, z_uf, z_ur, v_s, w_s, v_uf, v_ur], F = [F_f, F_r]
        s = np.concatenate([q, [0.0, 0.0], F]).reshape(-1, 1)
        out = np.empty_like(s)
        half_car_rhs(s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, P, out)
        return out[:8, 0]
    v = MP.vehicle
    # x (eq. 11) = T q with the road at zero
    T = np.zeros((8, 8))
    T[0, 2] = 1                                    # z_uf - z_rf
    T[1, 6] = 1                                    # v_uf
    T[2, 3] = 1                                    # z_ur - z_rr
    T[3, 7] = 1                                    # v_ur
    T[4, [0, 1, 2]] = [1, -v.L_f, -1]              # z_sf - z_uf
    T[5, [0, 1, 3]] = [1, v.L_r, -1]               # z_sr - z_ur
    T[6, 4] = 1                                    # v_s
    T[7, 5] = 1                                    # w_s
    h = 1e-6
    J = np.column_stack([(f(h * e, np.zeros(2)) - f(-h * e, np.zeros(2))) / (2 * h)
                         for e in np.eye(8)])
    JF = np.column_stack([(f(np.zeros(8), h * e) - f(np.zeros(8), -h * e)) / (2 * h)
                          for e in np.eye(2)])
    A, B_F, _ = linear_model(v)
    Ti = np.linalg.inv(T)
    assert np.allclose(T @ J @ Ti, A, rtol=1e-6, atol=1e-6 * np.abs(A).max())
    assert np.allclose(T @ JF, B_F, rtol=1e-6, atol=1e-9)


def test_linear_heave_and_pitch_modes_match_the_simulated_passive_resonances():
    A, _, _ = linear_model(MP.vehicle)
    lam, vec = np.linalg.eig(A)
    # the heave and pitch modes are those whose eigenvector is largest in v_s and in w_s (eq. 11)
    f_n = {name: abs(lam[np.argmax(np.abs(vec[j]) * (lam.imag > 0))]) / (2 * np.pi)
           for name, j in (("heave", 6), ("pitch", 7))}
    freqs = np.round(np.arange(1.0, 6.01, 0.1), 1)
    res = run_batch(sweep_scenarios([CP.replace(algorithm="passive")], ["in", "anti"], freqs), MP,
                    dwell=6.0, eval_window=3.0)
    n = freqs.size
    f_heave = freqs[np.argmax(res.T["T_vs"][:n])]
    f_pitch = freqs[np.argmax(res.T["T_ws"][n:])]
    # the MR dampers at 0 A add damping and a little hysteretic stiffness: peaks near the modes
    assert f_heave == pytest.approx(f_n["heave"], rel=0.1)
    assert f_pitch == pytest.approx(f_n["pitch"], rel=0.2)
    assert 1.8 <= f_heave <= 2.4          # paper, Section 4
    assert 4.3 <= f_pitch <= 5.2          # paper: pitch differs most at 4.8 Hz


def test_halving_the_substep_changes_transmissibility_by_less_than_0_1_percent():
    # Integration accuracy, under the very current histories the controllers command: each
    # closed-loop run's i_f, i_r are replayed open loop with half the substep. (Closed loop, the
    # sign(z_mr) switch of eq. 6-7 makes T near the resonances sensitive to any perturbation at
    # the percent level, substep or sensor noise alike; see README "Numerical notes".)
    default = MP.timing.substeps
    fine = load_model_params(overrides={"timing": {"substeps": 2 * default}})
    ctrls = [CP.replace(algorithm=a)
             for a in ("passive", "skyhook", "skyhook2d_pitch", "mixed_fxlms")]
    ctrls += [CP.replace(algorithm="passive", passive_current=i) for i in (0.6, 1.33)]
    sc = sweep_scenarios(ctrls, ["in", "anti"], [2.0, 3.3, 4.8, 9.0])
    closed = run_batch(sc, MP, dwell=4.0, eval_window=2.0, record=("i_f", "i_r"))
    held = np.stack([closed.traces["i_f"], closed.traces["i_r"]], axis=-1)
    currents = np.concatenate([held[1:], held[-1:]])     # truth at k holds the period before k
    same = run_batch(sc, MP, dwell=4.0, eval_window=2.0, replay=currents)
    halved = run_batch(sc, fine, dwell=4.0, eval_window=2.0, replay=currents)
    for name in closed.T:
        assert np.array_equal(same.T[name], closed.T[name])      # the replay is exact
        assert np.max(np.abs(halved.T[name] / closed.T[name] - 1)) < 1e-3, name


def test_compiled_and_numpy_backends_agree():
    rng = np.random.default_rng(1)
    N = 40
    road = BumpTrain(np.linspace(1, 10, N), np.arange(N) % 2 == 0, 0.3)
    x = rng.normal(size=(N, N_STATE)) * 1e-2
    x[:, 8:10] *= 0.1
    x[:, 10:] *= 1e3
    cur = rng.uniform(0, 1.33, (N, 2))
    a = HalfCarModel(MP, kernels_for("numba")).step(x, 0.3, 1e-3, 4, road, cur)
    b = HalfCarModel(MP, kernels_for("numpy")).step(x, 0.3, 1e-3, 4, road, cur)
    assert np.allclose(a, b, rtol=1e-13, atol=1e-15)


def test_sensors_read_specific_force_and_stroke_consistent_with_the_truth():
    plant = PlantSimulator(MP, BumpTrain([3.0], [True], 0.3))
    for k in range(400):
        readings, truth = plant.sample()
        if k == 0:   # at rest: accelerometers read +g, gyro and strokes zero
            assert readings.acc_body_f[0] == readings.acc_axle_r[0] == MP.vehicle.g
            assert readings.gyro_pitch[0] == readings.stroke_f[0] == 0.0
        plant.apply_currents(np.array([[0.3, 0.6]]))
        plant.advance()
    v = MP.vehicle
    assert readings.acc_body_f[0] == pytest.approx(truth.a_s[0] - v.L_f * truth.eps_s[0] + v.g)
    assert readings.acc_body_r[0] == pytest.approx(truth.a_s[0] + v.L_r * truth.eps_s[0] + v.g)
    assert readings.gyro_pitch[0] == truth.w_s[0]
    assert (readings.stroke_f[0], readings.stroke_r[0]) == (truth.z_mr_f[0], truth.z_mr_r[0])
    # eq. 2 and the damper projection (docs/model.md, "Damper kinematics")
    v_sf = truth.v_s[0] - v.L_f * truth.w_s[0]
    assert truth.v_mr_f[0] == pytest.approx((v_sf - truth.v_uf[0]) * v.sin_f)


def test_sensor_noise_is_seeded_per_scenario():
    noisy = load_model_params(overrides={"sensors": {"accel_noise_std": 0.1, "gyro_bias": 0.01}})
    def run(ids):
        road = BumpTrain(np.full(len(ids), 2.0), np.zeros(len(ids), bool), 0.3)
        plant = PlantSimulator(noisy, road, scenario_ids=np.array(ids))
        return np.array([plant.sample()[0].as_matrix() for _ in range(5)])
    both = run([0, 1])
    assert np.array_equal(both[:, 1], run([1])[:, 0])            # same seed: same stream
    assert not np.allclose(both[:, 0], both[:, 1])                # different seeds: different
    assert np.all(both[:, :, 2] == 0.01)                          # gyro: bias only at rest


def test_commands_outside_the_range_are_clipped_and_counted():
    plant = PlantSimulator(MP, BumpTrain([2.0], [False], 0.3))
    plant.apply_currents(np.array([[0.5, 0.7]]))
    assert plant.apply_currents(np.array([[np.nan, 2.0]])) == 2
    assert np.array_equal(plant.currents, [[0.5, 1.33]])           # NaN holds, 2 A clipped
    assert plant.apply_currents(np.array([[-1.0, 1.0]])) == 1
    assert np.array_equal(plant.currents, [[0.0, 1.0]])
    assert plant.clipped[0] == 3


def test_compiled_and_numpy_samples_agree_and_follow_the_field_order():
    from mr_halfcar_ros.model.halfcar import N_READINGS, N_TRUTH
    from mr_halfcar_ros.signals import GroundTruth, SensorReadings
    assert (N_TRUTH, N_READINGS) == (len(GroundTruth.names()), len(SensorReadings.names()))
    rng = np.random.default_rng(2)
    N = 30
    road = BumpTrain(np.linspace(1, 10, N), np.arange(N) % 2 == 0, 0.3)
    x = rng.normal(size=(N, N_STATE)) * 1e-2
    cur = rng.uniform(0, 1.33, (N, 2))
    t1, c1 = HalfCarModel(MP, kernels_for("numba")).sample(x, 0.7, road, cur)
    t2, c2 = HalfCarModel(MP, kernels_for("numpy")).sample(x, 0.7, road, cur)
    assert np.array_equal(t1, t2) and np.array_equal(c1, c2)
    truth = GroundTruth.from_matrix(t1)
    assert np.array_equal(truth.v_s, x[:, 4]) and np.array_equal(truth.F_r, x[:, 11])
    assert np.array_equal(truth.i_r, cur[:, 1])
    r = road.profile(0.7)
    assert np.allclose(truth.a_rr, r.a_rr) and np.allclose(truth.v_rr, r.v_rr)


def test_chunked_parallel_kernels_give_the_serial_numbers_bit_for_bit():
    # large batches run the plant kernels in chunks on numba's threads; a scenario's arithmetic
    # must not depend on which chunk (or thread) it lands in
    from mr_halfcar_ros.accel import kernels
    rng = np.random.default_rng(8)
    N = 301
    road = BumpTrain(np.linspace(1, 10, N), np.arange(N) % 3 == 0, 0.3)
    x = rng.normal(size=(N, N_STATE)) * 1e-2
    cur = rng.uniform(0, 1.33, (N, 2))
    polys = np.array([MP.bouc_wen.alpha_poly, MP.bouc_wen.c_poly], dtype=float)
    P = plant_constants(MP)
    args = (x, 0.25, 1e-3, 4, road.kernel_args, cur, polys, P)
    serial = kernels._step_loop(*args)
    assert np.array_equal(kernels.step(*args), serial)   # as HalfCarModel calls it
    for n_chunks in (2, 3):
        assert np.array_equal(kernels._step_chunks(*args, n_chunks), serial)
        t_c, r_c = kernels._sample_chunks(x, 0.25, road.kernel_args, cur, P, 9.81, n_chunks)
        t_s, r_s = kernels._sample_loop(x, 0.25, road.kernel_args, cur, P, 9.81)
        assert np.array_equal(t_c, t_s) and np.array_equal(r_c, r_s)
    assert not np.array_equal(serial, x)                 # it did integrate


def test_pinned_entries_give_the_dispatchers_numbers_and_follow_the_road_and_n():
    # one scenario (the nodes') runs step and sample through their compiled entry points
    # (mr_halfcar_ros/entry.py), looked up again for a new road or N; arrays the entries were
    # not compiled for (not 2-D C-contiguous) go through the dispatcher. Same numbers always.
    from mr_halfcar_ros.accel import kernels
    from mr_halfcar_ros.model.track import TrackRoad
    rng = np.random.default_rng(3)
    model = HalfCarModel(MP, kernels_for("numba"))
    polys = np.array([MP.bouc_wen.alpha_poly, MP.bouc_wen.c_poly], dtype=float)
    P = plant_constants(MP)
    n_pts = 200
    tz = np.cumsum(rng.normal(size=(2, n_pts)), axis=1) * 1e-3
    roads = [BumpTrain([3.0], [False], 0.3),
             TrackRoad(tz, np.gradient(tz, axis=1) / 0.05, 0.05, [1], [1.0], [20.0], 2.5),
             BumpTrain([2.0, 7.0, 4.0], [False, True, False], 0.3)]
    for road in roads:
        x = rng.normal(size=(road.n, N_STATE)) * 1e-2
        cur = rng.uniform(0, 1.33, (road.n, 2))
        t = 0.25
        a = model.step(x, t, 1e-3, 4, road, cur)
        assert model._pinned[0] is road.kernel_args and model._pinned[1] == road.n
        assert model._pinned[2] is not None and model._pinned[2][0] is not kernels._step_loop
        assert np.array_equal(a, kernels._step_loop(x, t, 1e-3, 4, road.kernel_args, cur,
                                                    polys, P))
        truth, clean = model.sample(a, t + 1e-3, road, cur)
        t_s, r_s = kernels._sample_loop(a, t + 1e-3, road.kernel_args, cur, P, MP.vehicle.g)
        assert np.array_equal(truth, t_s) and np.array_equal(clean, r_s)
        assert not np.array_equal(a, x)                        # it did integrate
        # a Fortran-ordered state and a strided command: the dispatcher, the same numbers
        x_f, cur_s = np.asfortranarray(x), np.repeat(cur, 2, axis=1)[:, ::2]
        assert not x_f.flags.c_contiguous or road.n == 1
        assert np.array_equal(model.step(x_f, t, 1e-3, 4, road, cur_s), a)
        assert np.array_equal(model.sample(a, t + 1e-3, road, cur_s)[0], truth)


def test_currents_of_another_shape_are_refused_with_a_clear_error():
    # the compiled kernels read currents as (N, 2): anything else is an error at the door
    sim = PlantSimulator(MP, BumpTrain([2.0], [False], 0.3), kernels=kernels_for("numba"))
    for bad in (np.zeros(2), np.zeros((2, 2)), np.zeros((1, 3))):
        with pytest.raises(ValueError, match=r"expected \(1, 2\)"):
            sim.apply_currents(bad)
    assert sim.apply_currents([[0.5, 3.0]]) == 1          # a list is fine; 3 A is clipped
    assert sim.currents.tolist() == [[0.5, MP.bouc_wen.i_max]]


@pytest.mark.parametrize("reuse", [False, True])
def test_advance_samples_in_the_same_call_and_gives_the_two_calls_numbers(reuse):
    # one scenario (the nodes'): advance() steps and samples in one compiled call; the sample
    # is what step() then sample() give, bit for bit, and a command set after advance() is
    # sampled with (the cached sample is not used then); with reuse_outputs (the plant node's)
    # into two sets of buffers in turn, the same numbers
    road = BumpTrain([3.0], [False], 0.3)
    sim = PlantSimulator(MP, road, kernels=kernels_for("numba"), reuse_outputs=reuse)
    model = HalfCarModel(MP, kernels_for("numba"))
    rng = np.random.default_rng(5)
    x, cur = np.zeros((1, N_STATE)), np.zeros((1, 2))
    misses = []                             # the samples not taken from advance()'s call
    sample = sim.model.sample
    sim.model.sample = lambda *a, **kw: misses.append(sim.k) or sample(*a, **kw)
    for k in range(600):
        readings, truth = sim.sample_arrays()
        t_ref, r_ref = model.sample(x, k * 1e-3, road, cur)
        assert np.array_equal(truth, t_ref) and np.array_equal(readings, r_ref), k
        if k % 2 == 0:
            cur = rng.uniform(0.0, MP.bouc_wen.i_max, (1, 2))
            sim.apply_currents(cur)
        sim.advance()
        x = model.step(x, k * 1e-3, 1e-3, MP.timing.substeps, road, cur)
        assert np.array_equal(sim.x, x), k
        if k % 7 == 3:                      # a command between advance and the next sample
            cur = rng.uniform(0.0, MP.bouc_wen.i_max, (1, 2))
            sim.apply_currents(cur)
    # the first sample, and each one after a command set between advance and sample
    assert misses == [0] + [k + 1 for k in range(600) if k % 7 == 3 and k + 1 < 600]
    assert np.abs(x).max() > 1e-4           # the bumps moved the car
    states = [sim.x]
    for _ in range(4):
        sim.advance()
        states.append(sim.x)
    # reuse: the state is written into two arrays in turn (never over the one it starts from)
    assert len({id(a) for a in states}) == (2 if reuse else 5)
    assert all(a is not b for a, b in zip(states, states[1:]))
