"""Controller parameters through the real parameter service (an rclpy AsyncParameterClient)."""
import pytest
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import common
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program

from helpers import spin_until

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
    codec = common.codec("current_cmd")
    client_node.create_subscription(common.msg_class(t.type), t.name,
                                    lambda d: cmds.append(codec.decode(d)),
                                    common.qos_profile(t.qos, min_depth=10000), raw=True)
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
    controller.add_post_set_parameters_callback(lambda ps: applied_at.append(controller.last_stamp))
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
    assert "must be one of" in r.reason and "mixed_fxlms" in r.reason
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
        ControllerNode(context=ros_context, parameter_overrides=[Parameter("algorithm", value="nope")])


@pytest.mark.parametrize("name", ["passive_0A", "skyhook", "skyhook2d_heave", "skyhook2d_pitch",
                                  "mixed_fxlms"])
def test_paper_params_files_load_with_ros_params_file(ros_context, graph, name):
    import yaml
    from mr_halfcar_ros.config import config_path
    path = config_path(f"params_{name}.yaml")
    values = yaml.safe_load(path.read_text())["controller"]["ros__parameters"]
    node = graph(ControllerNode(context=ros_context, cli_args=["--ros-args", "--params-file", str(path)]))
    for k, v in values.items():
        assert node.get_parameter(k).value == v
        assert getattr(node.cp, k) == v
