"""What a lockstep plant knows of the recorders it paces on (nodes/scheduler.py, WAIT_REC): a
plain class, no rclpy.

Each recorder reports, under its own name (nodes/recorder_progress.py), the sample up to which
it has taken every per-sample message. The plant may run `lead_ns` past the slowest of them:
with two recorders the slower sets the pace, so neither falls out of the writers' history.
A recorder present when the program starts has taken nothing yet (`start`); one that joins
later counts from its first report. A recorder is dropped from the pacing when it has gone
from the graph, or when a wait it holds up sees no report that moves within `timeout_ns`
(`drop`); its next report brings it back. Only a recorder on the graph is paced on: the
report of another node (junk, a name that is no recorder, no name at all) is refused and
counted, so that no publisher of the topic can hold the plant back.
"""
from __future__ import annotations

from collections.abc import Callable

from mr_halfcar_ros.nodes.recorder_progress import MAX_RECORDERS

RECHECK_NS = 1_000_000_000     # a refused name is looked up on the graph again after this


class RecorderPacing:
    """`recorders()`: the names of the recorders on the graph now (the fully qualified node
    names of the progress report's publishers, while a reader of what they report on is
    matched); called at the program's start, for a name first reported, and while a wait is
    held up. `wall()`: wall-clock ns."""

    def __init__(self, lead_ns: int, timeout_ns: int,
                 recorders: Callable[[], frozenset[str]], wall: Callable[[], int]) -> None:
        self.lead_ns = int(lead_ns)          # 0: never wait for a recorder
        self.timeout_ns = int(timeout_ns)
        self.recorders = recorders
        self.taken: dict[str, int] = {}      # recorder -> it has every sample up to this stamp
        self.lost: set[str] = set()          # dropped: its next report says it is back
        self.refused = 0                     # reports of no recorder on the graph, or too many
        self.wall = wall
        self._strangers: dict[str, int] = {}   # refused name -> wall ns it was looked up

    @property
    def on(self) -> bool:
        return self.lead_ns > 0

    @property
    def slowest(self) -> int | None:
        """The stamp up to which every recorder paced on has taken every sample."""
        return min(self.taken.values()) if self.taken else None

    def reset(self) -> None:
        self.taken.clear()
        self.lost.clear()

    def start(self, before_ns: int) -> None:
        """The program starts: each recorder present has taken nothing before `before_ns`."""
        for who in self.recorders():
            self.taken.setdefault(who, before_ns)

    def report(self, stamp: int, who: str) -> tuple[bool, bool]:
        """Recorder `who` has every sample up to `stamp`. Returns (the slowest moved, `who`
        is back after it was dropped)."""
        before = self.slowest
        prev = self.taken.get(who)
        if prev is None and not self._admit(who):
            self.refused += 1
            return False, False
        self.taken[who] = int(stamp) if prev is None else max(prev, int(stamp))
        back = who in self.lost
        self.lost.discard(who)
        now = self.slowest
        return (before is None or (now is not None and now > before)), back

    def _admit(self, who: str) -> bool:
        """A name first reported is paced on if it is a recorder on the graph (looked up at
        most once a RECHECK_NS per refused name: a late recorder's endpoints may show on the
        graph after its first report)."""
        if not who or len(self.taken) >= MAX_RECORDERS:
            return False
        now = self.wall()
        if now - self._strangers.get(who, now - RECHECK_NS) < RECHECK_NS:
            return False
        if who in self.recorders():
            self._strangers.pop(who, None)
            return True
        if len(self._strangers) >= 4 * MAX_RECORDERS:      # a flood of names: forget them
            self._strangers.clear()
        self._strangers[who] = now
        return False

    def behind(self, stamp: int) -> bool:
        """The sample at `stamp` is more than the lead past the slowest recorder."""
        slowest = self.slowest
        return slowest is not None and stamp - slowest > self.lead_ns

    def drop(self, timed_out: bool, holds_up: Callable[[int], bool]) -> list[tuple[str, str]]:
        """Drop the recorders gone from the graph and, when the wait has `timed_out`, those
        that hold it up (`holds_up(their stamp)`); returns (name, why) of each dropped."""
        present = self.recorders()
        dropped = []
        for who, stamp in self.taken.items():
            if who not in present:
                dropped.append((who, "has gone"))
            elif timed_out and holds_up(stamp):
                dropped.append((who, f"sent no report within {self.timeout_ns * 1e-9:g} s"))
        for who, _ in dropped:
            del self.taken[who]
            self.lost.add(who)
        return dropped
