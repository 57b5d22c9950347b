"""The compiled closed loop (offline/compiled_loop.py, accel/closed_loop.py: estimator, law, guard
and plant compiled per scenario) against the plain serial loop of run_batch: whole runs of every
built-in law, with noise-free and with noisy, biased sensors, the same bits on one and two
threads, and the same state and counters in the controller groups' objects afterwards
(rejected samples, blind commands, FxLMS resets). Laws without compiled rows, and replays, take
the other loops."""
import numba
import numpy as np
import pytest
from foreign_laws import Flaky
from helpers import assert_same_batch

from mr_halfcar_ros.accel.backend import make_runtime
from mr_halfcar_ros.control.fxlms import FxLMS
from mr_halfcar_ros.control.laws import MixedFxLMS, Skyhook
from mr_halfcar_ros.model.sensors import SensorModel
from mr_halfcar_ros.offline import batch
from mr_halfcar_ros.offline.batch import run_batch, sweep_scenarios
from mr_halfcar_ros.params import load_controller_params, load_model_params

MP = load_model_params()
CP = load_controller_params()
LAWS = ("passive", "skyhook", "skyhook2d_heave", "skyhook2d_pitch", "mixed_fxlms")
FREQS = np.linspace(1.0, 10.0, 17)
RECORD = ("z_s", "i_f", "i_r", "a_rf", "v_s")


def _run(loop, scenarios, dwell, threads=1, monkeypatch=None, **kw):
    """run_batch on `threads` numba threads; with monkeypatch: also the groups it ran."""
    if numba.config.NUMBA_NUM_THREADS < threads:
        pytest.skip(f"numba has {numba.config.NUMBA_NUM_THREADS} thread(s)")
    seen = []
    if monkeypatch is not None:
        real = batch.prepare
        monkeypatch.setattr(batch, "prepare", lambda *a, **k: seen.append(real(*a, **k))
                            or seen[-1])
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        result = run_batch(scenarios, MP, dwell=dwell, eval_window=dwell / 2, record=RECORD,
                           loop=loop, **kw)
    finally:
        numba.set_num_threads(before)
        if monkeypatch is not None:
            monkeypatch.undo()
    return (result, seen[-1][3]) if monkeypatch is not None else result


def test_every_built_in_law_gives_the_serial_loops_bits_on_one_and_two_threads():
    cps = [CP.replace(algorithm=a) for a in LAWS]
    cps += [CP.replace(algorithm=a, ideal_sensing=True) for a in ("mixed_fxlms", "skyhook")]
    sc = sweep_scenarios(cps, ["in", "anti"], FREQS)
    serial = _run("plain", sc, 0.3)
    for threads in (1, 2):
        assert_same_batch(serial, _run("compiled", sc, 0.3, threads))
    assert_same_batch(serial, _run(None, sc, 0.3, 2))        # None: the compiled loop applies
    fx = [j for j, s in enumerate(sc) if s.controller.algorithm == "mixed_fxlms"]
    assert np.ptp(serial.traces["i_r"][:, fx]) > 0.0          # FxLMS commanded something
    passive = [j for j, s in enumerate(sc) if s.controller.algorithm == "passive"]
    assert np.all(serial.traces["i_f"][1:, passive] == CP.passive_current)


def test_noisy_and_biased_sensors_give_the_serial_loops_bits():
    # more than one of the sensor model's noise chunks (1024 samples), and block boundaries
    noisy = load_model_params(overrides={"sensors": {
        "accel_noise_std": 0.05, "gyro_noise_std": 0.002, "stroke_noise_std": 1e-4,
        "accel_bias": 0.01, "stroke_bias": 2e-4, "seed": 11}})
    cps = [CP.replace(algorithm=a) for a in ("mixed_fxlms", "skyhook2d_heave", "passive")]
    cps.append(CP.replace(algorithm="skyhook", ideal_sensing=True))
    sc = sweep_scenarios(cps, ["in", "anti"], FREQS[:5])
    kw = dict(dwell=1.2, eval_window=0.6, record=RECORD)
    serial = run_batch(sc, noisy, loop="plain", **kw)
    for threads in (1, 2):
        if numba.config.NUMBA_NUM_THREADS < threads:
            continue
        numba.set_num_threads(threads)
        try:
            assert_same_batch(serial, run_batch(sc, noisy, loop="compiled", **kw))
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert_same_batch(serial, run_batch(sc, noisy, **kw))     # None: the compiled loop
    clean = run_batch(sc, MP, loop="plain", **kw)
    sensed = [j for j, s in enumerate(sc) if not s.controller.ideal_sensing]
    assert not np.array_equal(clean.traces["i_r"][:, sensed], serial.traces["i_r"][:, sensed])
    with pytest.raises(ValueError, match="noise-free sensors"):
        run_batch(sc, noisy, loop="pipelined", **kw)


def test_the_sensor_models_noise_rows_are_the_noise_its_readings_get():
    noisy = load_model_params(overrides={"sensors": {"accel_noise_std": 0.05, "seed": 3}})
    reads, rows = SensorModel(noisy, 3), SensorModel(noisy, 3)
    zero = np.zeros((3, 7))
    added = np.stack([reads.read(zero) for _ in range(2100)])     # three noise chunks
    drawn = np.concatenate([rows.noise_rows(n) for n in (700, 500, 900)])
    assert np.array_equal(added, drawn) and np.ptp(drawn) > 0.0


def test_rejected_samples_blind_commands_and_filter_resets_are_those_of_the_serial_loop(
        monkeypatch):
    # plausibility limits the run's own accelerations exceed (the body's specific force is g
    # plus its motion), a short sensor timeout, a weight limit the filter soon reaches
    faulty = CP.replace(max_acceleration=MP.vehicle.g + 0.3, sensor_timeout=2e-3,
                        fxlms_weight_limit=1.0)
    cps = [faulty.replace(algorithm=a) for a in ("mixed_fxlms", "skyhook", "passive")]
    sc = sweep_scenarios(cps, ["in", "anti"], np.linspace(6.0, 10.0, 9))
    serial, s_groups = _run("plain", sc, 0.4, monkeypatch=monkeypatch)
    fused, f_groups = _run("compiled", sc, 0.4, 2, monkeypatch=monkeypatch)
    assert_same_batch(serial, fused)
    for (_, s), (_, f) in zip(s_groups, f_groups):
        assert (f.rejected, f.blind_commands, f.unsafe_outputs, f.weight_resets) == (
            s.rejected, s.blind_commands, s.unsafe_outputs, s.weight_resets)
        assert np.array_equal(f.bad_run, s.bad_run)
        assert np.array_equal(f.estimator.state, s.estimator.state)
        assert np.array_equal(f.estimator.est, s.estimator.est)
    fx = next(rt for _, rt in s_groups if rt.cp.algorithm == "mixed_fxlms")
    assert fx.rejected > 0 and fx.blind_commands > 0 and fx.weight_resets > 0   # all happened
    f_fx = next(rt for _, rt in f_groups if rt.cp.algorithm == "mixed_fxlms")
    for name in ("h", "u", "r"):
        assert np.array_equal(getattr(f_fx.controller.fxlms, name),
                              getattr(fx.controller.fxlms, name)), name
    assert np.array_equal(f_fx.controller.fxlms.path.x, fx.controller.fxlms.path.x)
    held = fused.traces["i_f"][1:]
    assert np.any(held == faulty.failsafe_current)


class OwnSkyhook(Skyhook):
    """A Skyhook with a formula of its own: no compiled rows."""
    def desired_forces(self, est):
        return -2.0 * self.cp.g_f * est.v_sf, -2.0 * self.cp.g_r * est.v_sr


class CurrentSkyhook(Skyhook):
    """A Skyhook that computes currents itself (output 'current'): its own formula too."""
    output = "current"

    def currents(self, est):
        return np.full((self.n, 2), 0.9)


class OwnFilter(FxLMS):
    """An FxLMS whose output is its own."""
    def output(self, u):
        return 0.5 * super().output(u)


def test_laws_with_formulas_of_their_own_have_no_compiled_rows():
    kernels = make_runtime(CP, MP, 1).kernels
    assert make_runtime(CP.replace(algorithm="skyhook"), MP, 3).controller.compiled_rows()
    assert make_runtime(CP.replace(algorithm="skyhook"), MP, 3,
                        backend="numpy").controller.compiled_rows() is None
    for cls in (OwnSkyhook, CurrentSkyhook, Flaky):
        assert cls(CP, MP, 3, kernels).compiled_rows() is None, cls.__name__
        assert cls(CP, MP, 1, kernels).compiled_step() is None, cls.__name__
    law = Skyhook(CP, MP, 3, kernels)
    law.step = lambda est: np.zeros((3, 2))                  # a step of this object's own
    assert law.compiled_rows() is None and Skyhook(CP, MP, 3, kernels).compiled_rows()
    fx = MixedFxLMS(CP, MP, 3, kernels)
    assert fx.compiled_rows() is not None
    f = fx.fxlms
    fx.fxlms = OwnFilter(3, f.taps, f.mu, f.leakage, f.zeta, f.path, f.weight_limit, kernels)
    assert fx.compiled_rows() is None


def test_a_current_law_subclass_in_a_batch_gives_its_own_currents(monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, "own_laws_for_batch", sys.modules[__name__])
    sc = sweep_scenarios([CP.replace(algorithm="own_laws_for_batch:CurrentSkyhook")], ["in"],
                         FREQS[:3])
    result = _run(None, sc, 0.02)
    assert np.all(result.traces["i_f"][1:] == 0.9)          # its currents, not Skyhook's
    assert_same_batch(result, _run("plain", sc, 0.02))


def test_a_batch_needs_a_sample_in_its_dwell_and_its_evaluation_window():
    sc = sweep_scenarios([CP.replace(algorithm="skyhook")], ["in"], FREQS[:2])
    for dwell, window in ((0.0004, 0.0004), (0.01, 0.0004)):
        with pytest.raises(ValueError, match="at least one sample each"):
            run_batch(sc, MP, dwell=dwell, eval_window=window)


def test_a_plug_in_law_or_a_replay_takes_the_other_loops():
    sc = sweep_scenarios([CP.replace(algorithm="foreign_laws:Flaky"),
                          CP.replace(algorithm="skyhook")], ["in"], FREQS)
    with pytest.raises(ValueError, match="compiled rows"):
        _run("compiled", sc, 0.05)
    assert_same_batch(_run(None, sc, 0.05), _run("plain", sc, 0.05))
    replay = np.full((50, len(sc), 2), 0.4)
    with pytest.raises(ValueError, match="no replay"):
        _run("compiled", sc, 0.05, replay=replay)
    with pytest.raises(ValueError, match="loop must be one of"):
        _run("fused", sc, 0.05)
