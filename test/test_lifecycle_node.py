"""The controller as a managed node (issue 17, item 5), in-process with real executors and a real
lockstep plant: transitions through its lifecycle services (change_state, get_state), what it
publishes in each state, an invalid transition refused, an unhandled fault taking it to inactive,
`mr-halfcar-run --hold-inactive` against the batch engine, and the launch description."""
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from helpers import console, spin_until, start_process
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.experimental import EventsExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from test_nodes_controller import _graph

from mr_halfcar_ros.control.interface import Controller
from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.launch_spec import node_specs
from mr_halfcar_ros.nodes.plant_node import make_program
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.params import load_controller_params, load_model_params

DT_NS = 1_000_000
CE = 2                                   # plant samples per control period
FAILSAFE = load_controller_params().failsafe_current
LAW = 0.7                                # the active law's constant current (passive 0.7 A)
RESET_FAILS = {"on": False}
CMD_TOPIC = "/halfcar/damper_current_cmd"


class ResetFails(Controller):
    """A constant current whose reset raises while RESET_FAILS is on: an exception that escapes
    the node's sample processing (the runtime contains only the law's step)."""
    name = "reset_fails"
    output = "current"

    def currents(self, est):
        return np.full((self.n, 2), LAW)

    def reset(self, mask=None):
        if RESET_FAILS["on"]:
            raise RuntimeError("reset_fails: simulated fault")


class Lifecycle:
    """A client of the controller's lifecycle services on the test's executor."""

    def __init__(self, node, ex, target="/controller", timeout=20.0, procs=()):
        self.ex = ex
        self.change = node.create_client(ChangeState, f"{target}/change_state")
        self.get = node.create_client(GetState, f"{target}/get_state")
        spin_until(ex, lambda: self.change.service_is_ready() and self.get.service_is_ready(),
                   timeout=timeout, what=f"no lifecycle services of {target}", procs=procs)

    def _call(self, client, req):
        fut = client.call_async(req)
        spin_until(self.ex, fut.done)
        return fut.result()

    def state(self) -> str:
        return self._call(self.get, GetState.Request()).current_state.label

    def set(self, label: str = "", tid: int = 0) -> bool:
        req = ChangeState.Request(transition=Transition(id=tid, label=label))
        return self._call(self.change, req).success


def _diagnostics(node):
    seen = []
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: seen.extend(
        s for s in m.status if "controller" in s.name), 100)
    return seen


def _value(status, key):
    return next(v.value for v in status.values if v.key == key)


def _blocks(cmds):
    """The command values of cmds (stamp, pair) as runs: [(value, count), ...]."""
    runs: list = []
    for _, c in cmds:
        if runs and runs[-1][0] == c:
            runs[-1][1] += 1
        else:
            runs.append([c, 1])
    return [tuple(r) for r in runs]


def test_transitions_through_the_services_and_what_each_state_publishes(ros_context, graph):
    plant, controller, client, cmds, ex = _graph(
        ros_context, graph, autostart=False, algorithm="passive", passive_current=LAW)
    plant.sched.command_timeout_ns = 2_000_000_000
    life = Lifecycle(client.node, ex)
    # unconfigured: no command publisher on the graph (to the plant: no controller yet)
    assert life.state() == "unconfigured"
    assert controller.count_publishers(CMD_TOPIC) == 0
    assert not plant.sub_cmd.get_publisher_count()
    # an invalid transition: refused (by id: rclpy 7.1 would raise out of the executor, #1209;
    # by label), the node still serves and its state is unchanged
    assert not life.set(tid=Transition.TRANSITION_ACTIVATE)
    assert not life.set("deactivate")
    assert life.state() == "unconfigured" and controller.lifecycle.state == "unconfigured"

    assert life.set("configure") and life.state() == "inactive"
    spin_until(ex, lambda: len(cmds) >= 1)                 # the fail-safe on entering inactive
    assert cmds.pop(0)[1] == (FAILSAFE, FAILSAFE)
    plant.begin(make_program([2.0], "in", 60.0, 1.0, 0.3))
    spin_until(ex, lambda: len(cmds) >= 100)               # inactive: the fail-safe current
    assert life.set("activate") and life.state() == "active"
    n = len(cmds)
    spin_until(ex, lambda: len(cmds) >= n + 100)           # active: the law's
    assert life.set("deactivate") and life.state() == "inactive"
    n = len(cmds)
    spin_until(ex, lambda: len(cmds) >= n + 100)
    assert plant.n_timeouts == 0                           # every control instant answered
    # inactive -> active -> inactive: one switch each way, whatever the service timing; the
    # fail-safe on deactivation (stamped now) is inside the last block
    (v1, n1), (v2, n2), (v3, n3) = _blocks(cmds)
    assert (v1, v2, v3) == ((FAILSAFE, FAILSAFE), (LAW, LAW), (FAILSAFE, FAILSAFE))
    assert min(n1, n2, n3) >= 100
    # each control instant answered, in every state: stamps 0, 2, 4 ... ms, plus that one
    stamps = [st for st, _ in cmds]
    instants = range(0, max(stamps) + 1, CE * DT_NS)
    assert set(instants) <= set(stamps) and len(stamps) - len(instants) <= 1
    # shutdown: finalized, nothing more is published although the plant runs on
    diags = _diagnostics(client.node)
    controller.publish_diagnostics()
    spin_until(ex, lambda: diags)                          # the subscription is matched
    assert _value(diags[-1], "lifecycle_state") == "inactive"
    assert life.set("shutdown") and life.state() == "finalized"
    n, k = len(cmds), plant.k_global
    controller.publish_diagnostics()
    # the plant waits command_timeout (2 s wall, two diagnostics periods), then runs on
    spin_until(ex, lambda: plant.k_global >= k + 20 or plant.done, timeout=60.0)
    assert len(cmds) == n
    assert not any(_value(d, "lifecycle_state") == "finalized" for d in diags)
    assert controller.count_publishers(CMD_TOPIC) == 0
    assert not life.set("configure") and life.state() == "finalized"
    plant.stop()


def test_an_unhandled_fault_takes_the_controller_to_inactive(ros_context, graph):
    plant, controller, client, cmds, ex = _graph(
        ros_context, graph, algorithm="test_lifecycle_node:ResetFails")
    node = client.node
    life = Lifecycle(node, ex)
    diags = _diagnostics(node)
    assert life.state() == "active"                        # autostart (the default)
    plant.sched.command_timeout_ns = 2_000_000_000
    program = make_program([2.0, 3.0], "in", 0.4, 0.2, 0.3) + make_program(
        [2.0], "in", 60.0, 1.0, 0.3, first_index=2)

    def on_segment_start(seg):                             # the fault at segment 1's reset
        RESET_FAILS["on"] = seg.index == 1
    plant.on_segment_start = on_segment_start
    try:
        plant.begin(program)
        spin_until(ex, lambda: controller.lifecycle.n_faults >= 1)
        assert life.state() == "inactive"
        spin_until(ex, lambda: any(d.level == b"\x02" and "unhandled fault" in d.message
                                   for d in diags))
    finally:
        RESET_FAILS["on"] = False
    spin_until(ex, lambda: plant.sched.index == 2 and len(cmds) >= 500)
    seg1 = 400 * DT_NS                                     # segment 1 starts at 0.4 s
    before = [c for s, c in cmds if s < seg1]
    after = [c for s, c in cmds if s >= seg1]
    assert before and all(c == (LAW, LAW) for c in before)
    assert len(after) > 200 and all(c == (FAILSAFE, FAILSAFE) for c in after)
    assert plant.n_timeouts <= 1                           # the one sample whose processing failed
    text = next(d for d in diags if "unhandled fault" in d.message)
    assert "RuntimeError: reset_fails: simulated fault" in text.message
    assert _value(text, "lifecycle_state") == "inactive"
    # a supervisor activates it again: the law is back, the fault cleared
    assert life.set("activate") and life.state() == "active"
    n = len(cmds)
    spin_until(ex, lambda: len(cmds) >= n + 50)
    assert cmds[-1][1] == (LAW, LAW) and controller.lifecycle.fault is None
    plant.stop()


def test_hold_inactive_lockstep_run_is_the_batch_at_the_failsafe_current():
    out = run_graph.run(run_graph.build_parser().parse_args([
        "--quiet", "--hold-inactive", "--controllers", "skyhook", "--phases", "in",
        "--freqs", "2.0:4.0:2.0", "--dwell", "0.6", "--eval-window", "0.3"]))
    s = out["summary"]
    assert s["controller_state"] == "inactive"
    assert s["command_timeouts"] == 0 and s["steps"] == 2 * 600
    cp = load_controller_params(overrides={"algorithm": "passive",
                                           "passive_current": FAILSAFE})
    scen = [Scenario(cp, seg["phase"], seg["frequency_hz"], seed=seg["seed"])
            for seg in out["segments"]]
    T = run_batch(scen, load_model_params(), dwell=0.6, eval_window=0.3).T
    for j, seg in enumerate(out["segments"]):
        for name in ("T_vs", "T_ws", "T_as", "T_es"):
            assert seg[name] == pytest.approx(T[name][j], rel=1e-9, abs=0), (seg, name)
    # skyhook itself would have given other numbers: the run really was held
    sky = [Scenario(out["configs"][0].cp, seg["phase"], seg["frequency_hz"], seed=seg["seed"])
           for seg in out["segments"]]
    T_sky = run_batch(sky, load_model_params(), dwell=0.6, eval_window=0.3).T
    assert np.all(np.abs(np.asarray(T_sky["T_vs"]) - np.asarray(T["T_vs"])) > 1e-6)


@pytest.mark.parametrize("autostart", ["true", "false"])
def test_the_launch_files_start_the_controller_as_a_lifecycle_node(ros_context, graph,
                                                                   autostart):
    specs = {s.name: s for s in node_specs("realtime", {"autostart": autostart})}
    ctrl = specs["controller"]
    assert ctrl.lifecycle and not specs["plant"].lifecycle
    values = {k: v for p in ctrl.parameters if isinstance(p, dict) for k, v in p.items()}
    node = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()]))
    assert node.lifecycle.state == ("active" if autostart == "true" else "unconfigured")
    assert node._state_machine.current_state[1] == node.lifecycle.state
    with pytest.raises(ValueError, match="autostart must be true or false"):
        node_specs("lockstep", {"autostart": "yes please"})


def test_the_executable_waits_unconfigured_and_exits_when_shut_down(ros_context, graph):
    """`mr-halfcar-controller -p autostart:=false`, driven by its services from here."""
    proc = start_process(console("mr-halfcar-controller", "mr_halfcar_ros.nodes.controller_node")
                         + ["--ros-args", "-r", "__node:=managed_ctrl", "-p", "autostart:=false"])
    try:
        node = graph(Node("lifecycle_driver", context=ros_context))
        ex = graph(EventsExecutor(context=ros_context))
        ex.add_node(node)
        # start-up (imports, warm-up) takes seconds, more on a loaded machine
        life = Lifecycle(node, ex, "/managed_ctrl", timeout=120.0, procs=[proc])
        assert life.state() == "unconfigured"
        assert life.set("configure") and life.state() == "inactive"
        assert life.set("shutdown")
        out = proc.communicate(timeout=60)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert "lifecycle: finalized" in out and "Traceback" not in out


def test_cleanup_destroys_the_endpoints_and_configure_makes_them_again(ros_context, graph):
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("autostart", value=False)]))

    def endpoints():
        """The node's own halfcar publishers, subscriptions and its timers."""
        return (sorted(p.topic_name for p in ctrl.publishers if "halfcar/" in p.topic_name),
                sorted(s.topic_name for s in ctrl.subscriptions if "halfcar/" in s.topic_name),
                len(list(ctrl.timers)))
    bare = endpoints()
    assert CMD_TOPIC not in bare[0] and bare[1] == []
    for _ in range(2):
        assert ctrl.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert ctrl.lifecycle.state == "inactive"
        pubs, subs, timers = endpoints()
        assert set(pubs) - set(bare[0]) == {CMD_TOPIC, "/halfcar/segment_ack"}
        assert "/halfcar/excitation_segment" in subs and "/halfcar/sensors/imu_body_front" in subs
        assert len(subs) == 6 and timers == bare[2] + 2        # ack, sensor watchdog
        stale = [t.callback for t in ctrl._endpoints if type(t).__name__ == "Timer"]
        assert ctrl.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert ctrl.lifecycle.state == "unconfigured" and endpoints() == bare
        # a timer event the executor took before the cleanup, served after it (a stress run
        # saw the ack timer's own cancel() raise InvalidHandle at shutdown): nothing happens
        failsafe = ctrl.n_failsafe_cmds, ctrl.n_idle_cmds
        for callback in stale:
            callback()
        assert ctrl.lifecycle.n_faults == 0
        assert (ctrl.n_failsafe_cmds, ctrl.n_idle_cmds) == failsafe
