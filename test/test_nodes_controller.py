"""Controller node: its parameters through the real parameter service (an rclpy
AsyncParameterClient), and `trigger: timer` driving a real-time plant."""
import time

import numpy as np
import pytest
from helpers import spin_for, spin_until
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec, endpoints, road_params
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program

DT_NS = 1_000_000


def _graph(ctx, add, **ctrl):
    plant = add(PlantNode(context=ctx, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("command_timeout", value=5.0)]))
    controller = add(ControllerNode(context=ctx, parameter_overrides=[
        Parameter("use_sim_time", value=True),
        *[Parameter(k, value=v) for k, v in ctrl.items()]]))
    client_node = add(Node("test_param_client", context=ctx))
    cmds = []
    t = load_contract()["current_cmd"]
    cmd_codec = codec.codec("current_cmd")
    client_node.create_subscription(endpoints.msg_class(t.type), t.name,
                                    lambda d: cmds.append(cmd_codec.decode(d)),
                                    endpoints.qos_profile(t.qos, min_depth=10000), raw=True)
    ex = add(EventsExecutor(context=ctx))
    for n in (plant, controller, client_node):
        ex.add_node(n)
    client = AsyncParameterClient(client_node, "/controller")
    spin_until(ex, client.services_are_ready)
    return plant, controller, client, cmds, ex


def _set(ex, client, **values):
    fut = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    spin_until(ex, fut.done)
    return fut.result().results


def _get(ex, client, name):
    fut = client.get_parameters([name])
    spin_until(ex, fut.done)
    return parameter_value_to_python(fut.result().values[0])


def test_algorithm_switch_takes_effect_at_next_control_period(ros_context, graph):
    plant, controller, client, cmds, ex = _graph(ros_context, graph, algorithm="passive",
                                                 passive_current=0.7)
    applied_at = []
    controller.add_post_set_parameters_callback(
        lambda ps: applied_at.append(controller.last_stamp))
    plant.begin(make_program([2.0], "in", 4.0, 1.0, 0.3))
    spin_until(ex, lambda: len(cmds) >= 300)
    results = _set(ex, client, algorithm="skyhook")
    assert results[0].successful, results[0].reason
    spin_until(ex, lambda: plant.done, timeout=60.0)
    assert plant.n_timeouts == 0
    switch = applied_at[-1]
    assert switch is not None and switch < 3_900 * DT_NS, "switched too late to test"
    before = [c for s, c in cmds if s <= switch]
    after = [(s, c) for s, c in cmds if s > switch]
    assert len(before) >= 300 and len(after) > 100
    assert all(c == (0.7, 0.7) for c in before)
    first_stamp, first = after[0]
    assert first_stamp - switch <= 2 * DT_NS            # the very next control instant
    assert first_stamp % (2 * DT_NS) == 0
    assert all(c != (0.7, 0.7) for _, c in after)        # skyhook from then on
    assert _get(ex, client, "algorithm") == "skyhook"
    assert controller.runtime.cp.algorithm == "skyhook"


def test_invalid_values_rejected_with_reason_and_old_value_kept(ros_context, graph):
    ctx = ros_context
    controller = graph(ControllerNode(context=ctx, parameter_overrides=[
        Parameter("algorithm", value="skyhook")]))
    client_node = graph(Node("test_param_client", context=ctx))
    ex = graph(EventsExecutor(context=ctx))
    ex.add_node(controller)
    ex.add_node(client_node)
    client = AsyncParameterClient(client_node, "/controller")
    spin_until(ex, client.services_are_ready)

    r = _set(ex, client, algorithm="bogus")[0]
    assert not r.successful
    assert "unknown controller" in r.reason and "mixed_fxlms" in r.reason
    assert _get(ex, client, "algorithm") == "skyhook"

    r = _set(ex, client, g_f=1.0e7)[0]                   # beyond the descriptor's range
    assert not r.successful and r.reason
    assert _get(ex, client, "g_f") == 1800.0
    assert controller.cp.g_f == 1800.0

    r = _set(ex, client, fxlms_leakage=1.5)[0]
    assert not r.successful and r.reason
    r = _set(ex, client, ideal_sensing=True)[0]            # fixed at start-up
    assert not r.successful and "read-only" in r.reason

    r = _set(ex, client, g_f=1500.0)[0]                   # a valid one goes through
    assert r.successful
    assert _get(ex, client, "g_f") == 1500.0 and controller.runtime.cp.g_f == 1500.0

    fut = client.describe_parameters(["g_f", "fxlms_taps"])
    spin_until(ex, fut.done)
    g_f, taps = fut.result().descriptors
    assert g_f.description and g_f.floating_point_range[0].to_value == 1e5
    assert taps.integer_range[0].from_value == 1


def test_bad_startup_parameter_is_a_clear_error(ros_context):
    with pytest.raises(Exception, match="algorithm|must be one of"):
        ControllerNode(context=ros_context,
                       parameter_overrides=[Parameter("algorithm", value="nope")])


@pytest.mark.parametrize("name", ["passive_0A", "skyhook", "skyhook2d_heave", "skyhook2d_pitch",
                                  "mixed_fxlms"])
@pytest.mark.parametrize("namespace", ["", "/car1"])
def test_paper_params_files_load_with_ros_params_file(ros_context, graph, name, namespace):
    """The shipped files are keyed '/**' (issue 14, finding 5): they apply to a controller in
    any namespace, not only to /controller."""
    import yaml

    from mr_halfcar_ros.config import config_path
    path = config_path(f"params_{name}.yaml")
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    ns = ["-r", f"__ns:={namespace}"] if namespace else []
    node = graph(ControllerNode(context=ros_context,
                                cli_args=["--ros-args", *ns, "--params-file", str(path)]))
    assert node.get_namespace() == (namespace or "/")
    for k, v in values.items():
        assert node.get_parameter(k).value == v
        assert getattr(node.cp, k) == v


def test_timer_trigger_drives_a_realtime_plant_at_the_control_rate(ros_context, graph):
    """trigger 'timer' (the real-time option; lockstep needs 'sample'): the estimator eats every
    sample and a 500 Hz timer runs the control law on the latest estimate. Against a real-time
    plant in one process: at most one command per sample, each stamped with a sample the plant
    published (in order, none twice), about one per control period of plant time, finite and
    in [0, i_max]; skyhook follows the motion; and what the plant applied was commanded."""
    ctx, con = ros_context, load_contract()
    plant = graph(PlantNode(context=ctx,
                            parameter_overrides=[Parameter("mode", value="realtime")]))
    controller = graph(ControllerNode(context=ctx, parameter_overrides=[
        Parameter("trigger", value="timer"), Parameter("algorithm", value="skyhook")]))
    probe = graph(Node("probe", context=ctx))
    cmds, truth = [], {}
    cc, tc = codec.codec("current_cmd"), codec.codec("truth")
    i_f, i_r = con["truth"].names.index("i_f"), con["truth"].names.index("i_r")

    def on_truth(data):
        stamp, v = tc.decode(data)
        truth[stamp] = (v[i_f], v[i_r])         # the current held over the period ending here

    subs = [endpoints.subscription(probe, key, cb, min_depth=10000)
            for key, cb in (("current_cmd", lambda d: cmds.append(cc.decode(d))),
                            ("truth", on_truth))]
    ex = graph(EventsExecutor(context=ctx))
    for n in (plant, controller, probe):
        ex.add_node(n)
    spin_until(ex, lambda: controller._inputs_matched() and plant.sub_cmd.get_publisher_count() > 0
               and all(s.get_publisher_count() > 0 for s in subs), what="no match")
    dwell, ce, i_max = 1.5, controller.ce, controller.i_max
    began = time.monotonic()
    plant.begin(make_program([2.0], "in", dwell, 0.5, 0.3))
    spin_until(ex, lambda: plant.done, 30.0, "the plant did not finish")
    spin_for(ex, 0.1)                            # the last commands and truth samples
    wall = time.monotonic() - began
    n = plant.k_global
    assert controller.trigger == "timer" and n == round(dwell / plant.dt)

    # plumbing: a control command carries the stamp of the sample it was computed from (on the
    # plant's 1 ms grid); the others are the sensor watchdog's fail-safe commands, stamped with
    # the clock (before the plant started, or after a stall of the loaded machine)
    s0 = min(truth)
    on_grid = [(s - s0) % plant.dt_ns == 0 for s, _ in cmds]
    ctl = [sc for sc, g in zip(cmds, on_grid) if g]
    failsafe = (controller.cp.failsafe_current,) * 2
    assert all(c == failsafe for (_, c), g in zip(cmds, on_grid) if not g)
    stamps = [s for s, _ in ctl]
    assert stamps == sorted(set(stamps))         # in order, never the same sample twice
    assert set(stamps) <= set(truth)
    assert controller.n_cmds <= controller.n_samples <= n     # at most one command per sample
    # rate: about one command per control period of plant time (generous: a loaded machine
    # delays the timer), and no more than the 500 Hz timer can fire in the wall time taken
    rate = controller.mp.timing.control_rate_hz
    assert 0.2 * n / ce <= controller.n_cmds <= 1.5 * wall * rate + 10, \
        (controller.n_cmds, n, wall)
    assert len(ctl) >= 0.9 * controller.n_cmds, (len(ctl), controller.n_cmds)

    # physics: safe currents; skyhook's respond to the motion (not a constant, not all zero)
    cur = np.array([c for _, c in cmds])
    assert np.all(np.isfinite(cur)) and np.all((cur >= 0.0) & (cur <= i_max))
    v = np.array([c for _, c in ctl])
    assert np.all(np.ptp(v, axis=0) > 0.5 * i_max), np.ptp(v, axis=0)
    assert len({tuple(c) for c in v}) > 20

    # the plant applied the commands (zero-order hold): every current it held was commanded
    # (or its initial 0 A), and most control commands were held for at least one period
    commanded = {tuple(c) for _, c in cmds} | {(0.0, 0.0)}
    held = set(truth.values())
    assert held <= commanded, sorted(held - commanded)[:5]
    assert sum(tuple(c) in held for _, c in ctl) >= 0.5 * len(ctl)



def test_ack_timer_runs_only_while_an_announcement_is_pending(ros_context, graph):
    # the controller's 10 ms acknowledgement timer is cancelled once nothing is left to
    # acknowledge, and an announcement starts it again: every segment of a lockstep program is
    # acknowledged (the plant waits for each), and a segment armed after the program has its
    # acknowledgement repeated (every 0.1 s, by that timer) until its first sample comes
    plant, controller, client, cmds, ex = _graph(ros_context, graph, algorithm="skyhook")
    seen: list[tuple[int, bool]] = []      # per command: its segment, the ack timer cancelled
    acks: list[tuple[int, tuple]] = []
    contract = load_contract()
    observer = graph(Node("ack_timer_observer", context=ros_context))
    for key, cb in (("current_cmd", lambda d: seen.append((controller.seg_index,
                                                           controller._ack_timer.is_canceled()))),
                    ("segment_ack", lambda d: acks.append(codec.codec("segment_ack").decode(d)))):
        t = contract[key]
        observer.create_subscription(endpoints.msg_class(t.type), t.name, cb,
                                     endpoints.qos_profile(t.qos, min_depth=10000), raw=True)
    ex.add_node(observer)
    plant.begin(make_program([2.0, 3.0, 4.0], "in", 1.0, 0.2, 0.3))
    spin_until(ex, lambda: plant.done, timeout=60.0)
    assert plant.n_timeouts == 0 and controller.seg_index == 2
    # 500 commands a segment take far longer than the timer's 10 ms: it cancelled itself in each
    assert {seg for seg, cancelled in seen if cancelled} == {0, 1, 2}
    spin_until(ex, controller._ack_timer.is_canceled)
    # a segment announced after the program: acknowledged at once, then again by the timer
    start = controller.last_stamp + 10**9
    n_before = len(acks)
    seg = make_program([2.0], "in", 1.0, 0.5, 0.3, first_index=7)[0]
    controller._on_segment(codec.codec("segment").encode(start,
                                                         road_params.segment_vector(seg, None)))
    assert not controller._ack_timer.is_canceled()
    spin_until(ex, lambda: sum(1 for s, v in acks[n_before:] if s == start and v == (7.0,)) >= 3)
    assert not controller._ack_timer.is_canceled()     # armed: its first sample has not come
