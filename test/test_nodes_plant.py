"""Plant node on its own: a lockstep plant whose controller never answers warns, applies its
fallback and finishes (never hangs); the segment announcement and sample stamps; the backend
parameter and the refusal of a real-time plant on a numpy backend nobody asked for."""
import time

from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec, endpoints, plant_node
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program, realtime_backend_refusal


def test_lockstep_without_controller_falls_back_and_finishes(ros_context, graph):
    ctx = ros_context
    plant = graph(PlantNode(context=ctx, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("wait_for_controller", value=0.0),
        Parameter("command_timeout", value=0.05), Parameter("fallback", value="failsafe"),
        Parameter("failsafe_current", value=0.5)]))
    con = load_contract()
    probe = graph(Node("probe", context=ctx))
    truth, segments = [], []
    tc, sc = codec.codec("truth"), codec.codec("segment")
    probe.create_subscription(endpoints.msg_class(con["truth"].type), con["truth"].name,
                              lambda d: truth.append(tc.decode(d)),
                              endpoints.qos_profile(con["truth"].qos, min_depth=10000), raw=True)
    probe.create_subscription(endpoints.msg_class(con["segment"].type), con["segment"].name,
                              lambda d: segments.append(sc.decode(d)),
                              endpoints.qos_profile(con["segment"].qos), raw=True)
    ex = graph(EventsExecutor(context=ctx))
    ex.add_node(plant)
    ex.add_node(probe)
    for _ in range(20):
        ex.spin_once(timeout_sec=0.01)
    plant.begin(make_program([3.0, 5.0], "anti", 0.1, 0.05, 0.3))
    end = time.monotonic() + 20.0
    while not plant.done:
        assert time.monotonic() < end, "the plant hung"
        ex.spin_once(timeout_sec=0.01)
    while len(truth) < 200:
        assert time.monotonic() < end, f"{len(truth)} truth messages"
        ex.spin_once(timeout_sec=0.01)
    assert plant.n_timeouts >= 1 and plant.degraded
    assert len(plant.results) == 2
    assert len(truth) == 200
    stamps = [s for s, _ in truth]
    assert stamps == [k * 1_000_000 for k in range(200)]        # one global time line
    i_f = con["truth"].names.index("i_f")
    assert truth[-1][1][i_f] == 0.5                              # the failsafe current is applied
    # (a latched sample may be delivered twice to a late-matching reader: compare the set)
    assert sorted({(s, v[0], v[1], v[2]) for s, v in segments}) == [
        (0, 0.0, 3.0, 1.0), (100_000_000, 1.0, 5.0, 1.0)]


def test_realtime_refuses_a_numpy_plant_that_was_not_asked_for():
    # the rule on the resolved backend (the fallback of 'auto' itself needs a machine without
    # numba): real time on numpy only when asked for by name; lockstep runs on either
    assert "backend:=numpy" in realtime_backend_refusal("realtime", "auto", "numpy")
    assert realtime_backend_refusal("realtime", "numpy", "numpy") is None
    assert realtime_backend_refusal("realtime", "auto", "numba") is None
    assert realtime_backend_refusal("lockstep", "auto", "numpy") is None


def test_backend_parameter_is_read_only_and_numpy_by_name_runs_real_time(ros_context, graph):
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("backend", value="numpy")]))
    assert plant.backend == "numpy" and plant.sim.model.backend == "numpy"
    res = plant.set_parameters([Parameter("backend", value="numba")])[0]
    assert not res.successful and "read-only" in res.reason
    d = plant.describe_parameters(["backend"])[0]
    assert d.read_only and "numba" in d.additional_constraints


def test_unknown_backend_is_one_line_and_exit_2(capsys):
    import rclpy.utilities
    try:
        rc = plant_node.main(["plant", "--ros-args", "-p", "backend:=fortran"])
    finally:                      # main() used (and shut down) the default context: a fresh one
        rclpy.utilities.get_default_context(shutting_down=True)
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mr-halfcar-plant: backend = 'fortran': must be one of auto, numba, numpy"]


class _Clock:
    """The node clock of a real-time plant driven by hand: `nanoseconds`, as rcl's time point."""
    nanoseconds = 0


def test_realtime_plant_applies_each_command_once_and_the_held_one_again_after_a_reset(
        ros_context, graph):
    # the timer's and the command's callbacks called as the executor would, on a clock set by
    # hand: each real-time period applies the latest command only if it is a new one, so an
    # out-of-range command is counted once however many periods hold it, and a segment's reset
    # plant (at rest, no current) gets the held command at its first period
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("wait_for_controller", value=0.0),
        Parameter("command_timeout", value=600.0)]))
    clock = _Clock()
    plant._clock_now = lambda: clock
    cmd, ack = codec.codec("current_cmd"), codec.codec("segment_ack")
    s = plant.sched
    i_max = plant.i_max

    def start_segment():            # announce, acknowledge, run the segment's first period
        clock.nanoseconds += 1_000_000
        plant._rt_tick()
        plant._on_ack(ack.encode(s.announced_ns, [float(s.index)]))
        clock.nanoseconds = s.seg_start_ns
        plant._rt_tick()

    plant.begin(make_program([2.0, 3.0], "in", 0.01, 0.005, 0.3))      # 2 x 10 samples
    clock.nanoseconds = 10**9
    start_segment()
    assert s.index == 0 and s.k == 1 and plant.sim.currents.tolist() == [[0.0, 0.0]]
    plant._on_cmd(cmd.encode(s.seg_start_ns, [2.0, 0.4]))     # 2.0 A > i_max: clipped
    for _ in range(4):
        clock.nanoseconds += 1_000_000
        plant._rt_tick()
    assert s.k == 5
    assert plant.sim.currents.tolist() == [[i_max, 0.4]]
    assert int(plant.sim.clipped.sum()) == 1                  # once, not once per period
    plant._on_cmd(cmd.encode(s.seg_start_ns + 4_000_000, [0.1, 2.5]))
    while s.index == 0:
        clock.nanoseconds += 1_000_000
        plant._rt_tick()
    assert plant.sim.k == 0 and plant.sim.currents.tolist() == [[0.0, 0.0]]   # reset to rest
    assert plant.results[0]["clipped"] == 2
    start_segment()
    assert s.index == 1 and s.k == 1
    assert plant.sim.currents.tolist() == [[0.1, i_max]]      # the held command, re-applied
    assert int(plant.sim.clipped.sum()) == 3
