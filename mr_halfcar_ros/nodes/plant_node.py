"""Plant node: the half car at 1 kHz (core `PlantSimulator`), publishing the sensor topics and the
ground truth, holding the last current command (zero-order hold).

Excitation program (parameters): `frequencies` x one `phase`, each segment `dwell` s long and
starting from rest. A segment is announced on the segment topic, stamped with its start on the
global ROS time line (which keeps running across segments); segment-local time k*dt drives the road.

Modes
- `lockstep` (deterministic, faster than real time): the plant is the clock. It publishes
  /clock and sample k; at a control instant (k % control_every == 0) it advances only once the
  command stamped with sample k has arrived (callback chaining: the command callback advances the
  plant and publishes the next samples). Segment handshake: after announcing a segment it waits for
  the controller's /halfcar/segment_ack for that segment before publishing the segment's first
  sample, so the controller always resets before it (see controller_node). QoS: the sensor topics
  are published RELIABLE in lockstep (`sensor_qos: auto`), so no sample can be lost; a reliable
  writer also matches best-effort readers. A controller that does not answer within
  `command_timeout` (wall clock) gives a warning and the `fallback` (hold the last command or apply
  `failsafe_current`); the plant then runs on without waiting (one step per executor turn) until a
  command arrives again: never a hang.
- `realtime`: a 1 kHz wall-clock timer; the latest command is applied at the next tick (ZOH).
  If ticks come late the plant catches up (at most `max_catchup` steps per tick) and otherwise
  slips (counted as missed periods, in whole control periods so that stamps stay on the grid).
  Segments are announced one plant period before their first sample. No command for
  `command_timeout` -> warning + fallback until commands resume.

Stamps: every message of sample k carries header.stamp = segment start + k*dt (lockstep: exactly
the sim time; realtime: the wall-clock schedule).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from mr_halfcar_ros.accel.backend import make_plant
from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.nodes import common
from mr_halfcar_ros.offline.evaluation import SIGNALS, transmissibilities_from_sums
from mr_halfcar_ros.params import (
    ControllerParams,
    describe,
    load_controller_params,
    load_model_params,
)
from mr_halfcar_ros.signals import GroundTruth

NODE_NAME = "plant"
# the wall clock of the node's timers (ROS steady time is CLOCK_MONOTONIC); read directly, it
# costs 0.1 us instead of rclpy Clock.now()'s ~4 us, several times per sample
wall_ns = time.monotonic_ns
SPEC_SWEEP = [round(1.0 + 0.1 * j, 10) for j in range(91)]     # SPEC.md: 1.0 .. 10.0 Hz, 0.1 Hz


@dataclass(frozen=True)
class Segment:
    index: int
    frequency_hz: float
    antiphase: bool
    amplitude: float
    dwell: float
    eval_window: float

    @property
    def phase(self) -> str:
        return "anti" if self.antiphase else "in"


def make_program(freqs, phase: str, dwell: float, eval_window: float, amplitude: float,
                 first_index: int = 0) -> list[Segment]:
    if phase not in ("in", "anti"):
        raise ValueError(f"phase must be 'in' or 'anti', not {phase!r}")
    return [Segment(first_index + j, float(f), phase == "anti", float(amplitude), float(dwell),
                    float(eval_window)) for j, f in enumerate(freqs)]


# states of the lockstep chain
IDLE, WAIT_ACK, WAIT_CMD, RUN, DONE = "idle", "wait_ack", "wait_cmd", "run", "done"


class PlantNode(Node):
    def __init__(self, *, context=None, parameter_overrides=None, cli_args=None,
                 node_name: str = NODE_NAME) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         cli_args=cli_args)
        self._declare()
        g = self.get_parameter
        self.mp = load_model_params(g("model_file").value or None)
        self.dt = self.mp.timing.dt
        self.dt_ns = int(round(self.dt * 1e9))
        self.ce = self.mp.timing.control_every
        self.i_max = self.mp.bouc_wen.i_max
        warm = make_plant(self.mp, BumpTrain([1.0], [False], 0.3))   # compile/warm the kernel
        warm.sample()
        warm.advance()
        self.mode = g("mode").value
        self.lockstep = self.mode == "lockstep"
        self.contract = load_contract()
        c = self.contract
        sensor_rel = {"auto": "reliable" if self.lockstep else None, "contract": None,
                      "reliable": "reliable", "best_effort": "best_effort"}[g("sensor_qos").value]
        depth = 1000 if self.lockstep else 0     # room for a separate recorder process to lag
        self.sensor_codec = common.SensorCodec(c)
        self._signal_columns = [(name, GroundTruth.names().index(name)) for name in SIGNALS]
        self.truth_codec = common.codec("truth")
        self.cmd_codec = common.codec("current_cmd")
        self.seg_codec = common.codec("segment")
        self.ack_codec = common.codec("segment_ack")
        self.pub_sensors = [(k, self.create_publisher(
            common.msg_class(c[k].type), c[k].name,
            common.qos_profile(c[k].qos, reliability=sensor_rel, min_depth=depth)))
            for k in SENSOR_TOPICS]
        self._sensor_out = [(k, pub, self.sensor_codec.codecs[k], self.sensor_codec.index[k])
                            for k, pub in self.pub_sensors]
        self.pub_truth = self.create_publisher(common.msg_class(c["truth"].type), c["truth"].name,
                                               common.qos_profile(c["truth"].qos, min_depth=depth))
        self.pub_segment = self.create_publisher(common.msg_class(c["segment"].type), c["segment"].name,
                                                 common.qos_profile(c["segment"].qos))
        self.pub_params = self.create_publisher(common.msg_class(c["run_params"].type),
                                                c["run_params"].name, common.qos_profile(c["run_params"].qos))
        self.pub_diag = self.create_publisher(common.msg_class(c["diagnostics"].type),
                                              c["diagnostics"].name, common.qos_profile(c["diagnostics"].qos))
        self.pub_clock = (self.create_publisher(common.msg_class(c["clock"].type), c["clock"].name,
                                                common.qos_profile(c["clock"].qos))
                          if self.lockstep else None)
        self.sub_cmd = self.create_subscription(
            common.msg_class(c["current_cmd"].type), c["current_cmd"].name, self._on_cmd, common.qos_profile(c["current_cmd"].qos), raw=True)
        self.create_subscription(common.msg_class(c["segment_ack"].type), c["segment_ack"].name,
                                 self._on_ack, common.qos_profile(c["segment_ack"].qos), raw=True)
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        # a one-shot "run again soon" (EventsExecutor has no guard conditions): a cancelled
        # timer that _kick() re-arms; it lets the executor serve other callbacks in between
        self._kick_timer = self.create_timer(1e-9, self._on_kick, clock=self.wall, autostart=False)
        # program state
        self.program: list[Segment] = []
        self.state = IDLE
        self.done = False
        self.done_future = None               # an rclpy Future to complete when done (optional)
        self.results: list[dict] = []
        self.on_segment_start = None          # hook(Segment) called before a segment is announced
        self.seg_pos = -1                     # position in self.program
        self.sim: PlantSimulator | None = None
        self.k = 0                            # segment-local sample index
        self.k_global = 0                     # samples since the program started
        self.t0_ns = 0                        # global time of k_global = 0
        self.seg_start_ns = 0
        self.n_samples = 0
        self.k_eval = 0
        self.sums: dict[str, np.ndarray] = {}
        self.currents = np.zeros((1, 2))      # last command received (lockstep: for sample k)
        self.fallback_active = False
        self.degraded = False                 # lockstep: controller timed out, not waiting
        self.wait_since = 0
        self.wait_stamp = -1
        self.control_pub_wall: dict[int, int] = {}   # stamp -> wall ns of publication
        self.last_cmd_wall = None
        self.began_wall = None
        self.running_wall = None              # wall time the first segment started
        # counters and statistics
        self.clipped_total = 0
        self.n_timeouts = 0
        self.n_missed = 0                     # realtime: slipped plant periods
        self.n_late_cmds = 0
        self.n_cmds = 0
        self.n_invalid_cmds = 0
        self.published = {k: 0 for k in ("sensors", "truth", "clock", "segment")}
        self.step_stats = common.PeriodStats(self.dt)
        self.cmd_latency = common.Stats()
        self.cmd_latency_run = common.Stats()     # not reset: the final report covers the run
        self.window_steps_wall = None
        self.window_k = 0
        self._log_timeout_every = 1
        self.create_timer(1.0, self.publish_diagnostics, clock=self.wall)
        timeout = float(g("command_timeout").value)
        self.create_timer(max(min(timeout / 4.0, 0.05), 0.002), self._watchdog, clock=self.wall)
        self._rt_timer = None
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(lambda _params: self.publish_run_params())
        self.publish_run_params()

    # ------------------------------------------------------------------ parameters
    def _declare(self) -> None:
        d = ParameterDescriptor

        def rng(lo, hi):
            return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]

        mp = load_model_params()
        decl = [
            ("frequencies", SPEC_SWEEP, d(description="bump frequencies of the program, Hz, in order "
                                                      "(each > 0); one segment each")),
            ("phase", "in", d(description="rear wheel excitation: 'in' (in phase) or 'anti' "
                                          "(antiphase, delayed by 1/(2f))")),
            ("dwell", 8.0, d(description="segment length, s (each segment starts from rest)",
                             floating_point_range=rng(0.002, 3600.0))),
            ("eval_window", 4.0, d(description="evaluation window at the end of each segment, s "
                                               "(0 < eval_window <= dwell)",
                                   floating_point_range=rng(0.001, 3600.0))),
            ("amplitude", mp.road.amplitude, d(description="bump velocity amplitude A, m/s",
                                               floating_point_range=rng(1e-6, 100.0))),
            ("mode", "realtime", d(description="'realtime' (1 kHz wall timer) or 'lockstep' "
                                               "(publishes /clock, waits for each command)",
                                   read_only=True)),
            ("command_timeout", 0.5, d(description="wall-clock time without the expected command "
                                                   "before the fallback applies, s",
                                       floating_point_range=rng(0.001, 600.0))),
            ("fallback", "hold", d(description="on command timeout: 'hold' the last command or "
                                               "'failsafe' (apply failsafe_current)",
                                   additional_constraints="one of: hold, failsafe")),
            ("failsafe_current", load_controller_params().failsafe_current, d(
                description="current of the 'failsafe' fallback, A (default: the controller's "
                            "failsafe_current, a medium current that keeps the car damped)",
                floating_point_range=rng(0.0, mp.bouc_wen.i_max))),
            ("wait_for_controller", 10.0, d(description="before the first segment, wait up to this "
                                                        "long (wall, s) for a controller to match "
                                                        "the topics; 0: do not wait",
                                            floating_point_range=rng(0.0, 3600.0))),
            ("sensor_qos", "auto", d(description="sensor topic reliability: 'auto' (reliable in "
                                                 "lockstep, the contract's best effort in realtime),"
                                                 " 'contract', 'reliable' or 'best_effort'",
                                     read_only=True)),
            ("max_catchup", 10, d(description="realtime: most plant steps per timer tick when late "
                                              "(a tick up to this many periods late catches up; "
                                              "later, the plant slips whole control periods)",
                                 integer_range=[IntegerRange(from_value=1, to_value=100, step=1)])),
            ("model_file", "", d(description="YAML overriding msg_configs/model.yaml ('' = the "
                                             "paper's model)", read_only=True)),
        ]
        for name, default, desc in decl:
            self.declare_parameter(name, default, desc)
        common.refuse_unknown_overrides(self, tuple(describe(ControllerParams)) + (
            "reset_on_segment", "trigger") + common.RECORDER_PARAMETERS)
        reason = self._check_values({n: self.get_parameter(n).value for n, _, _ in decl},
                                    startup=True)
        if reason is not None:
            raise ValueError(reason)

    @staticmethod
    def _check_values(values: dict, startup: bool = False) -> str | None:
        if "phase" in values and values["phase"] not in ("in", "anti"):
            return f"phase = {values['phase']!r}: must be 'in' or 'anti'"
        if "mode" in values and values["mode"] not in ("realtime", "lockstep"):
            return f"mode = {values['mode']!r}: must be 'realtime' or 'lockstep'"
        if "fallback" in values and values["fallback"] not in ("hold", "failsafe"):
            return f"fallback = {values['fallback']!r}: must be 'hold' or 'failsafe'"
        if "sensor_qos" in values and values["sensor_qos"] not in ("auto", "contract", "reliable",
                                                                   "best_effort"):
            return "sensor_qos must be one of auto, contract, reliable, best_effort"
        if "frequencies" in values:
            f = list(values["frequencies"])
            if not f or not all(isinstance(v, float) and math.isfinite(v) and v > 0 for v in f):
                return "frequencies must be a non-empty list of finite numbers > 0 (Hz)"
        if "max_catchup" in values and not 1 <= int(values["max_catchup"]) <= 100:
            return "max_catchup must be in 1..100"
        return None

    def _validate(self, params) -> SetParametersResult:
        values = {p.name: p.value for p in params}
        reason = self._check_values(values)
        if reason is None:
            dwell = values.get("dwell", self.get_parameter("dwell").value)
            ev = values.get("eval_window", self.get_parameter("eval_window").value)
            if not 0 < ev <= dwell:
                reason = f"eval_window = {ev} must be in (0, dwell = {dwell}]"
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def publish_run_params(self) -> None:
        self.pub_params.publish(common.string_msg(common.parameters_yaml(self)))

    def program_from_parameters(self) -> list[Segment]:
        g = self.get_parameter
        dwell, ev = float(g("dwell").value), float(g("eval_window").value)
        if not 0 < ev <= dwell:
            raise ValueError(f"eval_window = {ev} must be in (0, dwell = {dwell}]")
        reason = self._check_values({"frequencies": list(g("frequencies").value)})
        if reason:
            raise ValueError(reason)
        return make_program(list(g("frequencies").value), g("phase").value, dwell, ev,
                            float(g("amplitude").value))

    # ------------------------------------------------------------------ program control
    def begin(self, program: list[Segment] | None = None) -> None:
        """Start the program (default: from the parameters). Returns at once; the executor runs it."""
        self.program = list(program) if program is not None else self.program_from_parameters()
        if not self.program:
            raise ValueError("empty program")
        for s in self.program:
            if not 0 < s.eval_window <= s.dwell:
                raise ValueError(f"segment {s.index}: need 0 < eval_window <= dwell")
        self.done = False
        self.results = []
        self.seg_pos = -1
        self.k_global = 0
        self.began_wall = wall_ns()
        self.running_wall = None
        self.t0_ns = 0 if self.lockstep else self.get_clock().now().nanoseconds
        self.total_samples = sum(self._n_samples(s) for s in self.program)
        self.get_logger().info(
            f"{self.mode}: {len(self.program)} segment(s), {self.total_samples * self.dt:.1f} s of "
            f"plant time")
        wait = float(self.get_parameter("wait_for_controller").value)
        self._discovery_deadline = self.began_wall + int(wait * 1e9)
        self.state = "discovery"
        if not self._controller_present() and wait > 0:
            self.get_logger().info(f"waiting up to {wait:.1f} s for a controller")
        if self.lockstep:
            self._kick()
        else:
            self._rt_timer = self.create_timer(self.dt, self._rt_tick, clock=self.wall)

    def _n_samples(self, s: Segment) -> int:
        return int(round(s.dwell / self.dt))

    def _controller_present(self) -> bool:
        # the controller's command writer is matched with our reader (a DDS match, not just the
        # graph cache); that its sensor readers are matched is what its segment ack says
        return self.sub_cmd.get_publisher_count() > 0

    def _discovery_over(self) -> bool:
        if self._controller_present():
            return True
        if wall_ns() >= self._discovery_deadline:
            if float(self.get_parameter("wait_for_controller").value) > 0:
                self.get_logger().warning("no controller found; starting anyway")
            return True
        return False

    def _start_segment(self) -> None:
        """Next segment from rest; announce it."""
        self.seg_pos += 1
        if self.seg_pos >= len(self.program):
            self._finish()
            return
        seg = self.program[self.seg_pos]
        if self.on_segment_start is not None:
            self.on_segment_start(seg)
        road = BumpTrain([seg.frequency_hz], [seg.antiphase], seg.amplitude)
        # from rest; the sensor noise stream restarts too (stream 0 = batch Scenario's default
        # seed: every segment, and so every controller, meets the same noise)
        if self.sim is None:
            self.sim = make_plant(self.mp, road)
        else:
            self.sim.reset(road)
        self.seg_clipped0 = int(self.sim.clipped.sum())
        self.k = 0
        self.n_samples = self._n_samples(seg)
        self.k_eval = self.n_samples - int(round(seg.eval_window / self.dt))
        self.sums = {name: np.zeros(1) for name in SIGNALS}
        self.seg_start_ns = self._stamp(self.k_global)
        self.pub_segment.publish(self.seg_codec.encode(self.seg_start_ns, [
            seg.index, seg.frequency_hz, 1.0 if seg.antiphase else 0.0, seg.amplitude, seg.dwell,
            seg.eval_window]))
        self.published["segment"] += 1
        self.get_logger().info(f"segment {seg.index}: {seg.frequency_hz:g} Hz, {seg.phase} phase, "
                               f"{seg.dwell:g} s, starts at {self.seg_start_ns * 1e-9:.3f} s")
        if self.running_wall is None:
            self.running_wall = wall_ns()
        if self.lockstep:
            self.state = WAIT_ACK
            self.wait_since = wall_ns()
        else:
            self.state = RUN

    def _stamp(self, k_global: int) -> int:
        return self.t0_ns + k_global * self.dt_ns

    def _end_segment(self) -> None:
        seg = self.program[self.seg_pos]
        T = transmissibilities_from_sums(self.sums)
        res = {"index": seg.index, "frequency_hz": seg.frequency_hz, "phase": seg.phase,
               **{k: float(v[0]) for k, v in T.items()},
               "clipped": int(self.sim.clipped.sum()) - self.seg_clipped0, "seed": 0}
        self.results.append(res)
        self.get_logger().debug(f"segment {seg.index} done: " + ", ".join(
            f"{k} {res[k]:.4g}" for k in T))

    def stop(self) -> None:
        """End the program now (e.g. on Ctrl-C): no further samples."""
        if self.state != DONE:
            self.get_logger().info(f"stopped after {self.k_global} steps")
            self._finish()

    def _finish(self) -> None:
        if self.sim is not None:
            self.clipped_total = int(self.sim.clipped.sum())
        self.state = DONE
        self.done = True
        if self.done_future is not None and not self.done_future.done():
            self.done_future.set_result(True)
        if self._rt_timer is not None:
            self._rt_timer.cancel()
        wall = (wall_ns() - self.began_wall) * 1e-9
        self.get_logger().info(f"program done: {self.k_global} steps in {wall:.2f} s wall "
                               f"({self.k_global / max(wall, 1e-9):.0f} steps/s)")
        self.publish_diagnostics()

    # ------------------------------------------------------------------ one plant period
    def _publish_sample(self) -> int:
        readings, truth = self.sim.sample_arrays()       # (1, 7), (1, 24) in the records' order
        stamp = self.seg_start_ns + self.k * self.dt_ns
        if self.pub_clock is not None:
            self.pub_clock.publish(common.clock_cdr(stamp))
            self.published["clock"] += 1
        row = readings[0].tolist()
        for key, pub, codec, index in self._sensor_out:
            pub.publish(codec.encode(stamp, [row[i] for i in index]))
        self.pub_truth.publish(self.truth_codec.encode(stamp, truth[0]))
        self.published["sensors"] += 1
        self.published["truth"] += 1
        if self.k >= self.k_eval:
            for name, j in self._signal_columns:
                self.sums[name] += np.square(truth[:, j])
        now = wall_ns()
        self.step_stats.tick(now)
        if self.k % self.ce == 0:
            self.control_pub_wall[stamp] = now
            if len(self.control_pub_wall) > 64:
                self.control_pub_wall.pop(next(iter(self.control_pub_wall)))
        return stamp

    def _advance(self) -> None:
        self.sim.advance()
        self.k += 1
        self.k_global += 1

    def _apply(self, currents: np.ndarray) -> None:
        self.sim.apply_currents(currents)

    def _fallback_currents(self) -> np.ndarray:
        if self.get_parameter("fallback").value == "failsafe":
            return np.full((1, 2), float(self.get_parameter("failsafe_current").value))
        return self.sim.currents.copy()

    # ------------------------------------------------------------------ lockstep chain
    def _run(self) -> None:
        """Advance until the next wait (command or segment acknowledgement)."""
        if self.state == "discovery":
            if self._discovery_over():        # else the watchdog timer polls again
                self._start_segment()
            return
        if self.state != RUN:
            return
        while True:
            if self.k >= self.n_samples:
                self._end_segment()
                self._start_segment()
                return
            stamp = self._publish_sample()
            if self.k % self.ce == 0:
                if not self.degraded:
                    self.state = WAIT_CMD
                    self.wait_stamp = stamp
                    self.wait_since = wall_ns()
                    return
                self._apply(self._fallback_currents())
            else:
                self._apply(self.sim.currents)
            self._advance()
            if self.degraded:                  # one step per executor turn: others keep up
                self._kick()
                return

    def _kick(self) -> None:
        self._kick_timer.reset()

    def _on_kick(self) -> None:
        self._kick_timer.cancel()
        self._run()

    def _on_ack(self, data: bytes) -> None:
        stamp, values = self.ack_codec.decode(data)
        if (self.state == WAIT_ACK and stamp == self.seg_start_ns
                and int(values[0]) == self.program[self.seg_pos].index):
            self.state = RUN
            self._run()

    def _on_cmd(self, data: bytes) -> None:
        try:
            stamp, values = self.cmd_codec.decode(data)
        except Exception:                 # a foreign publisher's junk: ignored, counted
            self.n_invalid_cmds += 1
            return
        now = wall_ns()
        self.n_cmds += 1
        self.last_cmd_wall = now
        sent = self.control_pub_wall.pop(stamp, None)
        if sent is not None:
            self.cmd_latency.add(now - sent)
            self.cmd_latency_run.add(now - sent)
        currents = np.array([values], dtype=float)
        if self.lockstep:
            if self.state == WAIT_CMD and stamp == self.wait_stamp:
                self._apply(currents)
                self._advance()
                self.state = RUN
                self._run()
            else:
                self.n_late_cmds += 1
                if self.degraded:
                    self.degraded = False
                    self.get_logger().info("commands are arriving again; waiting for each one")
        else:
            self.currents = currents
            if self.fallback_active:
                self.fallback_active = False
                self.get_logger().info("commands resumed")

    def _watchdog(self) -> None:
        now = wall_ns()
        timeout_ns = int(float(self.get_parameter("command_timeout").value) * 1e9)
        if self.state == "discovery" and self.lockstep:
            self._run()
            return
        if self.lockstep:
            if self.state == WAIT_ACK and now - self.wait_since > timeout_ns:
                self.get_logger().warning(
                    f"no segment acknowledgement from the controller within "
                    f"{timeout_ns * 1e-9:g} s; starting segment {self.program[self.seg_pos].index} "
                    f"anyway (the controller may not have reset)")
                self.state = RUN
                self._run()
            elif self.state == WAIT_CMD and now - self.wait_since > timeout_ns:
                self.n_timeouts += 1
                self.get_logger().warning(
                    f"no command for t = {self.wait_stamp * 1e-9:.3f} s within "
                    f"{timeout_ns * 1e-9:g} s: fallback '{self.get_parameter('fallback').value}', "
                    f"running on without waiting until commands arrive again")
                self.degraded = True
                self._apply(self._fallback_currents())
                self._advance()
                self.state = RUN
                self._run()
        elif self.state == RUN:
            last = self.last_cmd_wall if self.last_cmd_wall is not None else self.running_wall
            if not self.fallback_active and now - last > timeout_ns:
                self.fallback_active = True
                self.n_timeouts += 1
                self.get_logger().warning(
                    f"no command for {timeout_ns * 1e-9:g} s: fallback "
                    f"'{self.get_parameter('fallback').value}'")
                if self.sim is not None:
                    self.currents = self._fallback_currents()

    # ------------------------------------------------------------------ realtime
    def _rt_tick(self) -> None:
        if self.state == "discovery":
            if not self._discovery_over():
                return
            self.t0_ns = self.get_clock().now().nanoseconds
            self._start_segment()          # announced one period before its first sample
            self._rt_base = self.t0_ns
            return
        if self.state != RUN:
            return
        now = self.get_clock().now().nanoseconds
        due = (now - self.t0_ns) // self.dt_ns          # index of the latest sample that is due
        steps = 0
        max_catchup = int(self.get_parameter("max_catchup").value)
        while self.k_global <= due and steps < max_catchup and self.state == RUN:
            self._rt_step()
            steps += 1
        behind = due - self.k_global + 1
        if behind > 0 and self.state == RUN:
            slip = -(-behind // self.ce) * self.ce      # whole control periods
            self.t0_ns += slip * self.dt_ns
            self.seg_start_ns += slip * self.dt_ns
            self.n_missed += slip

    def _rt_step(self) -> None:
        self._publish_sample()
        if not self.fallback_active:
            self._apply(self.currents)
        else:
            self._apply(self._fallback_currents())
        self._advance()
        if self.k >= self.n_samples:
            self._end_segment()
            self._start_segment()

    # ------------------------------------------------------------------ diagnostics
    def publish_diagnostics(self) -> None:
        now = wall_ns()
        s = self.step_stats.summary(now)
        vals = {"mode": self.mode, "state": self.state,
                "segment": self.program[self.seg_pos].index if 0 <= self.seg_pos < len(self.program) else -1,
                "plant_time_s": self.k_global * self.dt,
                "steps": self.k_global,
                "step_rate_hz": s["rate_hz"],
                "realtime_factor": s["rate_hz"] * self.dt,
                "period_p50_ms": s["period_p50_ms"], "period_p99_ms": s["period_p99_ms"],
                "period_max_ms": s["period_max_ms"],
                "period_jitter_p99_ms": s["jitter_p99_ms"],
                **common.latency_summary(self.cmd_latency_run if self.done else self.cmd_latency,
                                         "command_latency"),
                "commands": self.n_cmds,
                "command_timeouts": self.n_timeouts,
                "missed_periods": self.n_missed,
                "late_commands": self.n_late_cmds,
                "clipped_commands": int(self.sim.clipped.sum()) if self.sim else 0,
                "invalid_commands": self.n_invalid_cmds,
                "fallback_active": self.fallback_active or self.degraded}
        level = 1 if (self.fallback_active or self.degraded) else 0
        msg = "fallback active" if level else "ok"
        stamp = self.seg_start_ns + self.k * self.dt_ns if self.lockstep else self.get_clock().now().nanoseconds
        self.pub_diag.publish(common.diagnostic_array(stamp, f"{self.get_name()}: half-car plant",
                                                      "mr_halfcar_plant", level, msg, vals))


def main(argv=None) -> int:
    def make() -> PlantNode:
        node = PlantNode()
        node.begin()
        return node
    # after the program, 0.2 s more so that the last messages reach late subscribers
    return common.run_node("mr-halfcar-plant", argv, make, finished=lambda n: n.done, linger=0.2)


if __name__ == "__main__":
    sys.exit(main())
