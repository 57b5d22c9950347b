"""When the plant node publishes, advances and waits: its two schedulers as plain state machines.

A scheduler owns the program's time line (segment-local sample k, global sample count, the stamp
of every sample: segment start + k*dt on one global ROS time line) and the plant's waiting
states (`State`). It takes events - `begin`, `kick` (run on), `ack` (a segment acknowledgement),
`command` (a current command with its stamp), `tick` (the real-time timer), `poll` (the watchdog)
and `stop` - and returns the `Action`s the node carries out in order: publish sample k, advance
the plant one period with some currents (the two as one `STEP` where nothing waits between
them), announce / evaluate a segment, log, finish. No rclpy here (docs/ros_platform.md
describes the modes; test/test_scheduler.py drives them without DDS).

- `LockstepScheduler` (the plant is the clock): after announcing a segment it waits for the
  controller's acknowledgement (WAIT_ACK); at a control instant (k % control_every == 0) it
  publishes sample k and waits for the command stamped with sample k (WAIT_CMD) before advancing
  past it. Without an answer within `command_timeout_ns` (wall clock) it warns, applies the
  fallback and runs on without waiting, one step per `kick`, until commands arrive again.
  With `recorder_lead_ns` > 0 it also paces itself on the recorders (another process may lag
  behind the plant's writers' history and lose samples; nodes/recorder_pacing.py): once a
  recorder is present at the program's start or has reported (`recorded`: every message of
  the samples up to a stamp is taken), a control instant more than `recorder_lead_ns` past
  the slowest recorder's report waits (WAIT_REC) for the next one, and the program's end for
  the report of its last sample; a recorder that holds a wait up with no report that moves
  within `recorder_timeout_ns`, or that has gone -> a warning, and the plant paces on the
  others, or runs on (or ends) without pacing until a recorder reports again.
- `RealtimeScheduler` (the wall clock, nodes/realtime_scheduler.py): each `tick` publishes and
  advances every sample that is due.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from enum import Enum
from typing import NamedTuple

from mr_halfcar_ros.nodes.recorder_pacing import RecorderPacing, describe


class State(Enum):
    IDLE = "idle"                  # no program yet
    DISCOVERY = "discovery"        # waiting (bounded) for a controller to match
    WAIT_ACK = "wait_ack"          # lockstep: the segment is announced, its acknowledgement due
    WAIT_CMD = "wait_cmd"          # lockstep: a control instant's sample is out, its command due
    WAIT_REC = "wait_recorder"     # lockstep: a recorder is too far behind, its report is due
    RUN = "run"
    DONE = "done"


class Do(Enum):
    # the node dispatches every action through a dict keyed by its Do: Enum's own __hash__ is
    # Python code (hash of the name), a member is its own singleton, so identity hashes alike
    __hash__ = object.__hash__

    PUBLISH = "publish"            # publish sample `k` of the segment, stamped `stamp`
    ADVANCE = "advance"            # hold `currents` and advance the plant one period
    STEP = "step"                  # PUBLISH then ADVANCE: sample `k`, `stamp`, then `currents`
    ANNOUNCE = "announce"          # start program segment `segment` from rest, announce at `stamp`
    END_SEGMENT = "end_segment"    # segment `segment` is complete: evaluate it
    FALLBACK = "fallback"          # real time: the fallback replaces the held command
    KICK = "kick"                  # lockstep: call `kick` again at the executor's next turn
    FINISH = "finish"              # the program is over (or stopped)
    INFO = "info"                  # log `text`
    WARN = "warn"


class Currents(Enum):
    COMMAND = "command"            # the command just received (lockstep) / the latest (real
    #                                time: the first period after a new one, and a segment's
    #                                first period, whose reset plant holds none)
    HOLD = "hold"                  # the plant's present currents (between control instants;
    #                                real time: no new command since the last period)
    FALLBACK = "fallback"          # the fallback: hold the last command or the fail-safe current


class Action(NamedTuple):
    do: Do
    k: int = 0
    stamp: int = 0
    currents: Currents | None = None
    segment: int = -1
    text: str = ""


# The per-period path (command, _run, _sample, _advance, _step, realtime tick) reads these and
# makes its actions with tuple.__new__ of the six fields: on CPython 3.11 an Enum member read
# through its class costs ~60 ns against ~20 ns for a global, and a NamedTuple's keyword
# constructor ~0.5 us against ~0.1 us; a lockstep control period makes three actions.
RUN, WAIT_CMD, DISCOVERY, WAIT_ACK = State.RUN, State.WAIT_CMD, State.DISCOVERY, State.WAIT_ACK
PUBLISH, ADVANCE, STEP = Do.PUBLISH, Do.ADVANCE, Do.STEP
COMMAND, HOLD, FALLBACK = Currents.COMMAND, Currents.HOLD, Currents.FALLBACK
new_action = tuple.__new__
assert Action._fields == ("do", "k", "stamp", "currents", "segment", "text")


def info(text: str) -> Action:
    return Action(Do.INFO, text=text)


def warn(text: str) -> Action:
    return Action(Do.WARN, text=text)


class BaseScheduler:
    """The program's time line and discovery, shared by both modes."""

    def __init__(self, dt_ns: int, control_every: int, *, command_timeout_ns: int,
                 fallback: str = "hold", wall: Callable[[], int] = time.monotonic_ns,
                 controller_present: Callable[[], bool] = lambda: True) -> None:
        self.dt_ns, self.ce = int(dt_ns), int(control_every)
        self.command_timeout_ns = int(command_timeout_ns)
        self.fallback = fallback                     # its name, for the log
        self.wall, self.controller_present = wall, controller_present
        self.state = State.IDLE
        self.segments: list[tuple[int, int]] = []    # (index, samples) of the program
        self.seg_pos = -1                            # position in `segments`
        self.k = 0                                   # segment-local sample index
        self.k_global = 0                            # samples since the program started
        self.n_samples = 0                           # samples of the current segment
        self.t0_ns = 0                               # stamp of k_global = 0
        self.seg_start_ns = 0
        self.n_timeouts = 0
        self.running_wall: int | None = None         # wall time the first segment started
        self._wait_s = 0.0
        self._deadline = 0

    @property
    def done(self) -> bool:
        return self.state is State.DONE

    @property
    def index(self) -> int:
        """The current segment's index, -1 outside the program."""
        return self.segments[self.seg_pos][0] if 0 <= self.seg_pos < len(self.segments) else -1

    def begin(self, segments: Sequence[tuple[int, int]], *, wait_s: float,
              t0_ns: int = 0) -> list[Action]:
        """Start a program of (segment index, samples); look for a controller up to `wait_s`."""
        if not segments or any(n <= 0 for _, n in segments):
            raise ValueError("a program needs at least one segment of at least one sample")
        self.segments = [(int(i), int(n)) for i, n in segments]
        self.seg_pos, self.k, self.k_global, self.t0_ns = -1, 0, 0, int(t0_ns)
        self.running_wall = None
        self._wait_s = float(wait_s)
        self._deadline = self.wall() + int(self._wait_s * 1e9)
        self.state = State.DISCOVERY
        if self._wait_s > 0 and not self.controller_present():
            return [info(f"waiting up to {self._wait_s:.1f} s for a controller")]
        return []

    def stop(self) -> list[Action]:
        """End the program now (e.g. on Ctrl-C): no further samples."""
        if self.state is State.DONE:
            return []
        out = [info(f"stopped after {self.k_global} steps")]
        self._finish(out)
        return out

    def _discovery_over(self, out: list[Action]) -> bool:
        if self.controller_present():
            return True
        if self.wall() >= self._deadline:
            if self._wait_s > 0:
                out.append(warn("no controller found; starting anyway"))
            return True
        return False

    def _start_segment(self, out: list[Action]) -> None:
        """The next segment from rest (or the end of the program)."""
        self.seg_pos += 1
        if self.seg_pos >= len(self.segments):
            self._program_done(out)
            return
        self.k = 0
        self.n_samples = self.segments[self.seg_pos][1]
        self.t0_ns += self._lead_ns()
        self.seg_start_ns = self.t0_ns + self.k_global * self.dt_ns
        out.append(Action(Do.ANNOUNCE, stamp=self.seg_start_ns, segment=self.seg_pos))
        if self.running_wall is None:
            self.running_wall = self.wall()
        self._segment_started()

    def _segment_started(self) -> None:
        self.state = State.RUN

    def _lead_ns(self) -> int:
        return 0

    def _sample(self, out: list[Action]) -> int:
        k = self.k
        stamp = self.seg_start_ns + k * self.dt_ns
        out.append(new_action(Action, (PUBLISH, k, stamp, None, -1, "")))
        return stamp

    def _advance(self, out: list[Action], currents: Currents) -> None:
        k = self.k
        out.append(new_action(Action, (ADVANCE, k, 0, currents, -1, "")))
        self.k = k + 1
        self.k_global += 1

    def _step(self, out: list[Action], currents: Currents) -> None:
        """_sample then _advance as one action: a period with no wait between the two (every
        real-time period; the lockstep periods between control instants)."""
        k = self.k
        out.append(new_action(Action, (STEP, k, self.seg_start_ns + k * self.dt_ns, currents, -1,
                                       "")))
        self.k = k + 1
        self.k_global += 1

    def _end_segment(self, out: list[Action]) -> None:
        out.append(Action(Do.END_SEGMENT, segment=self.seg_pos))
        self._start_segment(out)

    def _program_done(self, out: list[Action]) -> None:
        """The last segment's last sample is out."""
        self._finish(out)

    def _finish(self, out: list[Action]) -> None:
        self.state = State.DONE
        out.append(Action(Do.FINISH))


class LockstepScheduler(BaseScheduler):
    """The plant as the clock: every control instant waits for its command (and, paced on the
    recorders, for the slowest to be within `recorder_lead_ns` of it). `recorders()`: the names
    of the recorders on the graph (RecorderPacing)."""

    def __init__(self, *args, recorder_lead_ns: int = 0, recorder_timeout_ns: int = 10**10,
                 recorders: Callable[[], Sequence[str]] = tuple, **kw) -> None:
        super().__init__(*args, **kw)
        self.degraded = False            # the controller timed out: not waiting for it
        self.wait_stamp = -1             # the stamp whose command is awaited
        self.wait_since = 0              # wall time the wait began
        self.n_late = 0                  # commands that came for no awaited stamp
        self.pacing = RecorderPacing(recorder_lead_ns, recorder_timeout_ns, recorders,
                                     self.wall)
        self.n_recorder_waits = 0        # waits for a recorder (control instants, the end)
        self.n_recorder_timeouts = 0     # recorders dropped from a wait: timed out or gone
        self.finish_stamp: int | None = None   # the end of the program waits for this report

    def begin(self, segments: Sequence[tuple[int, int]], *, wait_s: float,
              t0_ns: int = 0) -> list[Action]:
        self.degraded = False
        self.pacing.reset()
        self.finish_stamp = None
        return super().begin(segments, wait_s=wait_s, t0_ns=t0_ns) + [Action(Do.KICK)]

    def _segment_started(self) -> None:
        self.state = State.WAIT_ACK
        self.wait_since = self.wall()
        if self.seg_pos == 0 and self.pacing.on:
            # the recorders present have taken nothing yet: the program may run the lead
            # ahead of its start before their first reports are due
            self.pacing.start(self.seg_start_ns - self.dt_ns)

    @property
    def recorded_ns(self) -> int | None:
        """Every recorder paced on has every sample up to this stamp (None: no recorder)."""
        return self.pacing.slowest

    def recorded(self, stamp: int, who: str = "") -> list[Action]:
        """Recorder `who` reports that it has taken every message of the samples up to
        `stamp`."""
        out: list[Action] = []
        if not self.pacing.on:
            return out
        moved, back = self.pacing.report(stamp, who)
        if back:
            out.append(info(f"{describe(who, 'reports again')}; pacing the program on it"))
        if moved and self.state is State.WAIT_REC:
            self._end_recorder_wait(out)
        return out

    def _end_recorder_wait(self, out: list[Action]) -> None:
        """Run on, or finish, if the recorders no longer hold the wait up."""
        rec = self.recorded_ns
        if self.finish_stamp is not None:
            if rec is None or rec >= self.finish_stamp:
                self.finish_stamp = None
                self._finish(out)
        elif rec is None or not self._recorder_behind(rec):
            self.state = State.RUN
            self._run(out)

    def _program_done(self, out: list[Action]) -> None:
        """The end waits for the recorder to report the last sample (its writers go with the
        plant: a recorder that had not taken the last samples would lose them)."""
        last = self.seg_start_ns + (self.n_samples - 1) * self.dt_ns
        if self.recorded_ns is not None and self.recorded_ns < last:
            self.finish_stamp = last
            self._wait_for_recorder()
            return
        self._finish(out)

    def _wait_for_recorder(self) -> None:
        self.state = State.WAIT_REC
        self.wait_since = self.wall()
        self.n_recorder_waits += 1

    def _recorder_behind(self, recorded: int) -> bool:
        """Sample k is more than the lead past `recorded`, what a recorder has taken."""
        return self.seg_start_ns + self.k * self.dt_ns - recorded > self.pacing.lead_ns

    def kick(self) -> list[Action]:
        out: list[Action] = []
        self._run(out)
        return out

    def ack(self, stamp: int, index: int) -> list[Action]:
        """The controller acknowledged the announcement of segment `index` starting at `stamp`."""
        out: list[Action] = []
        if self.state is State.WAIT_ACK and stamp == self.seg_start_ns and index == self.index:
            self.state = State.RUN
            self._run(out)
        return out

    def command(self, stamp: int) -> list[Action]:
        """A (valid) current command stamped `stamp` arrived."""
        out: list[Action] = []
        if self.state is WAIT_CMD and stamp == self.wait_stamp:
            self._advance(out, COMMAND)
            self.state = RUN
            self._run(out)
        else:
            self.n_late += 1
            if self.degraded:
                self.degraded = False
                out.append(info("commands are arriving again; waiting for each one"))
        return out

    def poll(self) -> list[Action]:
        """The watchdog: discovery, and the timeouts of the acknowledgement, recorder and
        command waits."""
        out: list[Action] = []
        waited = self.wall() - self.wait_since
        timeout_s = self.command_timeout_ns * 1e-9
        if self.state is State.DISCOVERY:
            self._run(out)
        elif self.state is State.WAIT_ACK and waited > self.command_timeout_ns:
            out.append(warn(f"no segment acknowledgement from the controller within "
                             f"{timeout_s:g} s; starting segment {self.index} anyway (the "
                             f"controller may not have reset)"))
            self.state = State.RUN
            self._run(out)
        elif self.state is State.WAIT_REC:
            self._poll_recorders(out)
        elif self.state is State.WAIT_CMD and waited > self.command_timeout_ns:
            self.n_timeouts += 1
            out.append(warn(f"no command for t = {self.wait_stamp * 1e-9:.3f} s within "
                             f"{timeout_s:g} s: fallback '{self.fallback}', running on without "
                             f"waiting until commands arrive again"))
            self.degraded = True
            self._advance(out, Currents.FALLBACK)
            self.state = State.RUN
            self._run(out)
        return out

    def _poll_recorders(self, out: list[Action]) -> None:
        """A recorder wait: drop the recorders gone, and those holding it up that have not
        moved for the timeout (RecorderPacing.drop)."""
        finish = self.finish_stamp
        if self.pacing.retry():              # a report refused before the graph named its node
            self._end_recorder_wait(out)
            if self.state is not State.WAIT_REC:
                return
        dropped = self.pacing.drop(self.wait_since, (lambda t: t < finish) if finish is not None
                                   else self._recorder_behind)
        if not dropped:
            return
        self.n_recorder_timeouts += len(dropped)
        gone = "; ".join(describe(who, why) for who, why in dropped)
        if self.recorded_ns is None:
            then = ("ending the program without its last report (it may lack the last "
                    "samples)" if finish is not None else
                    "running on without waiting for it (it may lose samples) until a "
                    "recorder reports again")
        else:
            then = "pacing the program on the other recorder(s)"
        out.append(warn(f"{gone}; {then}"))
        self._end_recorder_wait(out)

    def _run(self, out: list[Action]) -> None:
        """Publish and advance until the next wait (command, acknowledgement or recorder)."""
        if self.state is DISCOVERY:
            if self._discovery_over(out):        # else the watchdog polls again
                self._start_segment(out)
            return
        while self.state is RUN:
            if self.k >= self.n_samples:
                self._end_segment(out)
                return
            if self.k % self.ce == 0:
                rec = self.recorded_ns
                if rec is not None and self._recorder_behind(rec):
                    self._wait_for_recorder()
                    return
                if not self.degraded:
                    self.wait_stamp = self._sample(out)
                    self.state = WAIT_CMD
                    self.wait_since = self.wall()
                    return
                self._step(out, FALLBACK)
            else:
                self._step(out, HOLD)
            if self.degraded:                    # one step per executor turn: others keep up
                out.append(Action(Do.KICK))
                return
