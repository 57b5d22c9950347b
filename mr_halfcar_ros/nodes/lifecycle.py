"""The controller's managed-node (lifecycle) policy as a plain class, without rclpy: which state
allows what, what the node publishes in it, and an unhandled fault taking it back to inactive.

States are the primary states of the ROS 2 managed-node design (design.ros2.org "Managed nodes";
lifecycle_msgs/State); the transitions themselves are rcl's state machine (nodes/lifecycle_node.py
drives this class from its callbacks, so the two cannot disagree):

- unconfigured: no endpoints on the halfcar topics (to a plant: no controller); no commands.
- inactive: every endpoint (samples processed, segments acknowledged); the fail-safe current at
  every control instant of the sample stream, stamped like the law's command would be (a
  lockstep plant advances on it), and once at once on entering the state (from active, or on
  configure when not autostarting).
- active: the control law's commands.
- finalized: no endpoints; nothing published, not even diagnostics.

An exception that escapes the node's own processing of a message (a fault the node cannot handle,
e.g. a law whose reset raises) takes an active node to inactive: fail-safe current, ERROR on
/diagnostics until a supervisor activates it again (which clears the fault).
"""
from __future__ import annotations

from typing import Any

import numpy as np

UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED = "unconfigured", "inactive", "active", "finalized"
STATES = (UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED)

# the primary-state changes of the managed-node design: transition label -> (from, to)
TRANSITIONS = {
    "configure": ((UNCONFIGURED,), INACTIVE),
    "cleanup": ((INACTIVE,), UNCONFIGURED),
    "activate": ((INACTIVE,), ACTIVE),
    "deactivate": ((ACTIVE,), INACTIVE),
    "shutdown": ((UNCONFIGURED, INACTIVE, ACTIVE), FINALIZED),
    "error": ((UNCONFIGURED, INACTIVE, ACTIVE), UNCONFIGURED),   # ErrorProcessing succeeded
}


class ControllerLifecycle:
    """The state and fault latch of one controller node."""

    def __init__(self) -> None:
        self.state = UNCONFIGURED
        self.fault: str | None = None        # the latched unhandled fault ("where: last line")
        self.n_faults = 0                    # unhandled exceptions caught, all episodes
        self.n_failsafe_answers = 0          # control instants answered with the fail-safe
        self.history: list[tuple[str, str]] = []   # (transition, state reached)

    def transition(self, label: str) -> str:
        """Record `label` (a key of TRANSITIONS) taken from the current state; ValueError if the
        design does not allow it from here (rcl refuses those before any callback runs)."""
        sources, goal = TRANSITIONS[label]
        if self.state not in sources:
            raise ValueError(f"transition {label!r} is not allowed from {self.state!r}")
        if label == "activate":
            self.fault = None                # a supervisor's activation acknowledges the fault
        self.state = goal
        self.history.append((label, goal))
        return goal

    @property
    def controls(self) -> bool:
        """The law's commands reach the dampers (active)."""
        return self.state == ACTIVE

    @property
    def has_endpoints(self) -> bool:
        return self.state in (INACTIVE, ACTIVE)

    @property
    def finalized(self) -> bool:
        return self.state == FINALIZED

    def gate(self, currents: np.ndarray, failsafe: float) -> np.ndarray:
        """The currents to publish for the law's `currents` (2,): the law's when active, else
        the fail-safe current `failsafe` on both dampers."""
        if self.state == ACTIVE:
            return currents
        self.n_failsafe_answers += 1
        return np.full(2, float(failsafe))

    def on_fault(self, where: str, text: str) -> tuple[bool, bool]:
        """An unhandled exception in `where` (its traceback `text`). Returns (deactivate: the node
        must go to inactive now, first: the first of an episode, to be logged in full)."""
        self.n_faults += 1
        first = self.fault is None
        last = (text.rstrip().splitlines() or [""])[-1]
        self.fault = f"{where}: {last}"
        return self.state == ACTIVE, first

    def status(self, level: int, msg: str, vals: dict[str, Any],
               failsafe: float) -> tuple[int, str, dict]:
        """The node's diagnostics (REP-107 level, message, values) with the lifecycle's part:
        ERROR while a fault is latched, WARN while not controlling otherwise."""
        vals = {**vals, "lifecycle_state": self.state, "unhandled_faults": self.n_faults,
                "failsafe_answers": self.n_failsafe_answers}
        i = f"{failsafe:g} A"
        if self.fault is not None and self.state != ACTIVE:
            own = (2, f"unhandled fault ({self.fault}): inactive at the fail-safe current {i} "
                      f"until activated")
        elif self.state == INACTIVE:
            own = (1, f"inactive: commanding the fail-safe current {i} (activate to control)")
        elif self.state == UNCONFIGURED:
            own = (1, "unconfigured: no commands (configure and activate to control)")
        else:
            return level, msg, vals
        if level > own[0]:
            return level, msg, vals
        return own[0], own[1] if msg == "ok" else f"{own[1]}; {msg}", vals
