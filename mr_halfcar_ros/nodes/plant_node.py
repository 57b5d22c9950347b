"""Plant node: the half car at 1 kHz (model `PlantSimulator`), publishing the sensor topics and the
ground truth, holding the last current command (zero-order hold).

Excitation program (parameters): `frequencies` x one `phase`, each segment `dwell` s long and
starting from rest; with `road` other than bumps (nodes/road_params.py), every segment drives
that road at `speed` instead. A segment is announced on the segment topic, stamped with its
start on the global ROS time line (which keeps running across segments); segment-local time
k*dt drives the road.

Modes (`mode`, read-only; nodes/lockstep_scheduler.py and realtime_scheduler.py schedule, this
node wires them to rclpy)
- `lockstep` (deterministic, faster than real time): the plant is the clock. It publishes /clock
  and sample k; at a control instant it advances only once the command stamped with sample k has
  arrived (callback chaining: the command callback advances the plant and publishes the next
  samples). Before a segment's first sample it waits for the controller's /halfcar/segment_ack,
  so the controller always resets before it. The sensor topics are offered RELIABLE in both modes
  (`sensor_qos: auto`, nodes/qos.py): a reliable writer matches every reader. No answer
  within `command_timeout` (wall clock): a warning and the `fallback` (hold the
  last command or apply `failsafe_current`), then the plant runs on without waiting (one step per
  executor turn) until a command arrives again: never a hang. A recorder (another process)
  that falls behind holds the plant back: no control instant more than `recorder_lead`
  samples past what the slowest recorder reports taken on /halfcar/recorder_progress, so the
  writers' 1000-sample history always holds what it has not taken, and the program ends once
  the recorders have its last sample (nodes/recorder_pacing.py: timeouts, recorders gone).
- `realtime`: a 1 kHz wall-clock timer; the latest command is applied at the next tick (ZOH).
  Late ticks catch up (at most `max_catchup` steps per tick), otherwise the plant slips whole
  control periods (missed periods). Segments are announced one plant period before their first
  sample. No command for `command_timeout` -> warning + fallback until commands resume.
  Real time needs the compiled plant: `backend: auto` that resolves to numpy (numba missing) is
  refused at start (exit 2) unless `backend: numpy` asks for it by name.

Stamps: every message of sample k carries header.stamp = segment start + k*dt (lockstep: exactly
the sim time; realtime: the wall-clock schedule).
This module: the scheduler's events and the samples; functions of the node in nodes/:
plant_endpoints (publishers, subscriptions, readers), plant_inputs (the message callbacks),
plant_params (parameters, program), plant_segments (start, result), plant_status.
"""
from __future__ import annotations

import sys
import time
from operator import itemgetter

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from mr_halfcar_ros.accel.backend import backend_name, kernels_for, make_plant
from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.nodes import (
    declarations,
    health,
    parameters,
    plant_endpoints,
    plant_params,
    plant_segments,
    process,
    qos,
    road_params,
)
from mr_halfcar_ros.nodes.codec import clock_cdr
from mr_halfcar_ros.nodes.diagnostics import PeriodStats, Stats, diagnostic_array
from mr_halfcar_ros.nodes.lockstep_scheduler import LockstepScheduler
from mr_halfcar_ros.nodes.plant_status import plant_status
from mr_halfcar_ros.nodes.program import Segment, make_program, realtime_backend_refusal
from mr_halfcar_ros.nodes.realtime_scheduler import RealtimeScheduler, timer_lateness
from mr_halfcar_ros.nodes.scheduler import COMMAND, HOLD, Action, Do, State
from mr_halfcar_ros.nodes.stream_output import sync_ones
from mr_halfcar_ros.offline.evaluation import SIGNALS
from mr_halfcar_ros.params import load_model_params
from mr_halfcar_ros.signals import GroundTruth

# make_program, Segment: the program a caller hands to PlantNode.begin (nodes/program.py)
__all__ = ["NODE_NAME", "PlantNode", "Segment", "main", "make_program", "realtime_backend_refusal"]

NODE_NAME = "plant"
# the wall clock of the node's timers (ROS steady time is CLOCK_MONOTONIC); read directly, it
# costs 0.1 us instead of rclpy Clock.now()'s ~4 us, several times per sample
wall_ns = time.monotonic_ns
KICK_BUDGET_NS = 2_000_000        # kicks (degraded lockstep steps) per timer call: at most 2 ms


class PlantNode(Node):
    def __init__(self, *, context=None, parameter_overrides=None, cli_args=None,
                 node_name: str = NODE_NAME) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         cli_args=cli_args)
        self.table = declarations.plant_table()
        p = parameters.declare(self, self.table,
                               known_elsewhere=declarations.known_to_others("plant"))
        self.mp = load_model_params(p["model_file"] or None)
        self.dt, self.ce = self.mp.timing.dt, self.mp.timing.control_every
        self.dt_ns = int(round(self.dt * 1e9))
        self.i_max = self.mp.bouc_wen.i_max
        self.mode = p["mode"]
        self.lockstep = self.mode == "lockstep"
        try:
            self.backend = backend_name(kernels_for(p["backend"]))
        except RuntimeError as exc:                  # backend: numba without numba
            raise ValueError(f"backend = {p['backend']!r}: {exc}") from None
        reason = realtime_backend_refusal(self.mode, p["backend"], self.backend)
        if reason is not None:
            raise ValueError(reason)
        self.wheelbase = self.mp.vehicle.L_f + self.mp.vehicle.L_r
        for reason in road_params.road_problems(p.__getitem__, dict(p), self.wheelbase,
                                                float(p["dwell"])):
            raise ValueError(reason)
        # the one plant of the node (compiled and warmed here); each segment resets it to rest;
        # a sample is published before the next period: its outputs can be buffers of its own
        self.sim = make_plant(self.mp, BumpTrain([1.0], [False], 0.3), backend=self.backend,
                              reuse_outputs=True)
        self.sim.sample()
        self.sim.advance()
        self.qos_watch = qos.QosWatch(self.get_logger(), lambda: self.publish_diagnostics())
        self.health = health.Health({n: p[n] for n in health.NAMES})
        self._was_running = False
        plant_endpoints.make_endpoints(self, p["sensor_qos"])   # nodes/plant_endpoints.py
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        timeout_ns = int(float(p["command_timeout"]) * 1e9)
        kw = dict(command_timeout_ns=timeout_ns, fallback=p["fallback"], wall=wall_ns,
                  controller_present=lambda: self.sub_cmd.get_publisher_count() > 0)
        self.sched = (LockstepScheduler(
            self.dt_ns, self.ce, recorder_lead_ns=int(p["recorder_lead"]) * self.dt_ns,
            recorder_timeout_ns=int(float(p["recorder_timeout"]) * 1e9),
            recorders=lambda: plant_endpoints.recorders(self), **kw)
                      if self.lockstep else
                      RealtimeScheduler(self.dt_ns, self.ce, max_catchup=p["max_catchup"],
                                        lead_periods=10, lateness=self._rt_lateness, **kw))
        self._handlers = {Do.STEP: self._step, Do.PUBLISH: self._publish_sample,
                          Do.ADVANCE: self._advance,
                          Do.ANNOUNCE: lambda a: plant_segments.announce(self, a),
                          Do.END_SEGMENT: lambda a: plant_segments.end_segment(self, a),
                          Do.FALLBACK: self._on_fallback, Do.KICK: lambda a: self._kick(),
                          Do.FINISH: lambda a: self._finish(),
                          Do.INFO: lambda a: self.get_logger().info(a.text),
                          Do.WARN: lambda a: self.get_logger().warning(a.text)}
        # "run again soon" (EventsExecutor has no guard conditions): a flag that a periodic
        # 1 ms wall timer serves, running kicks for at most KICK_BUDGET_NS per call so that the
        # executor serves the other callbacks (commands, acknowledgements, the watchdog) in
        # between. A 1 ns timer re-armed per step (before) starved the watchdog: an
        # acknowledgement wait of 0.5 s lasted 25 s after a degraded segment (issue 16, item 2).
        # The timer runs only while kicks are wanted (cancelled when none is, reset by the
        # next): a lockstep run driven by its commands, and the real-time scheduler, which never
        # kicks, then have no 1 kHz wake-up beside their own events
        self._kick_wanted = False
        self._kick_timer = self.create_timer(0.001, self._on_kick, clock=self.wall)
        self._kick_timer.cancel()
        self.program: list[Segment] = []
        self.done_future = None               # an rclpy Future to complete when done (optional)
        self.on_segment_start = None          # hook(Segment) called before a segment is announced
        self.results: list[dict] = []
        self.currents = np.zeros((1, 2))      # the last command received
        self.control_pub_wall: dict[int, int] = {}   # stamp -> wall ns of publication
        self._signals = itemgetter(*[GroundTruth.names().index(name) for name in SIGNALS])
        self.sum_sq = [0.0] * len(SIGNALS)       # the segment's sums of squares, SIGNALS order
        self.seg_road = None
        self.k_eval = 0
        self.seg_clipped0 = 0
        self.clipped_total = 0
        self.n_cmds = self.n_invalid_cmds = 0
        self.published = {k: 0 for k in ("sensors", "truth", "clock", "segment")}
        self.step_stats = PeriodStats(self.dt)
        self.cmd_latency = Stats()
        self.cmd_latency_run = Stats()        # not reset: the final report covers the run
        self.began_wall = wall_ns()
        self.create_timer(1.0, self.publish_diagnostics, clock=self.wall)
        self.create_timer(max(min(timeout_ns * 1e-9 / 4.0, 0.05), 0.002), self._watchdog,
                          clock=self.wall)
        self._rt_timer = None
        self._clock_now = self.get_clock().handle.get_now     # the node clock, read per tick
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        parameters.all_or_nothing_set_parameters(self)   # a mixed request: all or none
        self.publish_run_params()

    # ------------------------------------------------------------------ state, for callers
    @property
    def state(self) -> State:
        return self.sched.state

    @property
    def done(self) -> bool:
        return self.sched.done

    @property
    def k_global(self) -> int:
        return self.sched.k_global

    @property
    def n_timeouts(self) -> int:
        return self.sched.n_timeouts

    @property
    def degraded(self) -> bool:
        """Lockstep: the controller timed out and the plant runs on without waiting."""
        return getattr(self.sched, "degraded", False)

    @property
    def fallback_active(self) -> bool:
        return self.degraded or getattr(self.sched, "fallback_active", False)

    # ------------------------------------------------------------------ parameters
    def _validate(self, params) -> SetParametersResult:
        return plant_params.validate(self, params)          # nodes/plant_params.py

    def _apply(self, params) -> None:
        plant_params.apply(self, params)

    def publish_run_params(self) -> None:
        self.pub_params.publish(parameters.run_params_msg(self))

    def program_from_parameters(self) -> list[Segment]:
        return plant_params.program_from_parameters(self)

    # ------------------------------------------------------------------ program control
    def begin(self, program: list[Segment] | None = None) -> None:
        """Start the program (default: from the parameters). Returns at once; the executor
        runs it."""
        self.program = list(program) if program is not None else self.program_from_parameters()
        if not self.program:
            raise ValueError("empty program")
        for s in self.program:
            if not 0 < s.eval_window <= s.dwell:
                raise ValueError(f"segment {s.index}: need 0 < eval_window <= dwell")
        self.results = []
        self.began_wall = wall_ns()
        samples = [(s.index, self._n_samples(s.dwell)) for s in self.program]
        self.get_logger().info(
            f"{self.mode}: {len(self.program)} segment(s), "
            f"{sum(n for _, n in samples) * self.dt:.1f} s of plant time")
        wait = float(self.get_parameter("wait_for_controller").value)
        self._do(self.sched.begin(samples, wait_s=wait))
        if not self.lockstep:
            self._rt_timer = self.create_timer(self.dt, self._rt_tick, clock=self.wall)

    def stop(self) -> None:
        """End the program now (e.g. on Ctrl-C): no further samples."""
        self._do(self.sched.stop())

    def _n_samples(self, seconds: float) -> int:
        return int(round(seconds / self.dt))

    # ------------------------------------------------------------------ events -> scheduler
    def _do(self, actions: list[Action]) -> None:
        handlers = self._handlers
        for a in actions:
            handlers[a.do](a)

    def _kick(self) -> None:
        self._kick_wanted = True
        if self._kick_timer.is_canceled():
            self._kick_timer.reset()

    def _on_kick(self) -> None:
        end = wall_ns() + KICK_BUDGET_NS
        while self._kick_wanted:
            self._kick_wanted = False
            self._do(self.sched.kick())
            if wall_ns() >= end:
                break
        if not self._kick_wanted:
            self._kick_timer.cancel()

    def _rt_tick(self) -> None:
        self._do(self.sched.tick(self._clock_now().nanoseconds))   # rcl's time, no rclpy Time

    def _rt_lateness(self) -> int:
        """How late the running tick is on its timer's grid (read after the clock: if anything,
        a little more than it is, so the time line starts no later than that grid)."""
        return timer_lateness(self._rt_timer.time_until_next_call(), self.dt_ns)

    def _watchdog(self) -> None:
        self._do(self.sched.poll())

    # ------------------------------------------------------------------ actions
    def _publish_sample(self, a: Action) -> None:
        readings, truth = self.sim.sample_arrays()       # (1, 7), (1, 24) in the records' order
        stamp = a.stamp
        if self.send_clock is not None:
            self.send_clock(clock_cdr(stamp))
            self.published["clock"] += 1
        if self.stream_out is not None:
            self.stream_out.publish(a.k, stamp, readings)
        else:
            row = readings[0].tolist()
            sec, nsec = divmod(stamp, 1_000_000_000)
            for send, encode in self._sensor_out:
                send(encode(sec, nsec, row))
            # the ideal stream's sync only to a reader (a streams-input controller, a
            # recorder): the exact-stamp controller needs none, volatile as the truth (below)
            if self.sync_readers is not None and self.sync_readers.any():
                self.send_sync(sync_ones(stamp))
        self.published["sensors"] += 1
        # the truth only when someone subscribes (a recorder, an ideal-sensing controller): a
        # volatile writer's message reaches only the readers matched at that moment anyway, and
        # the encode + DDS write is the costliest publication (24 values, reliable)
        if self.truth_readers.any():
            self.send_truth(self.truth_codec.encode(stamp, truth[0]))
            self.published["truth"] += 1
        if a.k >= self.k_eval:         # the evaluation window: sums of squares, SIGNALS order
            # Python floats: v * v then + is numpy's square then add, the same IEEE operations
            # (no fused multiply-add either way), at a third of three ufunc calls' cost
            values = self._signals(truth[0].tolist())
            self.sum_sq = [s + v * v for s, v in zip(self.sum_sq, values)]
        now = wall_ns()
        self.step_stats.tick(now)
        if a.k % self.ce == 0:
            self.control_pub_wall[stamp] = now
            if len(self.control_pub_wall) > 64:
                self.control_pub_wall.pop(next(iter(self.control_pub_wall)))

    def _step(self, a: Action) -> None:
        self._publish_sample(a)
        self._advance(a)

    def _advance(self, a: Action) -> None:
        if a.currents is COMMAND:
            self.sim.apply_currents(self.currents)
        elif a.currents is not HOLD:              # HOLD: the plant keeps the currents it has
            self.sim.apply_currents(self._fallback_currents())
        self.sim.advance()

    def _fallback_currents(self) -> np.ndarray:
        if self.get_parameter("fallback").value == "failsafe":
            return np.full((1, 2), float(self.get_parameter("failsafe_current").value))
        return self.sim.currents.copy()

    def _on_fallback(self, a: Action) -> None:
        self.currents = self._fallback_currents()

    def _finish(self) -> None:
        self.clipped_total = int(self.sim.clipped.sum())
        if self.done_future is not None and not self.done_future.done():
            self.done_future.set_result(True)
        if self._rt_timer is not None:
            self._rt_timer.cancel()
        wall = (wall_ns() - self.began_wall) * 1e-9
        steps = self.sched.k_global
        waits = getattr(self.sched, "n_recorder_waits", 0)      # lockstep: paced on a recorder
        paced = (f", {waits} wait(s) for the recorder "
                 f"({self.sched.n_recorder_timeouts} timed out)" if waits else "")
        self.get_logger().info(f"program done: {steps} steps in {wall:.2f} s wall "
                               f"({steps / max(wall, 1e-9):.0f} steps/s){paced}")
        self.publish_diagnostics()

    # ------------------------------------------------------------------ diagnostics
    def publish_diagnostics(self) -> None:
        sched = self.sched
        level, msg, vals = plant_status(self, wall_ns())     # nodes/plant_status.py
        stamp = (sched.seg_start_ns + sched.k * self.dt_ns if self.lockstep
                 else self.get_clock().now().nanoseconds)
        self.pub_diag.publish(diagnostic_array(stamp, f"{self.get_name()}: half-car plant",
                                               "mr_halfcar_plant", level, msg, vals))


def main(argv=None) -> int:
    def make() -> PlantNode:
        node = PlantNode()
        node.begin()
        return node
    # after the program, 0.2 s more so that the last messages reach late subscribers
    return process.run_node("mr-halfcar-plant", argv, make, finished=lambda n: n.done,
                            linger=0.2)


if __name__ == "__main__":
    sys.exit(main())
