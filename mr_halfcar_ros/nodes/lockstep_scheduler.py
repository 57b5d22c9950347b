"""The lockstep plant's scheduler (the plant is the clock), a plain state machine like the
real-time one of nodes/realtime_scheduler.py, on the time line, actions and discovery of
nodes/scheduler.py. No rclpy here (test/test_scheduler.py drives it without DDS).

After announcing a segment it waits for the controller's acknowledgement (WAIT_ACK); at a
control instant (k % control_every == 0) it publishes sample k and waits for the command stamped
with sample k (WAIT_CMD) before advancing past it. Without an answer within
`command_timeout_ns` (wall clock) it warns, applies the fallback and runs on without waiting,
one step per `kick`, until commands arrive again. With `recorder_lead_ns` > 0 it also paces
itself on the recorders (another process may lag behind the plant's writers' history and lose
samples; nodes/recorder_pacing.py): once a recorder is present at the program's start or has
reported (`recorded`: every message of the samples up to a stamp is taken), a control instant
more than `recorder_lead_ns` past the slowest recorder's report waits (WAIT_REC) for the next
one, and the program's end for the report of its last sample; a recorder that holds a wait up
with no report that moves within `recorder_timeout_ns`, or that has gone -> a warning, and the
plant paces on the others, or runs on (or ends) without pacing until a recorder reports again.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

from mr_halfcar_ros.nodes.recorder_pacing import RecorderPacing, describe
from mr_halfcar_ros.nodes.scheduler import (
    COMMAND,
    DISCOVERY,
    FALLBACK,
    HOLD,
    RUN,
    WAIT_CMD,
    Action,
    BaseScheduler,
    Currents,
    Do,
    State,
    info,
    warn,
)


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
