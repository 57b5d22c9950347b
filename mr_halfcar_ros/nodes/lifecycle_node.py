"""The controller node's rclpy lifecycle hooks (a mixin before rclpy's LifecycleNode): the
transition callbacks that make and destroy the node's endpoints, the fault guard around its
message callbacks, the fail-safe command on entering inactive, and `autostart`. The policy itself
(which state publishes what, faults) is nodes/lifecycle.py; the node supplies `_make_endpoints()`
(its subscriptions, timers and command publishers, returned as a list) and its counters.

Services (rcl's, under the node's name): ~/change_state, ~/get_state, ~/get_available_states,
~/get_available_transitions, ~/get_transition_graph; transitions are announced on
~/transition_event. `ros2 lifecycle set /controller deactivate` on a ROS install.

rclpy's wheel here (7.1) raises RCLError out of the executor when ~/change_state is asked for a
transition by an id that the current state does not have (ros2/rclpy#1209, fixed upstream by
#1319): the request is checked first here and refused with success = false, as rclcpp does.
"""
from __future__ import annotations

import traceback
from typing import Any

from lifecycle_msgs.srv import ChangeState
from rclpy.lifecycle import TransitionCallbackReturn

from mr_halfcar_ros.nodes.lifecycle import ControllerLifecycle

SUCCESS = TransitionCallbackReturn.SUCCESS


class ManagedController:
    """Mixin for ControllerNode(ManagedController, LifecycleNode)."""

    lifecycle: ControllerLifecycle
    _endpoints: list

    def _setup_lifecycle(self: Any) -> None:
        """Call at the end of __init__: the checked change_state service, then `autostart`."""
        self.lifecycle = ControllerLifecycle()
        self._endpoints = []
        self._endpoint_set = 0                 # counts the sets made and destroyed (guard)
        srv = self._service_change_state
        srv.callback = self._checked_change_state(srv.callback)
        if self.get_parameter("autostart").value:
            for step, trigger in (("configure", self.trigger_configure),
                                  ("activate", self.trigger_activate)):
                if trigger() != SUCCESS:
                    raise ValueError(f"autostart: {step} failed (see the log above)")

    def _checked_change_state(self: Any, serve):
        def checked(req: ChangeState.Request, resp: ChangeState.Response):
            tid = req.transition.id
            if not req.transition.label and tid not in [
                    t[0] for t in self._state_machine.available_transitions]:
                self.get_logger().warning(
                    f"lifecycle: transition {tid} is not available in state "
                    f"{self._state_machine.current_state[1]!r}: refused")
                resp.success = False
                return resp
            return serve(req, resp)
        return checked

    # ------------------------------------------------------------------ transitions
    def on_configure(self: Any, state) -> TransitionCallbackReturn:
        self._endpoints = self._make_endpoints()
        self.lifecycle.transition("configure")
        if not self.get_parameter("autostart").value:
            self._publish_failsafe()           # held inactive: the dampers get the safe current
        self._transitioned()
        return SUCCESS

    def on_activate(self: Any, state) -> TransitionCallbackReturn:
        if self.n_samples:
            # the law ran on commands that were never applied (inactive): its adaptive state
            # starts from rest; the estimator, fed while inactive, carries on
            self.runtime.controller.reset()
        self.lifecycle.transition("activate")
        self._transitioned()
        return SUCCESS

    def on_deactivate(self: Any, state) -> TransitionCallbackReturn:
        self.lifecycle.transition("deactivate")
        self._publish_failsafe()
        self._transitioned()
        return SUCCESS

    def on_cleanup(self: Any, state) -> TransitionCallbackReturn:
        self._drop_endpoints()
        self.lifecycle.transition("cleanup")
        self._transitioned()
        return SUCCESS

    def on_shutdown(self: Any, state) -> TransitionCallbackReturn:
        if self.lifecycle.state == "active":
            self._publish_failsafe()
        self._drop_endpoints()
        self.lifecycle.transition("shutdown")
        self.get_logger().info("lifecycle: finalized (nothing more is published)")
        return SUCCESS

    def on_error(self: Any, state) -> TransitionCallbackReturn:
        """A transition callback raised (rclpy: ERROR): endpoints gone, back to unconfigured."""
        self.get_logger().error(f"lifecycle: a transition from {state.label!r} failed: "
                                f"endpoints destroyed, unconfigured")
        self._drop_endpoints()
        self.lifecycle.transition("error")
        return SUCCESS

    def _transitioned(self: Any) -> None:
        self.get_logger().info(f"lifecycle: {self.lifecycle.state}")
        self.publish_diagnostics()

    def _drop_endpoints(self: Any) -> None:
        self._endpoint_set += 1                # their callbacks still queued do nothing
        for e in self._endpoints:
            kind = type(e).__name__
            {"Subscription": self.destroy_subscription, "Timer": self.destroy_timer,
             "Publisher": self.destroy_publisher}[kind](e)
        self._endpoints, self.inputs = [], []
        self.pub_cmd = self.pub_ack = self.send_cmd = None

    def _publish_failsafe(self: Any) -> None:
        """One fail-safe command now (a damper driver holds the last command it got)."""
        if self.send_cmd is None:
            return
        i = float(self.cp.failsafe_current)
        self.send_cmd(self.cmd_codec.encode(self.now_ns(), [i, i]))
        self.n_failsafe_cmds += 1

    # ------------------------------------------------------------------ faults
    def guard(self: Any, where: str, callback):
        """`callback` of an endpoint made on `configure`, with any exception it lets out taken
        as an unhandled fault (below). Once the endpoints are destroyed (cleanup, shutdown,
        error) it does nothing: the executor can still hand out an event it took before the
        destruction (a timer's: its `cancel` then raises InvalidHandle, seen at shutdown on a
        busy machine), and the callback would act on endpoints that are gone."""
        made = self._endpoint_set

        def guarded(*args) -> None:
            if made != self._endpoint_set:
                return
            try:
                callback(*args)
            except Exception:
                self._unhandled(where, traceback.format_exc())
        return guarded

    def _unhandled(self: Any, where: str, text: str) -> None:
        """A fault the node cannot handle: logged (in full once per episode), ERROR on
        /diagnostics, and an active node deactivates (fail-safe current) until activated."""
        deactivate, first = self.lifecycle.on_fault(where, text)
        if first:
            self.get_logger().error(f"unhandled fault in {where}: going inactive at the "
                                    f"fail-safe current {self.cp.failsafe_current:g} A\n"
                                    f"{text.rstrip()}")
        if deactivate:
            self.trigger_deactivate()
        elif first:
            self.publish_diagnostics()
