"""Issue 14, findings 1 and 7: sensor QoS that cannot mismatch (every combination of the plant's
`mode` and the controller's `use_sim_time`), an incompatibility forced by hand reported as ERROR
through the incompatible-QoS event, the sim-time blind faults (no sample for sensor_timeout of
sim time; no /clock for clock_timeout of wall time), and no false ERROR at start."""
import pytest
from helpers import plant_readings, spin_until
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from test_failure_nodes import _Sensors

from mr_halfcar_ros.nodes import endpoints
from mr_halfcar_ros.nodes.codec import clock_cdr
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode
from mr_halfcar_ros.nodes.watchdog import NO_CLOCK, NO_DATA, SensorWatchdog


def _executor(ctx, add, *nodes):
    ex = add(EventsExecutor(context=ctx))
    for n in nodes:
        ex.add_node(n)
    return ex


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
@pytest.mark.parametrize("use_sim_time", [False, True])
def test_controller_sensor_subscriptions_match_the_plant_in_every_combination(
        ros_context, graph, mode, use_sim_time):
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value=mode)]))
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=use_sim_time)]))
    listener = graph(Node("listener", context=ros_context))
    endpoints.subscription(listener, "diagnostics", lambda m: None, raw=False)
    ex = _executor(ros_context, graph, plant, ctrl, listener)
    spin_until(ex, ctrl._inputs_matched, what="the plant's sensor publications never matched")
    # discovery is done for these endpoints: a mismatch would have raised its event by now
    spin_until(ex, lambda: all(pub.get_subscription_count() >= 1 for _, pub in plant.pub_sensors))
    assert not ctrl.qos_watch.incompatible and not plant.qos_watch.incompatible


def test_realtime_plant_with_a_sim_time_controller_samples_arrive_then_no_clock_is_an_error(
        ros_context, graph):
    """The issue's case: use_sim_time on the controller, a real-time plant (no /clock). The
    samples arrive (before: none, all five subscriptions incompatible); the sim clock standing
    still is the blind fault, ERROR on /diagnostics."""
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("frequencies", value=[2.0]),
        Parameter("dwell", value=30.0), Parameter("eval_window", value=1.0)]))
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("clock_timeout", value=0.3)]))
    fake = _Sensors(ros_context, graph)
    ex = _executor(ros_context, graph, plant, ctrl, fake.node)
    plant.begin()
    spin_until(ex, lambda: ctrl.n_samples > 0, what="no sample reached the controller")
    spin_until(ex, lambda: any(d[0] == 2 and NO_CLOCK in d[1] for d in fake.diag),
               what=f"no ERROR for the missing /clock: {fake.diag[-1:]}")
    assert ctrl.n_sensor_timeouts == 1 and ctrl.n_failsafe_cmds > 0


def test_forced_incompatible_qos_is_an_error_on_diagnostics(ros_context, graph):
    """plant sensor_qos best_effort against a reliable controller: asked for by hand, so it can
    still happen; the incompatible-QoS event makes it an ERROR (before: only the middleware's
    warning)."""
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("sensor_qos", value="best_effort")]))
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("sensor_qos", value="reliable")]))
    fake = _Sensors(ros_context, graph)
    ex = _executor(ros_context, graph, plant, ctrl, fake.node)
    spin_until(ex, lambda: any(d[0] == 2 and "incompatible QoS" in d[1] for d in fake.diag),
               what=f"no incompatible-QoS ERROR: {fake.diag[-1:]}")
    assert "reliability" in ctrl.qos_watch.summary()
    assert plant.qos_watch.incompatible       # the offering side sees it too


def test_sim_time_no_sample_for_sensor_timeout_of_sim_time_is_blind(ros_context, graph):
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("sensor_timeout", value=0.05)]))
    fake = _Sensors(ros_context, graph)
    clock = endpoints.publisher(fake.node, "clock")
    ex = _executor(ros_context, graph, ctrl, fake.node)
    spin_until(ex, lambda: ctrl._inputs_matched() and clock.get_subscription_count() > 0)
    rows = plant_readings(10)
    for k, row in enumerate(rows):
        n = ctrl.n_samples
        clock.publish(clock_cdr(k * 1_000_000))
        fake.publish(k * 1_000_000, row)
        spin_until(ex, lambda n=n: ctrl.n_samples > n)
    t = 10
    while not any(d[0] == 2 and NO_DATA in d[1] for d in fake.diag):   # the sim clock runs on
        clock.publish(clock_cdr(t * 1_000_000))
        t += 1
        ex.spin_once(timeout_sec=0.002)
        assert t < 100_000, "no blind fault in sim time"
    assert t > 60                                # not before 0.05 s of sim time had passed
    assert "sim time" in [d for d in fake.diag if d[0] == 2][-1][1]


def test_no_false_error_at_start_the_watchdog_arms_at_the_first_sample(ros_context, graph):
    """Finding 7: a controller alone (no plant yet) reports WARN 'no sensor data yet' and
    commands nothing (before: ERROR and fail-safe commands 50 ms after start)."""
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("sensor_timeout", value=0.05)]))
    fake = _Sensors(ros_context, graph)
    ex = _executor(ros_context, graph, ctrl, fake.node)
    spin_until(ex, lambda: len(fake.diag) >= 2, what="no diagnostics")   # > 1 s after start
    assert [d[0] for d in fake.diag] == [1, 1] and fake.diag[0][1] == "no sensor data yet"
    assert fake.cmds == [] and ctrl.n_sensor_timeouts == 0 and not ctrl.blind


def test_watchdog_state_machine():
    w = SensorWatchdog(50, 1000, use_sim_time=True)
    assert w.check(0, 0) == (None, None)                 # not armed: never blind
    assert w.check(5000, 0) == (None, None)
    w.sample(0, 5000)
    assert w.check(5500, 10) == (None, None)
    assert w.check(6000, 10) == (None, None)
    assert w.check(6400, 10) == (None, None)
    w.sample(5, 6600)                                    # samples come, the clock stands still
    assert w.check(6900, 10) == (NO_CLOCK, None)         # still for > 1000 wall
    assert w.check(7000, 20) == (None, NO_CLOCK)          # it moves again
    assert w.check(7100, 100) == (NO_DATA, None)          # 100 sim past the last sample
    assert w.sample(100, 7200) and not w.blind
    # neither the clock nor a sample moves: a paused simulation (a lockstep plant waiting for
    # a recorder), not blind, until both move again
    w3 = SensorWatchdog(50, 1000, use_sim_time=True)
    w3.sample(0, 0)
    for wall in range(100, 1600, 100):
        assert w3.check(wall, 10) == (None, None)
    assert w3.paused(1500) and not w3.blind and not w3.paused(1000)
    w3.sample(20, 1600)
    assert w3.check(1600, 20) == (None, None) and not w3.paused(1600)
    # the same stillness with the plant's publishers gone: the no /clock fault; and once in
    # it, samples that stop do not end it, only the clock moving again does
    for wall in range(1700, 2800, 100):
        w3.check(wall, 20, sources=lambda w=wall: w < 2000)
    assert w3.reason == NO_CLOCK and not w3.paused(2800)
    w4 = SensorWatchdog(50, 1000, use_sim_time=True)
    w4.sample(0, 0)
    for wall in range(100, 1300, 100):
        w4.sample(0, wall)                               # samples on a still clock
        w4.check(wall, 10)
    assert w4.reason == NO_CLOCK
    for wall in range(1300, 3000, 100):                  # then the samples stop too
        assert w4.check(wall, 10) == (None, None) and w4.reason == NO_CLOCK
    assert w4.check(3000, 20) == (None, NO_CLOCK)        # the clock moves: it sees again
    # a check that came late (the process stalled) is not the clock standing still
    w2 = SensorWatchdog(50, 1000, use_sim_time=True)
    w2.sample(0, 0)
    w2.check(0, 5)
    assert w2.check(5000, 5) == (None, None)
