"""When the plant node publishes, advances and waits: what its two schedulers share, as plain
state machines.

A scheduler owns the program's time line (segment-local sample k, global sample count, the stamp
of every sample: segment start + k*dt on one global ROS time line) and the plant's waiting
states (`State`). It takes events - `begin`, `kick` (run on), `ack` (a segment acknowledgement),
`command` (a current command with its stamp), `tick` (the real-time timer), `poll` (the watchdog)
and `stop` - and returns the `Action`s the node carries out in order: publish sample k, advance
the plant one period with some currents (the two as one `STEP` where nothing waits between
them), announce / evaluate a segment, log, finish. No rclpy here (docs/ros_platform.md
describes the modes; test/test_scheduler.py drives them without DDS).

This module: the states, the actions and `BaseScheduler` (the time line, discovery, segments).
The two modes, each in its own module:
- `LockstepScheduler` (the plant is the clock, nodes/lockstep_scheduler.py): every control
  instant waits for its command, paced on the recorders;
- `RealtimeScheduler` (the wall clock, nodes/realtime_scheduler.py): each `tick` publishes and
  advances every sample that is due.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from enum import Enum
from typing import NamedTuple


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
