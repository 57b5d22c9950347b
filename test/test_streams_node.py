"""The controller node's stamp checks with real nodes and topics (issue 16, item 4): one sample
stamped far in the future (or past) is rejected and counted, and the controller keeps
controlling on the samples after it."""
import numpy as np
import pytest
from helpers import plant_readings, spin_until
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
    spin_until(ex, lambda: len(fake.cmds) >= 30, 10.0, "not every command arrived")
    assert ctrl.n_samples == 60 and ctrl.n_dropped == 0
    stamps = [s for s, _ in fake.cmds]
    assert stamps == [base + j * MS for j in range(0, 60, 2)]     # every control instant
    assert np.all(np.isfinite([v for _, v in fake.cmds]))
    ctrl.publish_diagnostics()


class _Diag:
    def __init__(self, node):
        self.seen = []
        t = CON["diagnostics"]
        node.create_subscription(endpoints.msg_class(t.type), t.name, self._on,
                                 endpoints.qos_profile(t.qos, min_depth=100))

    def _on(self, msg):
        for st in msg.status:
            if st.name.startswith("controller"):
                level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
                self.seen.append((level, st.message, {kv.key: kv.value for kv in st.values}))


EXPECT = {"imu_body_front": (2, "failsafe"), "imu_body_rear": (2, "failsafe"),
          "accel_axle_front": (1, "no_axle_f"), "accel_axle_rear": (1, "no_axle_r"),
          "damper_stroke": (1, "no_stroke_f+no_stroke_r")}


@pytest.mark.parametrize("topic", SENSOR_TOPICS)
def test_each_sensor_dying_and_returning_in_a_graph(ros_context, graph, topic):
    # a real-time controller on the streams input (1 kHz tick on its own clock): one topic
    # falls silent -> /diagnostics names it stale, with the stated mode and level (ERROR and the
    # fail-safe current without a body sensor); it returns -> OK, mode full
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("sensor_qos", value="reliable"), Parameter("input_sync", value="streams"),
        Parameter("sensor_timeout", value=0.2), Parameter("algorithm", value="skyhook")]))
    fake = _Sensors(ros_context, graph)
    diag = _Diag(fake.node)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(ctrl)
    ex.add_node(fake.node)
    spin_until(ex, lambda: ctrl._inputs_matched() and ctrl.pub_cmd.get_subscription_count() > 0,
               what="no match")
    rows = plant_readings(400)
    state = {"j": 0, "silent": False, "wall": 0, "diag": 0}

    def publish_some():
        j = state["j"]
        stamp = ctrl.get_clock().now().nanoseconds
        if stamp - state["wall"] < MS:            # about 1 kHz at most
            return
        state["wall"] = stamp
        for k, data in fake.codec.encode(stamp, list(rows[j % len(rows)])).items():
            if not (state["silent"] and k == topic):
                fake.pubs[k].publish(data)
        state["j"] = j + 1

    def until(cond, what):
        def step():
            publish_some()
            if state["wall"] - state["diag"] > 50 * MS:
                state["diag"] = state["wall"]
                ctrl.publish_diagnostics()
            return cond()
        spin_until(ex, step, 30.0, what)

    def last():
        return diag.seen[-1] if diag.seen else (None, "", {})

    until(lambda: last()[2].get("input_mode") == "full", "never full")
    state["silent"] = True
    level, mode = EXPECT[topic]
    until(lambda: last()[2].get("input_mode") == mode, f"no {mode}: {last()}")
    lv, msg, vals = last()
    # (a loaded machine may add a rate warning or error of its own: the level is at least ours)
    assert lv >= level and vals[f"sensor.{topic}"] == "stale" and topic in msg, (lv, msg)
    assert ("fail-safe current" if mode == "failsafe" else f"degraded ({mode})") in msg
    assert all(vals[f"sensor.{t}"] == "ok" for t in SENSOR_TOPICS if t != topic)
    if mode == "failsafe":
        n = len(fake.cmds)
        until(lambda: len(fake.cmds) > n + 5, "no commands")
        assert all(v == (0.5, 0.5) for _, v in fake.cmds[n + 2:])
    state["silent"] = False
    until(lambda: last()[2].get("input_mode") == "full" and "degraded" not in last()[1]
          and "sensors" not in last()[1], "no recovery")
    assert last()[2][f"sensor.{topic}"] == "ok"


def test_max_stamp_jump_is_checked_at_run_time_and_retunes_the_gates(ros_context):
    ctrl = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("input_sync", value="streams")])
    try:
        bad = ctrl.set_parameters([Parameter("max_stamp_jump", value=-1.0)])[0]
        assert not bad.successful and "max_stamp_jump" in bad.reason
        assert ctrl.cp.max_stamp_jump == 0.5
        assert ctrl.set_parameters([Parameter("max_stamp_jump", value=2.0)])[0].successful
        assert all(g.max_jump_ns == 2 * 10**9 for g in ctrl.stream_in.stage.gates)
        bad = ctrl.set_parameters([Parameter("input_sync", value="exact")])[0]
        assert not bad.successful                          # read-only: fixed at start
    finally:
        ctrl.destroy_node()


@pytest.mark.parametrize("input_sync", ["exact", "streams"])
def test_trigger_timer_makes_a_control_timer_only_for_the_exact_input(ros_context, graph,
                                                                      input_sync):
    """The streams input runs the law at the control instants of its own tick, so `trigger:
    timer` adds no 500 Hz timer there (it would never find an estimate of its own to act on);
    the exact-stamp input gets one."""
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("trigger", value="timer"), Parameter("input_sync", value=input_sync)]))
    control_ns = round(1e9 / ctrl.mp.timing.control_rate_hz)
    periods = [e.timer_period_ns for e in ctrl._endpoints if hasattr(e, "timer_period_ns")]
    assert (ctrl.stream_in is not None) == (input_sync == "streams")
    assert periods.count(control_ns) == (1 if input_sync == "exact" else 0), periods
