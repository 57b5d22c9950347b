"""The controller's lifecycle policy (nodes/lifecycle.py) without DDS: its transitions are rcl's
managed-node state machine (checked against rcl's own, in-process), the command gate, the fault
latch and the diagnostics it adds."""
import numpy as np
import pytest
from rclpy.lifecycle import LifecycleNode

from mr_halfcar_ros.nodes import lifecycle as lc


def test_transitions_are_rcls_primary_state_machine(ros_context):
    """Each transition of TRANSITIONS, its start states and the primary state its success
    reaches, read from rcl's transition graph (through the intermediate state)."""
    node = LifecycleNode("lifecycle_table", context=ros_context)
    try:
        graph = node._state_machine.transition_graph   # (id, label, start, s_label, goal, g_label)
        success = {t[3]: t[5] for t in graph if t[1] == "transition_success"}
        rcl: dict = {}
        for _, label, _, start, _, via in graph:
            if not label.startswith("transition_"):
                sources, goal = rcl.setdefault(label, (set(), success[via]))
                assert goal == success[via]
                sources.add(start)
        # a callback's error: ErrorProcessing, from every intermediate state that has one
        failing = {t[3] for t in graph if t[1] == "transition_error"}
        rcl["error"] = ({t[3] for t in graph if not t[1].startswith("transition_")
                         and t[5] in failing}, success["errorprocessing"])
        assert rcl == {k: (set(v[0]), v[1]) for k, v in lc.TRANSITIONS.items()}
        assert set(lc.STATES) == {t[3] for t in graph} - set(success) | {lc.FINALIZED}
        # what the node offers in each state as it walks through them
        for step, state in ((None, lc.UNCONFIGURED), ("configure", lc.INACTIVE),
                            ("activate", lc.ACTIVE), ("shutdown", lc.FINALIZED)):
            if step is not None:
                getattr(node, f"trigger_{step}")()
            assert node._state_machine.current_state[1] == state
            offered = {t[1] for t in node._state_machine.available_transitions}
            assert offered == {k for k, (src, _) in lc.TRANSITIONS.items()
                               if state in src and k != "error"}
    finally:
        node.destroy_node()


def test_a_transition_the_state_does_not_have_is_refused_and_changes_nothing():
    life = lc.ControllerLifecycle()
    for label in ("activate", "deactivate", "cleanup"):
        with pytest.raises(ValueError, match="not allowed from 'unconfigured'"):
            life.transition(label)
    assert life.state == lc.UNCONFIGURED and life.history == []
    life.transition("configure")
    life.transition("shutdown")
    with pytest.raises(ValueError):
        life.transition("configure")
    assert life.history == [("configure", lc.INACTIVE), ("shutdown", lc.FINALIZED)]


def test_the_gate_passes_the_law_only_while_active():
    life = lc.ControllerLifecycle()
    law = np.array([0.25, 1.75])
    np.testing.assert_array_equal(life.gate(law, 0.5), [0.5, 0.5])    # unconfigured
    life.transition("configure")
    np.testing.assert_array_equal(life.gate(law, 0.5), [0.5, 0.5])
    life.transition("activate")
    assert life.gate(law, 0.5) is law
    life.transition("deactivate")
    np.testing.assert_array_equal(life.gate(law, 0.8), [0.8, 0.8])    # today's failsafe_current
    assert life.n_failsafe_answers == 3


def test_a_fault_deactivates_an_active_node_once_and_activation_clears_it():
    life = lc.ControllerLifecycle()
    life.transition("configure")
    assert life.on_fault("segment", "Traceback\nRuntimeError: boom\n") == (False, True)
    life.transition("activate")                      # activation acknowledges the fault
    assert life.fault is None
    assert life.on_fault("truth", "Traceback\nRuntimeError: boom\n") == (True, True)
    assert life.fault == "truth: RuntimeError: boom"
    life.transition("deactivate")
    assert life.on_fault("truth", "KeyError: 3") == (False, False)   # same episode
    assert life.fault == "truth: KeyError: 3" and life.n_faults == 3


def test_status_adds_the_state_and_keeps_a_worse_level():
    life = lc.ControllerLifecycle()
    vals = {"commands": 4}
    level, msg, out = life.status(0, "ok", vals, 0.5)
    assert (level, msg) == (1, "unconfigured: no commands (configure and activate to control)")
    assert out["lifecycle_state"] == "unconfigured" and out["commands"] == 4
    life.transition("configure")
    level, msg, _ = life.status(1, "no sensor data yet", vals, 0.5)
    assert level == 1 and msg.startswith("inactive: commanding the fail-safe current 0.5 A")
    assert msg.endswith("; no sensor data yet")
    assert life.status(2, "incompatible QoS", vals, 0.5)[:2] == (2, "incompatible QoS")
    life.transition("activate")
    assert life.status(0, "ok", vals, 0.5)[:2] == (0, "ok")
    life.on_fault("truth", "RuntimeError: boom")
    life.transition("deactivate")
    level, msg, out = life.status(0, "ok", vals, 0.5)
    assert level == 2 and "unhandled fault (truth: RuntimeError: boom)" in msg
    assert out["unhandled_faults"] == 1
