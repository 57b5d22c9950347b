"""The real-time plant's scheduler (the wall clock), a plain state machine like the lockstep one
of nodes/lockstep_scheduler.py, whose time line, actions and discovery (nodes/scheduler.py) it
shares. No rclpy here (test/test_scheduler.py drives it without DDS).

Each `tick` publishes and advances every sample that is due, at most `max_catchup` per tick;
what is still behind then is slipped in whole control periods (counted as missed periods), so
that stamps stay on the control grid. The time line starts at the nominal time of the tick that
ends discovery (`lateness`: how long after it that tick ran, `timer_lateness`), so that the
timer's jitter about its own grid is neither a missed nor a doubled period. A period applies
the latest command (COMMAND) only when a new one has come, or at a segment's first period; the
others HOLD what the plant has. No command for `command_timeout_ns` -> warning and fallback
until commands resume. With `lead_periods` (the plant node: 10) each segment is announced that
many control periods before its first sample, which waits for the controller's acknowledgement
(WAIT_ACK), so the controller always has the announcement, and resets, before the segment's
first sample (issue 14): an acknowledgement later than the lead holds the start back by whole
control periods (`n_late_starts`; the segment then starts after its announced stamp), none
within `command_timeout_ns` starts it anyway with a warning.
"""
from __future__ import annotations

from collections.abc import Callable

from mr_halfcar_ros.nodes.scheduler import (
    COMMAND,
    DISCOVERY,
    FALLBACK,
    HOLD,
    RUN,
    WAIT_ACK,
    Action,
    BaseScheduler,
    Do,
    State,
    info,
    warn,
)


def timer_lateness(until_next_ns: int | None, period_ns: int) -> int:
    """How long after its nominal time a periodic timer's callback runs, from the timer's time
    until its next call read in that callback (rcl keeps the next call on the timer's grid,
    start + n periods, skipping the missed ones): in [0, period); 0 without an answer (a
    canceled timer)."""
    if until_next_ns is None:
        return 0
    return (period_ns - int(until_next_ns)) % period_ns


class RealtimeScheduler(BaseScheduler):
    """The wall clock: a timer ticks once a plant period; late ticks catch up or slip."""

    def __init__(self, *args, max_catchup: int = 10, lead_periods: int = 0,
                 lateness: Callable[[], int] = lambda: 0, **kw) -> None:
        super().__init__(*args, **kw)
        self.lateness = lateness                 # ns this tick runs after its nominal time
        self.max_catchup = int(max_catchup)
        self.lead_periods = int(lead_periods)
        self.announced_ns = 0
        self.acked = False
        self.wait_since = 0
        self.n_late_starts = 0                   # segments whose acknowledgement came late
        self.fallback_active = False
        self.last_cmd_wall: int | None = None
        self.n_missed = 0                        # slipped plant periods
        self.new_command = True                  # the next period applies the latest command

    def _lead_ns(self) -> int:
        return self.lead_periods * self.ce * self.dt_ns

    def _segment_started(self) -> None:
        self.new_command = True                  # the reset plant gets the held command
        if self.lead_periods <= 0:
            self.state = State.RUN
            return
        self.state = State.WAIT_ACK
        self.announced_ns = self.seg_start_ns
        self.acked = False
        self.wait_since = self.wall()

    def ack(self, stamp: int, index: int) -> list[Action]:
        """The controller acknowledged the announcement of segment `index` starting at `stamp`."""
        if self.state is State.WAIT_ACK and stamp == self.announced_ns and index == self.index:
            self.acked = True
        return []

    def _wait_ack(self, now_ns: int, out: list[Action]) -> bool:
        """WAIT_ACK at a tick: True when the segment may start."""
        if not self.acked and self.wall() - self.wait_since > self.command_timeout_ns:
            out.append(warn(f"no segment acknowledgement from the controller within "
                             f"{self.command_timeout_ns * 1e-9:g} s; starting segment "
                             f"{self.index} anyway (the controller may not have reset)"))
            self.acked = True
        if not self.acked:
            if now_ns >= self.seg_start_ns:     # due, not acknowledged: one control period later
                if self.seg_start_ns == self.announced_ns:
                    self.n_late_starts += 1
                shift = -(-(now_ns - self.seg_start_ns + 1) // (self.ce * self.dt_ns))
                self.t0_ns += shift * self.ce * self.dt_ns
                self.seg_start_ns += shift * self.ce * self.dt_ns
            return False
        self.state = State.RUN
        return True

    def tick(self, now_ns: int) -> list[Action]:
        """The timer fired at `now_ns` (the node clock of the stamps)."""
        out: list[Action] = []
        state = self.state
        if state is DISCOVERY:
            if self._discovery_over(out):
                # the time line starts at this tick's nominal time on its timer's grid, not
                # when it ran: a later tick less late than this one then still finds its
                # sample due (announced one period before its first sample)
                self.t0_ns = int(now_ns) - int(self.lateness())
                self._start_segment(out)
            return out
        if state is WAIT_ACK and not self._wait_ack(now_ns, out):
            return out
        if self.state is not RUN:
            return out
        due = (now_ns - self.t0_ns) // self.dt_ns        # the latest sample that is due
        steps = 0
        while self.k_global <= due and steps < self.max_catchup and self.state is RUN:
            if self.fallback_active:
                currents = FALLBACK
            elif self.new_command:               # commands come every control period: the
                currents = COMMAND               # periods between them hold what the plant has
                self.new_command = False
            else:
                currents = HOLD
            self._step(out, currents)
            steps += 1
            if self.k >= self.n_samples:
                self._end_segment(out)
        behind = due - self.k_global + 1
        if behind > 0 and self.state is RUN:
            slip = -(-behind // self.ce) * self.ce       # whole control periods
            self.t0_ns += slip * self.dt_ns
            self.seg_start_ns += slip * self.dt_ns
            self.n_missed += slip
        return out

    def command(self) -> list[Action]:
        """A (valid) current command arrived; it is applied from the next sample on."""
        self.last_cmd_wall = self.wall()
        self.new_command = True
        if self.fallback_active:
            self.fallback_active = False
            return [info("commands resumed")]
        return []

    def poll(self) -> list[Action]:
        """The watchdog: no command for `command_timeout_ns` -> the fallback."""
        if self.state is not State.RUN or self.fallback_active:
            return []
        last = self.last_cmd_wall if self.last_cmd_wall is not None else self.running_wall
        if last is None or self.wall() - last <= self.command_timeout_ns:
            return []
        self.fallback_active = True
        self.n_timeouts += 1
        return [warn(f"no command for {self.command_timeout_ns * 1e-9:g} s: fallback "
                      f"'{self.fallback}'"), Action(Do.FALLBACK)]
