"""Issue 14, finding 3: diagnostics that say when the graph falls behind. Dropped samples that
grow in a window are WARN, beyond the second threshold ERROR (a real controller fed incomplete
samples: before, level OK "ok" whatever the counters said); rates off their target likewise
(nodes/health.py); the thresholds are parameters with descriptors."""
from helpers import plant_readings, spin_until
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from test_failure_nodes import _Sensors

from mr_halfcar_ros.contract import SENSOR_TOPICS
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.health import TABLE, Health
from mr_halfcar_ros.nodes.plant_node import PlantNode


def test_dropped_samples_growing_in_a_window_are_an_error(ros_context, graph):
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("sensor_timeout", value=30.0), Parameter("sensor_qos", value="reliable"),
        Parameter("diag_missed_error", value=5)]))
    fake = _Sensors(ros_context, graph)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(ctrl)
    ex.add_node(fake.node)
    spin_until(ex, lambda: ctrl._inputs_matched()
               and all(p.get_subscription_count() > 0 for p in fake.pubs.values()))
    rows = plant_readings(40)
    for k, row in enumerate(rows):
        n = ctrl.n_samples
        if 10 <= k < 30 and k % 2 == 0:      # one topic missing: never complete, then dropped
            for key, data in fake.codec.encode(k * 1_000_000, list(row)).items():
                if key != SENSOR_TOPICS[0]:
                    fake.pubs[key].publish(data)
            continue
        fake.publish(k * 1_000_000, row)
        spin_until(ex, lambda n=n: ctrl.n_samples > n, what=f"sample {k}")
    assert ctrl.n_samples == 30 and ctrl.n_dropped == 10
    spin_until(ex, lambda: fake.diag and fake.diag[-1][2]["dropped_samples"] == "10",
               what=str(fake.diag[-1:]))
    level, msg, _ = fake.diag[-1]
    assert level == 2 and "dropped_samples grew by 5 or more" in msg, fake.diag[-1]
    ctrl.publish_diagnostics()                 # the next window: no growth, no fault
    spin_until(ex, lambda: fake.diag[-1][0] == 0 and fake.diag[-1][1] == "ok",
               what=str(fake.diag[-1:]))


def test_thresholds_are_parameters_with_descriptors_on_both_nodes(ros_context, graph):
    for node in (graph(PlantNode(context=ros_context)),
                 graph(ControllerNode(context=ros_context))):
        for p in TABLE:
            d = node.describe_parameters([p.name])[0]
            assert d.description and (d.floating_point_range or d.integer_range), p.name
        assert not node.set_parameters([Parameter("diag_rate_warn", value=2.0)])[0].successful


def test_health_levels_from_rates_and_counters():
    t = {p.name: p.default for p in TABLE}
    h = Health(t)
    assert h.window({"step rate": (995.0, 1000.0)}, {"missed_periods": 0}, True) == (0, [])
    level, why = h.window({"step rate": (930.0, 1000.0)}, {"missed_periods": 0}, True)
    assert level == 1 and "step rate off its 1000 Hz target by more than 5 %" in why[0]
    assert h.window({"step rate": (700.0, 1000.0)}, {"missed_periods": 0}, True)[0] == 2
    assert h.window({"step rate": (700.0, 1000.0)}, {"missed_periods": 0}, False) == (0, [])
    assert h.window({}, {"missed_periods": 3}, True)[0] == 1
    assert h.window({}, {"missed_periods": 3}, True) == (0, [])          # no growth
    assert h.window({}, {"missed_periods": 300}, True)[0] == 2
