"""The lockstep plant never waits longer than its stated timeouts, and a restarted plant or a
restarted controller takes over a running graph cleanly (issue 16, items 2 and 3).

Waits are measured in wall time against the stated bound `command_timeout` (1 s here); the
margin allowed for a loaded machine is one more `command_timeout` (derived from the bound: the
watchdog polls every min(timeout / 4, 50 ms), so an idle machine overshoots by at most 50 ms).
While the plant waits, its time stands still (plant time: no sample is published)."""
import time

from helpers import spin_until
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program
from mr_halfcar_ros.nodes.scheduler import State

TIMEOUT = 1.0
BOUND = 2 * TIMEOUT                    # the stated timeout plus a margin of one timeout


def _plant(ctx, **params):
    return PlantNode(context=ctx, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("command_timeout", value=TIMEOUT),
        Parameter("wait_for_controller", value=0.0),
        *[Parameter(k, value=v) for k, v in params.items()]])


def _controller(ctx):
    return ControllerNode(context=ctx, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("algorithm", value="skyhook")])


def _spin_both(ex, ex_a, until, what, limit=60.0):
    end = time.monotonic() + limit
    while not until():
        assert time.monotonic() < end, what
        ex.spin_once(timeout_sec=0.002)
        ex_a.spin_once(timeout_sec=0.002)


def _run_measuring_waits(ex, plant, until, limit=120.0):
    """Spin until `until()`; returns [(state, wall s)] of every stall longer than 20 ms: a
    stretch of wall time in which the plant's time stood still (no step), with the state it
    stood in (a lockstep graph cycles through many waits within one executor turn)."""
    waits, k, since, state = [], plant.k_global, time.monotonic(), plant.state
    end = time.monotonic() + limit
    while not until():
        assert time.monotonic() < end, f"not done; stalls so far {waits}"
        ex.spin_once(timeout_sec=0.005)
        now = time.monotonic()
        if plant.k_global != k or plant.state is not state or until():
            if now - since > 0.02:
                waits.append((state, now - since))
            k, since, state = plant.k_global, now, plant.state
    return waits


def test_lockstep_plant_without_controller_waits_no_longer_than_its_timeouts(ros_context,
                                                                               graph):
    plant = graph(_plant(ros_context))
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(plant)
    plant.begin(make_program([2.0, 3.0, 4.0], "in", 1.0, 0.5, 0.3))
    waits = _run_measuring_waits(ex, plant, lambda: plant.done)
    # every segment start waited for its acknowledgement, the first control instant for its
    # command; then it ran on without waiting (degraded): nothing else stood still
    # (a stall in RUN is the machine's scheduling, bounded too)
    waiting = [w for w in waits if w[0] is not State.RUN]
    assert [w[0] for w in waiting] == [State.WAIT_ACK, State.WAIT_CMD, State.WAIT_ACK,
                                       State.WAIT_ACK], waits
    assert plant.n_timeouts == 1 and plant.degraded
    assert all(wall <= BOUND for _, wall in waiting), waits
    # and it did wait for them (measured from the first look after the wait began, which a
    # loaded machine may delay: half the timeout at least)
    assert all(wall >= TIMEOUT / 2 for _, wall in waiting), waits
    assert all(wall <= BOUND for _, wall in waits), waits


def _clean_results(ctx, add, program):
    plant = add(_plant(ctx, wait_for_controller=30.0))
    ctrl = add(_controller(ctx))
    ex = add(EventsExecutor(context=ctx))
    ex.add_node(plant)
    ex.add_node(ctrl)
    plant.begin(program)
    spin_until(ex, lambda: plant.done, 120.0, "the clean run did not finish")
    assert plant.n_timeouts == 0
    return plant.results


def test_restarted_lockstep_plant_is_controlled_by_the_surviving_controller(ros_context, graph):
    """Plant A dies in the middle of its program; plant B (a new node) runs the same program
    from t = 0. The surviving controller detects the new program (acknowledges it, forgets
    A's stamps, resets): B runs without a single timeout and its results are those of a clean
    graph, to the last bit."""
    program = make_program([2.0, 3.0], "in", 0.5, 0.25, 0.3)
    ctx = ros_context
    ctrl = graph(_controller(ctx))
    a = _plant(ctx, wait_for_controller=30.0)
    ex, ex_a = graph(EventsExecutor(context=ctx)), EventsExecutor(context=ctx)
    ex.add_node(ctrl)
    ex_a.add_node(a)
    a.begin(program)
    _spin_both(ex, ex_a, lambda: a.k_global > 700, "plant A did not run")   # in segment 1
    a.destroy_node()                  # never spun again: as if killed
    ex_a.shutdown()
    b = graph(_plant(ctx, wait_for_controller=30.0))
    ex.add_node(b)
    b.begin(program)
    waits = _run_measuring_waits(ex, b, lambda: b.done)
    assert b.n_timeouts == 0 and all(w[1] <= BOUND for w in waits), waits
    assert ctrl.n_new_programs == 1 and ctrl.n_late_segments == 0
    got = b.results
    ex.remove_node(ctrl)
    ex.remove_node(b)
    b.destroy_node()
    ctrl.destroy_node()
    assert got == _clean_results(ctx, graph, program)


def test_restarted_controller_takes_over_a_running_lockstep_plant(ros_context, graph):
    """Controller A dies in the middle of a segment: the plant waits no longer than its timeout,
    runs on degraded; controller B joins, the plant waits for each command again, and B
    acknowledges the next segment in time (no acknowledgement timeout)."""
    ctx = ros_context
    plant = graph(_plant(ctx, wait_for_controller=30.0))
    a = _controller(ctx)
    ex, ex_a = graph(EventsExecutor(context=ctx)), EventsExecutor(context=ctx)
    ex.add_node(plant)
    ex_a.add_node(a)
    plant.begin(make_program([2.0, 3.0], "in", 2.0, 1.0, 0.3))
    _spin_both(ex, ex_a, lambda: plant.k_global > 300, "no control")
    a.destroy_node()                  # never spun again: as if killed
    ex_a.shutdown()
    waits = _run_measuring_waits(ex, plant, lambda: plant.degraded, 30.0)
    assert waits and waits[-1][0] is State.WAIT_CMD and waits[-1][1] <= BOUND, waits
    b = graph(_controller(ctx))
    ex.add_node(b)
    spin_until(ex, lambda: not plant.degraded, 60.0, "the new controller did not take over")
    assert plant.k_global < 2000, "taken over only after the segment"
    n_timeouts = plant.n_timeouts
    waits = _run_measuring_waits(ex, plant, lambda: plant.done)
    assert plant.n_timeouts == n_timeouts and all(w[1] <= BOUND for w in waits), waits
    assert (2_000_000_000, 1) in b.acked and not b.unacked, "segment 1 not acknowledged"
    assert b.n_cmds >= 500 and b.n_late_segments == 0
