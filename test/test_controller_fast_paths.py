"""The controller node's one-scenario fast paths (issue 15: Python work per sample) agree bit for
bit with the general paths they shortcut: ControllerRuntime.on_values (7 floats, its own buffer,
the estimator's compiled entry called directly) with on_sample on a SensorReadings record, for
every law and both backends, through rejected and blind samples; on_truth_values (the truth row
as floats) with on_sample on a GroundTruth, in closed loop; safe_currents' float path with
its numpy path; the one-scenario Estimates with Estimates.from_matrix; the codecs' one-struct
decode with a field by field read of the message."""
import math
import struct

import numpy as np
import pytest
from helpers import plant_readings
from hypothesis import given, settings
from hypothesis import strategies as st

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.control.estimator import VelocityEstimator
from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.control.safety import safe_currents
from mr_halfcar_ros.entry import compiled_entry
from mr_halfcar_ros.nodes import codec
from mr_halfcar_ros.params import ALGORITHMS, load_controller_params, load_model_params
from mr_halfcar_ros.signals import Estimates, GroundTruth, SensorReadings

MP = load_model_params()
ROWS = plant_readings(400)


def _glitched() -> list[list[float]]:
    """The plant's readings with implausible samples: single ones, and a run longer than
    sensor_timeout (blind: the fail-safe current) that ends."""
    rows = [list(map(float, r)) for r in ROWS]
    rows[50][0] = math.nan
    rows[51][5] = 0.5                                  # beyond the damper travel
    rows[120][2] = math.inf
    for k in range(200, 200 + int(load_controller_params().sensor_timeout / MP.timing.dt) + 5):
        rows[k][3] = -math.inf
    return rows


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_on_values_equals_on_sample_bit_for_bit(algorithm, backend):
    cp = load_controller_params().replace(algorithm=algorithm)
    a = ControllerRuntime(cp, MP, 1, kernels_for(backend), contain=True)
    b = ControllerRuntime(cp, MP, 1, kernels_for(backend), contain=True)
    n_cmd = 0
    for k, row in enumerate(_glitched()):
        oa = a.on_values(k, row)
        ob = b.on_sample(k, SensorReadings.from_matrix(np.array([row])))
        assert (oa is None) == (ob is None)
        if oa is not None:
            assert oa.shape == (1, 2) and oa.tobytes() == ob.tobytes(), (k, oa, ob)
            n_cmd += 1
        assert a.estimator.state.tobytes() == b.estimator.state.tobytes(), k
        assert (a.rejected, a.bad_run.tolist()) == (b.rejected, b.bad_run.tolist()), k
    assert n_cmd == len(ROWS) // MP.timing.control_every
    assert a.blind_commands == b.blind_commands > 0 and a.rejected == b.rejected > 3


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_on_truth_values_equals_on_sample_with_the_truth(algorithm):
    from mr_halfcar_ros.model.plant import PlantSimulator
    from mr_halfcar_ros.model.road import BumpTrain
    cp = load_controller_params().replace(algorithm=algorithm, ideal_sensing=True)
    a = ControllerRuntime(cp, MP, 1, kernels_for("numba"), contain=True)
    b = ControllerRuntime(cp, MP, 1, kernels_for("numba"), contain=True)
    plant = PlantSimulator(MP, BumpTrain([2.0], [False], MP.road.amplitude))
    n_cmd = 0
    for k in range(300):
        _, truth = plant.sample_arrays()
        oa = a.on_truth_values(k, truth[0].tolist())
        ob = b.on_sample(k, None, GroundTruth.from_matrix(truth.copy()))
        assert (oa is None) == (ob is None)
        if oa is not None:
            assert oa.tobytes() == ob.tobytes(), k
            plant.apply_currents(oa)
            n_cmd += 1
        plant.advance()
    assert n_cmd == 300 // MP.timing.control_every


def test_on_values_is_one_scenario_only():
    rt = ControllerRuntime(load_controller_params(), MP, 2, kernels_for("numpy"))
    with pytest.raises(ValueError, match="one scenario"):
        rt.on_values(0, ROWS[0].tolist())


def test_the_estimators_compiled_entry_is_the_kernel_of_those_types():
    kernels = kernels_for("numba")
    est = VelocityEstimator(MP, load_controller_params(), 1, kernels)
    m = np.array([ROWS[0]])
    est.update_checked(m)
    entry = est._entry
    assert entry is not None and entry is not kernels.estimator_step
    # a later parameter set (other constants) resolves its own entry again
    est.set_params(load_controller_params().replace(estimator_f_obs=20.0))
    assert est._entry is None
    est.update_checked(m)
    assert est._entry is not None
    # a callable that is no numba dispatcher is kept as it is
    assert compiled_entry(len, ([1],)) is len


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from([-1.0, -0.0, 0.0, 0.3, 1.0, 2.0, 2.5, math.nan, math.inf,
                                 -math.inf, 1e-300, 1.9999999]), min_size=1, max_size=20))
def test_safe_currents_float_path_equals_the_numpy_path(values):
    i_max, fs = 2.0, 0.4
    out = np.array(values).reshape(-1, 1) if len(values) % 2 else np.array(values).reshape(-1, 2)
    got = safe_currents(out, i_max, fs)
    want = (out if np.all((out >= 0.0) & (out <= i_max)) else
            np.clip(np.where(np.isfinite(out), out, fs), 0.0, i_max))
    assert (got is out) == (want is out)
    assert got.tobytes() == want.tobytes()


def test_one_scenario_estimates_equal_from_matrix():
    est = VelocityEstimator(MP, load_controller_params(), 1, kernels_for("numba"))
    for row in ROWS[:50]:
        est.update(np.array([row]))
    got, want = est.estimates, Estimates.from_matrix(est.est.copy())
    for name in Estimates.names():
        g, w = getattr(got, name), getattr(want, name)
        assert g.shape == w.shape == (1,) and g.tobytes() == w.tobytes()
        assert g.flags.c_contiguous and g.base is not est.est and w.base is not est.est
    est.update(np.array([ROWS[50]]))           # a copy: later samples do not change it
    assert got.v_s.tobytes() == want.v_s.tobytes()


KEYS = list(SENSOR_TOPICS) + [k for k, t in load_contract().topics.items()
                              if t.type == "sensor_msgs/msg/JointState"]


@pytest.mark.parametrize("key", KEYS)
def test_one_struct_decode_reads_each_field_at_its_offset(key):
    c = codec.codec(key)
    rng = np.random.default_rng(3)
    for stamp in (0, 999_999_999, 1_797_331_809_557_497_456):
        values = rng.normal(size=c.n) * 10.0 ** rng.integers(-5, 5, size=c.n)
        data = c.encode(stamp, values)
        sec, nsec = struct.unpack_from("<iI", data, 4)
        by_field = tuple(struct.unpack_from("<d", data, o)[0] for o in c.offsets)
        assert c.decode(data) == (sec * 1_000_000_000 + nsec, by_field)
        assert by_field == tuple(values.tolist())
        # another frame_id of the same length: not the template's layout, decoded in full
        other = bytearray(data)
        other[16] ^= 0x01
        msg = codec.deserialize_message(bytes(other), c.cls)
        assert msg.header.frame_id != c.topic.frame_id
        assert c.decode(bytes(other)) == (stamp, by_field)


@pytest.mark.parametrize("sim", [False, True])
def test_node_now_ns_is_the_node_clock(ros_context, graph, sim):
    from rclpy.parameter import Parameter

    from mr_halfcar_ros.nodes.controller_node import ControllerNode
    node = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=sim)]))
    clock = node.get_clock()
    if sim:                                  # the sim clock as /clock would set it
        from rclpy.time import Time
        assert clock.ros_time_is_active
        clock.set_ros_time_override(Time(nanoseconds=1_234_567_891_011))
        assert node.now_ns() == clock.now().nanoseconds == 1_234_567_891_011
    else:
        a = clock.now().nanoseconds
        b = node.now_ns()
        assert a <= b <= clock.now().nanoseconds and b > 10**18   # wall time, ns since 1970



COMPILED_LAWS = ("skyhook", "skyhook2d_heave", "skyhook2d_pitch", "mixed_fxlms")


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(COMPILED_LAWS[:3]),
       st.lists(st.floats(-5.0, 5.0, allow_subnormal=False), min_size=10, max_size=10),
       st.floats(0.0, 5000.0), st.floats(0.0, 5000.0))
def test_compiled_linear_law_gives_the_laws_own_step_bit_for_bit(algorithm, est_row, g_f, g_r):
    # the one-scenario compiled command (kernels.law_currents_one, what on_values runs for these
    # laws) against the law object's own step on an Estimates of one entry
    from mr_halfcar_ros.control.registry import make_controller
    cp = load_controller_params().replace(algorithm=algorithm, g_f=g_f, g_r=g_r)
    law = make_controller(cp, MP, 1, kernels=kernels_for("numba"))
    step = law.compiled_step()
    est = np.array([est_row])
    out, ref = step(est), law.step(Estimates.from_matrix(est))
    assert out.shape == (1, 2) and out.tobytes() == np.asarray(ref, dtype=float).tobytes()


def test_compiled_fxlms_step_follows_the_laws_own_step_through_resets():
    # mixed_fxlms carries its filter from sample to sample: two laws fed the same estimates,
    # one through its compiled step, one through step, keep the same currents, filter state
    # and divergence resets (a low weight limit makes the filter diverge now and then)
    from mr_halfcar_ros.control.registry import make_controller
    rng = np.random.default_rng(5)
    cp = load_controller_params().replace(algorithm="mixed_fxlms", fxlms_weight_limit=40.0)
    a = make_controller(cp, MP, 1, kernels=kernels_for("numba"))
    b = make_controller(cp, MP, 1, kernels=kernels_for("numba"))
    step = a.compiled_step()
    for k in range(3000):
        est = rng.normal(scale=[0.3, 0.2, 0.3, 0.3, 1.0, 1.0, 0.01, 0.01, 0.5, 0.5], size=(1, 10))
        out, ref = step(est), b.step(Estimates.from_matrix(est))
        assert out.tobytes() == np.asarray(ref, dtype=float).tobytes(), k
        if k == 1500:                    # a segment start: both forget their filters
            a.reset()
            b.reset()
    for name in ("h", "u", "r"):
        assert getattr(a.fxlms, name).tobytes() == getattr(b.fxlms, name).tobytes()
    assert a.fxlms.path.x.tobytes() == b.fxlms.path.x.tobytes()
    assert a.weight_resets == b.weight_resets > 0


def test_only_a_law_with_a_compiled_step_takes_the_compiled_command():
    from mr_halfcar_ros.control.laws import Skyhook
    from mr_halfcar_ros.control.registry import make_controller
    numba_k, numpy_k = kernels_for("numba"), kernels_for("numpy")
    cp = load_controller_params()
    for algorithm in ALGORITHMS:
        rt = ControllerRuntime(cp.replace(algorithm=algorithm), MP, 1, numba_k)
        assert (rt._law_one is not None) == (algorithm in COMPILED_LAWS), algorithm
    assert ControllerRuntime(cp.replace(algorithm="skyhook"), MP, 1, numpy_k)._law_one is None
    assert ControllerRuntime(cp.replace(algorithm="skyhook"), MP, 2, numba_k)._law_one is None
    # a parameter change to a law without one drops it, and back
    rt = ControllerRuntime(cp.replace(algorithm="skyhook"), MP, 1, numba_k)
    rt.set_params(cp.replace(algorithm="passive"))
    assert rt._law_one is None
    rt.set_params(cp.replace(algorithm="skyhook2d_heave"))
    assert rt._law_one is not None

    class Doubled(Skyhook):            # a formula of its own: the runtime must call it
        def desired_forces(self, est):
            F_f, F_r = super().desired_forces(est)
            return 2.0 * F_f, 2.0 * F_r

    assert Doubled(cp, MP, 1, numba_k).compiled_step() is None
    plain = make_controller(cp.replace(algorithm="skyhook"), MP, 1, kernels=numba_k)
    assert plain.compiled_step() is not None


def test_a_compiled_step_that_raises_is_contained_like_a_law_that_raises():
    # the node's runtime (contain) treats its compiled command like step: a failure gives the
    # fail-safe current, counted, with the traceback; the next good call clears it
    cp = load_controller_params().replace(algorithm="skyhook")
    rt = ControllerRuntime(cp, MP, 1, kernels_for("numba"), contain=True)
    good = rt._law_one
    calls = {"n": 0}

    def flaky(est):
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("flaky compiled step")
        return good(est)
    rt._law_one = flaky
    out = rt.on_values(0, ROWS[0].tolist())
    assert out.tolist() == [[cp.failsafe_current] * 2] and rt.law_failures == 1
    assert "flaky compiled step" in rt.law_error
    assert rt.on_values(2, ROWS[1].tolist()) is not None and rt.law_error is None
