"""The controller node's stamp checks with real nodes and topics (issue 16, item 4): one sample
stamped far in the future (or past) is rejected and counted, and the controller keeps
controlling on the samples after it."""
import numpy as np
import pytest
from helpers import plant_readings, spin_for, spin_until
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import codec, endpoints
from mr_halfcar_ros.nodes.controller_node import ControllerNode

CON = load_contract()
MS = 1_000_000


class _Sensors:
    def __init__(self, ctx, add):
        self.node = add(Node("stamp_sensors", context=ctx))
        self.codec = codec.SensorCodec()
        self.pubs = {k: endpoints.publisher(self.node, k, reliability="reliable", min_depth=100)
                     for k in SENSOR_TOPICS}
        self.cmds = []
        cc = codec.codec("current_cmd")
        t = CON["current_cmd"]
        self.node.create_subscription(endpoints.msg_class(t.type), t.name,
                                      lambda d: self.cmds.append(cc.decode(d)),
                                      endpoints.qos_profile(t.qos, min_depth=10000), raw=True)

    def publish(self, stamp, row):
        for k, data in self.codec.encode(stamp, list(row)).items():
            self.pubs[k].publish(data)


@pytest.mark.parametrize("wild", [3600 * 10**9, -3600 * 10**9], ids=["future", "past"])
def test_one_wild_stamp_is_rejected_and_never_blinds_the_controller(ros_context, graph, wild):
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("sensor_qos", value="reliable"), Parameter("sensor_timeout", value=30.0)]))
    fake = _Sensors(ros_context, graph)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(ctrl)
    ex.add_node(fake.node)
    spin_until(ex, lambda: ctrl._inputs_matched() and ctrl.pub_cmd.get_subscription_count() > 0,
               what="no match")
    base = 10**12                    # the stream's clock: 1000 s
    rows = plant_readings(60)
    for j, row in enumerate(rows):
        if j == 30:                  # the wild sample, all five topics, then the stream goes on
            fake.publish(base + wild, row)
            spin_until(ex, lambda: sum(g.jumps for g in ctrl.stamp_gates.values()) == 5,
                       what="wild stamp not counted")
        n = ctrl.n_samples
        fake.publish(base + j * MS, row)
        spin_until(ex, lambda n=n: ctrl.n_samples > n, 5.0, f"sample {j} not processed")
    spin_for(ex, 0.05)
    assert ctrl.n_samples == 60 and ctrl.n_dropped == 0
    stamps = [s for s, _ in fake.cmds]
    assert stamps == [base + j * MS for j in range(0, 60, 2)]     # every control instant
    assert np.all(np.isfinite([v for _, v in fake.cmds]))
    ctrl.publish_diagnostics()
