"""The plant publishes the ground truth only while a reader is matched (issue 15: the costliest
publication of the six per period). Two lockstep runs of the same program, one with a truth
reader and one without: the plant's own results (its transmissibility sums, computed from the
truth it holds, not from what it publishes) are bit for bit equal, the reader received every
sample's truth, and without a reader nothing was published while the sensor topics carried
every sample."""
import time

from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec, endpoints
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program

STEPS = 200                                  # two segments of 0.1 s at 1 kHz


def _run(ctx, graph, with_reader: bool):
    plant = graph(PlantNode(context=ctx, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("wait_for_controller", value=0.0),
        Parameter("command_timeout", value=0.05), Parameter("fallback", value="failsafe"),
        Parameter("failsafe_current", value=0.5)]))
    con = load_contract()
    probe = graph(Node("probe", context=ctx))
    truth: list = []
    tc = codec.codec("truth")
    if with_reader:
        t = con["truth"]
        probe.create_subscription(endpoints.msg_class(t.type), t.name,
                                  lambda d: truth.append(tc.decode(d)),
                                  endpoints.qos_profile(t.qos, min_depth=10000), raw=True)
    ex = graph(EventsExecutor(context=ctx))
    ex.add_node(plant)
    ex.add_node(probe)
    end = time.monotonic() + 20.0
    while plant.pub_truth.get_subscription_count() != int(with_reader):
        assert time.monotonic() < end, "the probe's truth reader was never matched"
        ex.spin_once(timeout_sec=0.01)
    plant.begin(make_program([3.0, 5.0], "in", 0.1, 0.05, 0.03))
    while not plant.done or len(truth) < STEPS * with_reader:
        assert time.monotonic() < end, f"plant done {plant.done}, {len(truth)} truth messages"
        ex.spin_once(timeout_sec=0.01)
    return plant, truth


def test_truth_is_published_only_to_a_matched_reader(ros_context, graph):
    ctx = ros_context
    # without first: the nodes of a run live until the test ends (the `graph` fixture), and a
    # truth reader of the first run would be matched by the second plant
    without, none = _run(ctx, graph, False)
    with_reader, truth = _run(ctx, graph, True)
    assert [s for s, _ in truth] == [k * 1_000_000 for k in range(STEPS)]
    assert with_reader.published["truth"] == STEPS
    assert without.published["truth"] == 0 and none == []
    assert without.published["sensors"] == with_reader.published["sensors"] == STEPS
    assert len(without.results) == len(with_reader.results) == 2
    assert without.results == with_reader.results          # the plant's own sums: unchanged
