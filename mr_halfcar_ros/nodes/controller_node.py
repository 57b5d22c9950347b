"""Controller node: the embedded 500 Hz semi-active controller (core `ControllerRuntime`).

Inputs: the five sensor topics, synchronised by exact header stamp (sample k is processed once
all five messages with its stamp have arrived; an older incomplete sample is dropped and counted),
or with `ideal_sensing` the ground truth topic instead. Output: the two currents, stamped with
the stamp of the sample they were computed from.

- `trigger: sample` (default, deterministic): the estimator eats every sample; at every control
  instant (segment-local k % control_every == 0) the control law runs and a command is published.
  `trigger: timer`: a 500 Hz timer (node clock; wall, or sim time with use_sim_time) runs the
  control law on the latest estimate (for real-time use; lockstep needs `sample`, since the plant
  waits for the command of exactly its control instant).
- Parameters: every ControllerParams field (descriptors with description and range from
  `params.describe`); all but `ideal_sensing` can be changed at run time (`ros2 param set
  /controller algorithm mixed_fxlms`); a change is validated by `ControllerParams.replace` (invalid
  -> rejected with the reason, the old value stays) and takes effect at the next control instant.
  Adaptive state: switching to mixed_fxlms starts its FIR from zero; changing a mixed_fxlms
  constant keeps the learnt filter when the tap count and c_avg are unchanged (core
  `registry.make_controller`, the law's `adopt`); the velocity estimator always carries on.
  `algorithm` is any name of control/registry.py (docs/controllers.md); every registered law's
  own parameters are declared as `<law>.<name>` (a `module:Class` law's when it is named at
  start), validated against the law's declared specs like the built-ins'.
- A law that raises: the fail-safe current is commanded, the traceback logged once, ERROR on
  /diagnostics until the law works again (`law_failures`); each law call is timed, calls longer
  than the control period are reported (`slow_law_calls`, `law_call_max_ms`; WARN in real time,
  where they delay commands; in lockstep, with use_sim_time, the values only).
- Segments (`reset_on_segment`, default true): an announcement on the segment topic, stamped with
  the segment's start, arms a reset; the runtime is reset before processing the first sample whose
  stamp is >= that start, so each segment starts from rest as in the batch engine. The controller
  acknowledges each announcement on /halfcar/segment_ack once its input subscriptions are matched
  (the lockstep plant waits for this before the segment's first sample). With reset_on_segment
  false (a real vehicle) announcements are acknowledged and ignored.
- Safety (core safety.py, via ControllerRuntime): an implausible sample (NaN/inf, |a| >
  max_acceleration, |pitch rate| > max_pitch_rate, |stroke| > damper_travel) is rejected, the
  estimator holds its last good state (`rejected_samples`); every command is finite and in
  [0, i_max] (`unsafe_outputs`); a diverged FxLMS filter is reset with a warning
  (`fxlms_weight_resets`). An undecodable message is dropped and counted (`invalid_messages`).
  Stamps per topic (control/stamps.py): not after the last, or `max_stamp_jump` away from it:
  rejected, counted (`stamp_backwards`, `stamp_jumps`), moving nothing.
  Sensor watchdog (nodes/watchdog.py; armed at the first sample): no sample for `sensor_timeout`
  s (wall; with use_sim_time: sim time, or the sim clock still for `clock_timeout` s wall) ->
  blind: `failsafe_current` on both dampers every 20 ms, ERROR on /diagnostics; when data
  returns the estimator restarts from it and control resumes by itself.
- Parameters from a --params-file or -p that no node of the package knows are refused at start.
- QoS (nodes/qos.py): sensors 'auto' = reliable with use_sim_time, else best effort; both match
  the plant's offer; an incompatible-QoS event is an ERROR. Levels: nodes/health.py.
- A managed (lifecycle) node: the endpoints below are made on `configure`; inactive answers with
  the fail-safe current, active with the law; an exception escaping a callback deactivates it.
  `autostart` (default true) configures and activates it at start (nodes/lifecycle*.py).
This module: the endpoints, the control path; functions of the node in nodes/: controller_inputs
(the exact-stamp input callbacks), controller_params (parameters), controller_segments,
controller_faults, controller_status.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode

from mr_halfcar_ros.accel.backend import make_runtime, warm_up
from mr_halfcar_ros.contract import SENSOR_TOPICS
from mr_halfcar_ros.control import registry
from mr_halfcar_ros.nodes import (
    controller_faults,
    controller_inputs,
    controller_params,
    controller_segments,
    declarations,
    health,
    parameters,
    process,
    qos,
    segments,
)
from mr_halfcar_ros.nodes.codec import SensorCodec, codec, truth_from_row
from mr_halfcar_ros.nodes.controller_status import controller_status
from mr_halfcar_ros.nodes.diagnostics import PeriodStats, Stats, diagnostic_array
from mr_halfcar_ros.nodes.endpoints import publisher, raw_publish, ros_name, subscription
from mr_halfcar_ros.nodes.guard import InvalidInput
from mr_halfcar_ros.nodes.lifecycle_node import ManagedController
from mr_halfcar_ros.nodes.stream_input import attach as attach_streams
from mr_halfcar_ros.nodes.watchdog import SensorWatchdog
from mr_halfcar_ros.params import (
    ControllerParams,
    ParameterError,
    describe,
    load_controller_params,
    load_model_params,
)
from mr_halfcar_ros.signals import Estimates, GroundTruth

NODE_NAME = "controller"


def controller_descriptors() -> dict[str, ParameterDescriptor]:
    """ROS descriptors of every ControllerParams field (from params.describe, via the node's
    declaration table: one source of ranges and documentation)."""
    return {p.name: p.descriptor() for p in declarations.controller_table()
            if p.name in describe(ControllerParams)}


class ControllerNode(ManagedController, LifecycleNode):
    def __init__(self, *, context=None, parameter_overrides=None, cli_args=None,
                 node_name: str = NODE_NAME) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         cli_args=cli_args)
        self.table = declarations.controller_table() + controller_params.start_law_table(self)
        parameters.declare(self, self.table,
                           known_elsewhere=declarations.known_to_others("controller"))
        self.law_defaults = {p.name: p.default for p in self.table if "." in p.name}
        try:
            self.cp = load_controller_params(overrides={
                n: self.get_parameter(n).value
                for n in [*describe(ControllerParams), *self.law_defaults]})
            self.mp = load_model_params(self.get_parameter("model_file").value or None)
            registry.check(self.cp)
        except ParameterError as exc:
            raise ValueError(str(exc)) from None
        warm_up(self.mp, self.cp)          # before anyone sees this node: no slow first command
        try:
            self.runtime = make_runtime(self.cp, self.mp, 1, contain=True)
        except Exception as exc:           # a foreign law's constructor: one line, exit 2
            raise ValueError(f"algorithm {self.cp.algorithm!r}: cannot be built: "
                             f"{type(exc).__name__}: {exc}") from None
        self._law_failures_seen = 0
        self._law_failing = False
        self._slow_reported = 0
        self.dt_ns = int(round(self.mp.timing.dt * 1e9))
        self.ce = self.mp.timing.control_every
        self.i_max = self.mp.bouc_wen.i_max
        self.ideal = bool(self.cp.ideal_sensing)
        self.reset_on_segment = bool(self.get_parameter("reset_on_segment").value)
        self.trigger = self.get_parameter("trigger").value
        self.use_sim = use_sim = bool(self.get_parameter("use_sim_time").value)
        self.sensor_rel = sensor_rel = qos.controller_sensor_reliability(
            self.get_parameter("sensor_qos").value, use_sim)
        self.qos_watch = qos.QosWatch(self.get_logger(), lambda: self.publish_diagnostics())
        self.health = health.Health({n: self.get_parameter(n).value for n in health.NAMES})
        self.sensor_codec = SensorCodec()
        self.truth_codec, self.cmd_codec = codec("truth"), codec("current_cmd")
        self.seg_codec, self.ack_codec = codec("segment"), codec("segment_ack")
        self.pub_cmd = self.pub_ack = self.send_cmd = None   # made on configure (_make_endpoints)
        self.pub_params = publisher(self, "run_params")
        self.pub_diag = publisher(self, "diagnostics")
        # sample synchronisation and segment state
        self.pending: dict[int, list] = {}        # stamp -> [row, mask, first arrival wall ns]
        self.stamp_gates: dict = {}               # topic -> its stamp check (stamp_checks.py)
        self.seg_starts: list[tuple[int, int]] = []   # armed (start stamp, index), sorted
        self.seg_start: int | None = None
        self.seg_index = -1
        self.last_stamp: int | None = None
        self.latest_stamp: int | None = None
        self.latest_truth: GroundTruth | None = None
        self.unacked: list[tuple[int, int]] = []
        self.acked: set[tuple[int, int]] = set()
        self._pending_cp: ControllerParams | None = None
        self._full = (1 << len(SENSOR_TOPICS)) - 1
        self.inputs: list = []
        self.stream_in = None                     # the streams input (made on configure)
        self.invalid_input = InvalidInput(self.get_logger().warning)
        self.n_new_programs = 0
        self._new_program: segments.Announcement | None = None
        self._last_ack_wall = 0
        # statistics
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._clock_now = self.get_clock().handle.get_now     # rcl's, for now_ns()
        self.n_samples = 0
        self.n_dropped = 0
        self.n_cmds = 0
        self.n_saturated = 0
        self.n_missed_periods = 0
        self.last_cmd_stamp: int | None = None
        self.sample_stats = PeriodStats(self.mp.timing.dt)
        self.cmd_stats = PeriodStats(1.0 / self.mp.timing.control_rate_hz)
        self.lat_stamp = Stats()
        self.lat_proc = Stats()
        self.create_timer(1.0, self.publish_diagnostics, clock=self.wall)
        # safety: sensor watchdog (wall clock; not in lockstep) and fault counters
        self.n_invalid_msgs = 0
        self.n_sensor_timeouts = 0
        self.n_failsafe_cmds = 0
        self.n_idle_cmds = 0          # the fail-safe current once the plant's program ended
        self.n_late_segments = 0
        self.watch = SensorWatchdog(int(self.cp.sensor_timeout * 1e9),
                                    int(self.get_parameter("clock_timeout").value * 1e9), use_sim)
        self._resets_logged = 0
        self._rejected_reported = 0
        self.seg_dwell_ns: dict[int, int] = {}
        self.seg_end: int | None = None          # end of the current announced segment
        self.program_ended = False
        self._last_diag_wall = 0
        if self.trigger == "timer" and use_sim:
            self.get_logger().warning("trigger 'timer' with use_sim_time: a lockstep plant "
                                      "waits for exact stamps; use trigger 'sample'")
        self._was_steady = False
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        parameters.all_or_nothing_set_parameters(self)   # a mixed request: all or none
        self.publish_run_params()
        self.get_logger().info(
            f"{self.cp.algorithm}, {'ideal sensing' if self.ideal else 'sensor-based'}, trigger "
            f"{self.trigger}, sensor QoS {sensor_rel if not self.ideal else 'reliable'}")
        self._setup_lifecycle()                   # lifecycle_node.py; autostart

    def _make_endpoints(self) -> list:
        """The command publishers, input subscriptions and timers (made on `configure`; message
        callbacks through the lifecycle's fault guard)."""
        g = self.guard
        # lockstep (sim time): deep queues; the command writer keeps 1000 (2000 samples) for a
        # recorder in another process, which the plant keeps within its recorder_lead
        depth = 1000 if self.use_sim else 0
        self.pub_cmd = publisher(self, "current_cmd", min_depth=depth,
                                 event_callbacks=self.qos_watch.publisher(ros_name("current_cmd")))
        self.send_cmd = raw_publish(self.pub_cmd)          # the per-period send (bytes)
        self.pub_ack = publisher(self, "segment_ack")
        # runs while announcements are to be acknowledged (controller_segments.ack_pending
        # cancels it, an announcement resets it): no 100 Hz wake-up during a segment
        self._ack_timer = self.create_timer(0.01, g("ack", self._ack_pending), clock=self.wall)
        self.stream_in = None if self.ideal else attach_streams(self, self.sensor_rel, depth)
        if self.ideal:
            self.inputs = [subscription(self, "truth",
                                        g("truth", controller_inputs.truth_callback(self)),
                                        min_depth=depth)]
        elif self.stream_in is None:
            self.inputs = [subscription(self, key,     # (guarded by the callbacks themselves)
                                        controller_inputs.sensor_callback(self, key, 1 << bit),
                                        reliability=self.sensor_rel, min_depth=depth,
                                        event_callbacks=self.qos_watch.subscription(ros_name(key)))
                           for bit, key in enumerate(SENSOR_TOPICS)]
        made = [self.pub_cmd, self.pub_ack, *self.inputs,
                *(self.stream_in.endpoints if self.stream_in is not None else ()),
                subscription(self, "segment", g("segment", self._on_segment)),
                self._ack_timer]
        if not self.ideal:
            made.append(self.create_timer(min(0.02, self.cp.sensor_timeout / 2.0),
                                          g("sensor watchdog", self._sensor_watchdog),
                                          clock=self.wall))
        if self.trigger == "timer" and self.stream_in is not None:
            # the streams input runs the law at the control instants of its own tick (a 1 kHz
            # timer in real time, the plant's sensor_sync in lockstep): no second timer
            self.get_logger().warning("trigger 'timer' does not apply to the streams input "
                                      "(input_sync): the input stage's own tick runs the law")
        elif self.trigger == "timer":
            made.append(self.create_timer(1.0 / self.mp.timing.control_rate_hz,
                                          g("control timer", self._on_timer)))
        return made

    @property
    def blind(self) -> bool:
        return self.watch.blind

    # ------------------------------------------------------------------ parameters
    def _validate(self, params) -> SetParametersResult:
        return controller_params.validate(self, params)     # nodes/controller_params.py

    def _apply(self, params) -> None:
        controller_params.apply(self, params)

    def publish_run_params(self) -> None:
        self.pub_params.publish(parameters.run_params_msg(self))

    # ------------------------------------------------------------------ inputs
    def _on_segment(self, data: bytes) -> None:
        controller_segments.on_segment(self, data)          # nodes/controller_segments.py

    def _inputs_matched(self) -> bool:
        return all(s.get_publisher_count() > 0 for s in self.inputs)

    def _ack_pending(self) -> None:
        controller_segments.ack_pending(self)

    # ------------------------------------------------------------------ one sample
    def _admit(self, stamp: int) -> int | None:
        """What both input paths (this one and nodes/stream_input.py) do with a sample first: a
        stamp not after the last one is dropped and counted (None); otherwise it is counted and
        feeds the watchdog (recovery), and the wall time is returned, or None while blind (no
        /clock: the fail-safe current stays)."""
        if self.last_stamp is not None and stamp <= self.last_stamp:
            self.n_dropped += 1
            return None
        self.last_stamp = stamp
        self.n_samples += 1
        now_wall = time.monotonic_ns()
        self.sample_stats.tick(now_wall)
        if self.watch.sample(stamp, now_wall):
            controller_faults.recover(self, now_wall)
        return None if self.watch.blind else now_wall

    def _process(self, stamp: int, row: list | None, truth: tuple | None, arrived: int) -> None:
        """Sample `stamp`: `row` its 7 readings (SensorReadings order) as floats, or with
        ideal_sensing `truth` its ground truth row (GroundTruth order); `arrived`: wall ns."""
        now_wall = self._admit(stamp)
        if now_wall is None:
            return
        rt = self.runtime
        controller_segments.enter_segments(self, stamp, rt.reset)
        k = (stamp - self.seg_start) // self.dt_ns
        # row: the 7 readings (SensorReadings order) as floats, None with ideal_sensing
        if self.trigger == "sample":
            out = rt.on_values(k, row) if row is not None else rt.on_truth_values(k, truth)
            if out is not None:
                self._publish_cmd(stamp, out, arrived)
                self._watch_law()
        else:                                     # the 500 Hz timer runs the control law
            if not self.cp.ideal_sensing:
                rt.update_estimates(np.array([row]))
            self.latest_stamp, self._latest_arrival = stamp, arrived
            self.latest_truth = None if truth is None else truth_from_row(truth)
        if (rt.rejected != self._rejected_reported
                and now_wall - self._last_diag_wall > 200_000_000):
            self.publish_diagnostics()            # a new fault is reported at once (<= 5/s)

    # ------------------------------------------------------------------ faults
    def _sensor_watchdog(self) -> None:
        controller_faults.sensor_watchdog(self)             # nodes/controller_faults.py

    def _on_timer(self) -> None:
        if self.latest_stamp is None or self.latest_stamp == self.last_cmd_stamp:
            return
        rt = self.runtime
        if self.cp.ideal_sensing:
            est = Estimates.from_truth(self.latest_truth)
        else:
            est = rt.estimator.estimates
        self._publish_cmd(self.latest_stamp, rt.command(est), self._latest_arrival)
        self._watch_law()

    def _watch_law(self) -> None:
        controller_faults.watch_law(self)

    def _publish_cmd(self, stamp: int, out: np.ndarray, arrived: int) -> None:
        # inactive: fail-safe; as floats from here on
        cur = self.lifecycle.gate(out[0], self.cp.failsafe_current).tolist()
        self.send_cmd(self.cmd_codec.encode(stamp, cur))
        now_wall = time.monotonic_ns()
        self.n_cmds += 1
        self.cmd_stats.tick(now_wall)
        self.lat_proc.add(now_wall - arrived)
        self.lat_stamp.add(self.now_ns() - stamp)
        for c in cur:
            if c <= 0.0 or c >= self.i_max:
                self.n_saturated += 1
        if self.last_cmd_stamp is not None:
            gap = (stamp - self.last_cmd_stamp) // (self.dt_ns * self.ce) - 1
            if gap > 0 and stamp - self.last_cmd_stamp < 10 * 10**9:
                self.n_missed_periods += int(gap)
        self.last_cmd_stamp = stamp

    def now_ns(self) -> int:
        """The node clock's time (sim time with use_sim_time), ns, without an rclpy Time."""
        return self._clock_now().nanoseconds

    # ------------------------------------------------------------------ diagnostics
    def publish_diagnostics(self) -> None:
        if self.lifecycle.finalized:
            return
        self._last_diag_wall = time.monotonic_ns()
        self._rejected_reported = self.runtime.rejected
        level, msg, vals = self.lifecycle.status(*controller_status(self, self._last_diag_wall),
                                                 self.cp.failsafe_current)
        self.pub_diag.publish(diagnostic_array(
            self.now_ns(), f"{self.get_name()}: MR damper controller",
            "mr_halfcar_controller", level, msg, vals))


def main(argv=None) -> int:
    return process.run_node("mr-halfcar-controller", argv, ControllerNode,
                            finished=lambda node: node.lifecycle.finalized)


if __name__ == "__main__":
    sys.exit(main())
