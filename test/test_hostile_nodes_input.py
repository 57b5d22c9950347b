"""Hostile messages at every subscription of the plant, the controller and the recorder (issue 16,
item 1): undecodable, short, non-finite, empty, wrong-length and out-of-order messages on every
topic a node reads are dropped and counted per topic on /diagnostics, never raised; the nodes
stay alive and the lockstep graph still runs under control (every control instant commanded).

Real nodes in one process on one EventsExecutor (an exception in any callback would propagate
out of spin_once and fail the test), a junk node publishing serialized bytes on each topic."""
import math
import time

import numpy as np
from helpers import spin_until
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import codec, endpoints
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program
from mr_halfcar_ros.nodes.recorder_node import RecorderNode

CON = load_contract()
RAW_JUNK = [b"\x00\x01\x00\x00", b"\x00\x01\x00\x00\x07", b"\x00\x01\x00\x00" + bytes(range(9)),
            b"\x00\x00\x00\x00\x00\x00\x00\x01\xff\xff\xff\x7f"]


def _semantic_junk(key):
    """Decodable messages no publisher of the contract sends, for the JointState topics."""
    t = CON[key]
    if t.type != "sensor_msgs/msg/JointState":
        return []
    cls = endpoints.msg_class(t.type)
    empty = serialize_message(cls())                         # an empty JointState
    wrong = cls()
    wrong.name = list(t.names) + ["extra"]
    wrong.position = [0.0] * (len(t.names) + 1)
    short = cls()
    short.name = list(t.names)
    short.position = [0.0] * max(len(t.names) - 1, 0)
    out = [empty, serialize_message(wrong), serialize_message(short)]
    c = codec.codec(key)
    nan = [math.nan] * c.n
    out.append(c.encode(5_000_000, nan))                     # NaN everywhere
    if key == "segment":                                     # out of order / implausible
        road = [0.0] * (c.n - 6)                             # the bump train's road fields
        out += [c.encode(1, [0.0, 2.0, 0.0, 0.3, -1.0, 0.5, *road]),
                c.encode(2, [0.5, 2.0, 0.0, 0.3, 1.0, 0.5, *road]),
                c.encode(3, [1e300, 2.0, 0.0, 0.3, 1.0, 0.5, *road])]
    if key == "segment_ack":
        out.append(c.encode(0, [0.5]))
    if key == "current_cmd":
        out.append(c.encode(0, [math.inf, -math.inf]))       # held by the plant, counted
    if key == "recorder_progress":                           # a report of samples to come
        out.append(c.encode(10**18, [1.0]))
    return out


def test_junk_on_every_topic_kills_no_node_and_the_graph_stays_controlled(ros_context, graph,
                                                                           tmp_path):
    ctx = ros_context
    plant = graph(PlantNode(context=ctx, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("command_timeout", value=5.0)]))
    ctrl = graph(ControllerNode(context=ctx, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("algorithm", value="skyhook")]))
    rec = graph(RecorderNode(context=ctx, parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "bag")), Parameter("record_clock", value=True)]))
    junk = graph(Node("junk", context=ctx))
    keys = [*SENSOR_TOPICS, "truth", "current_cmd", "segment", "segment_ack", "run_params",
            "diagnostics", "clock", "recorder_progress"]
    pubs = {k: endpoints.publisher(junk, k, min_depth=100) for k in keys}
    ex = graph(EventsExecutor(context=ctx))
    for n in (plant, ctrl, rec, junk):
        ex.add_node(n)
    spin_until(ex, lambda: ctrl._inputs_matched() and plant.sub_cmd.get_publisher_count() >= 2
               and all(p.get_subscription_count() >= 1 for p in pubs.values()),
               what="no match")

    sent = {k: 0 for k in keys}

    def blast():
        for k, pub in pubs.items():
            for data in RAW_JUNK + _semantic_junk(k):
                try:
                    pub.publish(data)
                except Exception:          # the rmw refuses some bytes itself: not sent
                    continue
                sent[k] += 1

    blast()                                # before the program: the latched topics hold junk
    plant.begin(make_program([2.0], "in", 1.0, 0.5, 0.3))
    n_blasts, end = 1, time.monotonic() + 120.0
    while not plant.done:
        assert time.monotonic() < end, "the plant did not finish"
        ex.spin_once(timeout_sec=0.01)
        if plant.k_global > 100 * n_blasts and n_blasts < 6:
            blast()                        # and in the middle of it, several times
            n_blasts += 1
    spin_until(ex, lambda: rec.counts.get("truth", 0) >= 1000, 30.0, "recorder lagging")
    assert all(n > 0 for n in sent.values()), sent
    # controlled throughout: every control instant of the 1 s segment was commanded in time
    assert plant.n_timeouts == 0 and not plant.degraded
    assert ctrl.n_cmds >= 500 and len(plant.results) == 1
    assert np.isfinite(list(plant.results[0].values())[3])
    # every node counted what it dropped, per topic (the recorder writes nothing it cannot stamp)
    assert plant.invalid_input.counts.get("current_cmd", 0) >= 1
    assert plant.invalid_input.counts.get("segment_ack", 0) >= 1
    # paced on the recorder's own reports throughout, the junk ones dropped
    assert plant.invalid_input.counts.get("recorder_progress", 0) >= 1
    # a well-formed report of a node that is no recorder (no name): refused, it paces nothing
    assert plant.sched.pacing.refused >= 1 and "" not in plant.sched.pacing.taken
    assert plant.sched.n_recorder_timeouts == 0
    assert ctrl.invalid_input.counts.get("segment", 0) >= 1
    assert ctrl.n_invalid_msgs >= ctrl.invalid_input.total
    assert rec.invalid_input.counts, "the recorder dropped nothing"
    for node, key in ((plant, "invalid_current_cmd"), (ctrl, "invalid_segment")):
        got = []
        node.pub_diag.publish = got.append      # what it reports on /diagnostics now
        node.publish_diagnostics()
        values = {kv.key: kv.value for kv in got[0].status[0].values}
        assert int(values[key]) >= 1, values
