"""What a lockstep plant knows of the recorders it paces on (nodes/lockstep_scheduler.py,
WAIT_REC): a plain class, no rclpy.

Each recorder reports, under its own name (nodes/recorder_progress.py: its node's fully
qualified name and a token of its own, "/recorder#3fa2c1d9", so that two recorders of one node
name stay apart), the sample up to which it has taken every per-sample message. The plant may
run `lead_ns` past the slowest of them: with two recorders the slower sets the pace, so
neither falls out of the writers' history.

- The recorders present when the program starts have taken nothing yet: `start` counts them
  per node name (their report publishers on the graph; UNNAMED for those not named yet:
  discovery names a node after its endpoints match), and until each has reported, the
  pending ones count as having taken nothing. A first report is taken for one of those of
  its node name, else for an unnamed one, else for a recorder that joined later, which
  counts from its first report.
- A recorder is dropped from the pacing when it has gone from the graph (its node name has
  fewer report publishers than entries: the one that moved least recently goes), or when it
  holds a wait up and has sent no report that moves for `timeout_ns`, counted from the later
  of its last move and the wait's start (`drop`: another recorder that moves is kept); its
  next report brings it back. The pending ones are dropped together, the same way.
- Only the report that names a recorder on the graph counts (a node that publishes the report
  and reads the truth or the sync; while a report publisher has no node name yet, any name
  could be it); one that names another node, or none, is refused and counted, so that a junk
  publisher of the topic cannot hold the plant back. The latest refused report of each name
  is kept and taken once the graph shows its node as a recorder: a recorder's reports can
  come before the plant's graph has its name, and it sends none while it has nothing new.
  The name is the report's word (rclpy's events executor gives no publisher id): a node
  that sends reports under a recorder's node name is taken for a recorder, and can loosen
  the pacing or hold the plant up as a stalled recorder would. The graph is asked at most
  once per LOOKUP_NS.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence

from mr_halfcar_ros.nodes.recorder_progress import MAX_RECORDERS

LOOKUP_NS = 20_000_000        # the recorders on the graph, asked at most this often
UNNAMED = "?"                 # in recorders(): a report publisher whose node is not known yet
PENDING = "the recorder(s) present at the start"     # the pending ones, in messages


def describe(who: str, what: str) -> str:
    """'the recorder <who> <what>', for the log."""
    return f"{who} {what}" if who == PENDING else f"the recorder {who} {what}"


def node_of(who: str) -> str:
    """The node name in a recorder's report name ("/ns/recorder#token" -> "/ns/recorder")."""
    return who.split("#", 1)[0]


class RecorderPacing:
    """`recorders()`: one fully qualified node name per report publisher of a recorder on the
    graph now, UNNAMED for one whose node has no name yet (asked at the program's start, for
    a name first reported, and while a wait is held up; at most once per LOOKUP_NS).
    `wall()`: wall-clock ns."""

    def __init__(self, lead_ns: int, timeout_ns: int, recorders: Callable[[], Sequence[str]],
                 wall: Callable[[], int]) -> None:
        self.lead_ns = int(lead_ns)          # 0: never wait for a recorder
        self.timeout_ns = int(timeout_ns)
        self.recorders = recorders
        self.wall = wall
        self.taken: dict[str, int] = {}      # recorder -> it has every sample up to this stamp
        self.moved_at: dict[str, int] = {}   # recorder -> wall ns its stamp last moved
        self.pending: Counter[str] = Counter()   # present at the start, not reported yet
        self.pending_since = 0               # ... they have taken nothing before this stamp
        self.pending_at = 0                  # ... counted at this wall ns
        self.lost: set[str] = set()          # dropped: its next report says it is back
        self._pending_lost = False           # the pending ones were dropped: likewise
        self.refused = 0                     # reports of no recorder on the graph, or too many
        self._seen: Counter[str] = Counter()
        self._seen_at: int | None = None
        self._parked: dict[str, int] = {}      # refused name -> its latest stamp, to retry

    @property
    def on(self) -> bool:
        return self.lead_ns > 0

    @property
    def n_pending(self) -> int:
        return sum(self.pending.values())

    @property
    def slowest(self) -> int | None:
        """The stamp up to which every recorder paced on has taken every sample."""
        if self.n_pending:
            return min([self.pending_since, *self.taken.values()])
        return min(self.taken.values()) if self.taken else None

    def on_graph(self, fresh: bool = False) -> Counter[str]:
        """Report publishers per recorder node name on the graph (UNNAMED: not named yet),
        asked again if older than LOOKUP_NS."""
        now = self.wall()
        if fresh or self._seen_at is None or now - self._seen_at >= LOOKUP_NS:
            self._seen, self._seen_at = Counter(self.recorders()), now
        return self._seen

    def retry(self) -> bool:
        """Take the kept refused reports whose node the graph now shows as a recorder; True
        if the slowest moved."""
        admitted = [w for w in self._parked if self._admit(w)]
        if not admitted:
            return False
        before = self.slowest
        for who in admitted:
            self.report(self._parked.pop(who), who)
        now = self.slowest
        return before is None or (now is not None and now > before)

    def reset(self) -> None:
        """A new program: no recorder known."""
        self.taken.clear()
        self.moved_at.clear()
        self.lost.clear()
        self.pending.clear()
        self._pending_lost = False
        self._seen_at = None
        self._parked.clear()

    def start(self, before_ns: int) -> None:
        """The program starts: every recorder present has taken nothing before `before_ns`."""
        self.reset()
        self.pending = Counter(self.on_graph(fresh=True))
        self.pending_since, self.pending_at = before_ns, self.wall()

    def report(self, stamp: int, who: str) -> tuple[bool, bool]:
        """Recorder `who` has every sample up to `stamp`. Returns (the slowest moved, `who`
        is back after it was dropped)."""
        before = self.slowest
        prev = self.taken.get(who)
        stamp = int(stamp)
        if prev is None:
            if not self._admit(who):
                self.refused += 1
                if "#" in who:               # a recorder's kind of name: kept to retry
                    if len(self._parked) >= 4 * MAX_RECORDERS and who not in self._parked:
                        self._parked.clear()         # a flood of names: forget them
                    self._parked[who] = max(stamp, self._parked.get(who, stamp))
                return False, False
            start = next((k for k in (node_of(who), UNNAMED) if self.pending[k] > 0), None)
            if start is not None:            # one of those present at the start
                self.pending[start] -= 1
            elif self._pending_lost:         # one of those present at the start, dropped
                self._pending_lost = False
                self.lost.add(who)
            self.taken[who], self.moved_at[who] = stamp, self.wall()
        elif stamp > prev:
            self.taken[who], self.moved_at[who] = stamp, self.wall()
        back = who in self.lost
        self.lost.discard(who)
        now = self.slowest
        return (before is None or (now is not None and now > before)), back

    def _admit(self, who: str) -> bool:
        """A name first reported is paced on if its node is a recorder on the graph."""
        if len(self.taken) >= MAX_RECORDERS or "#" not in who:
            return False
        graph = self.on_graph()
        return node_of(who) in graph or graph[UNNAMED] > 0

    def behind(self, stamp: int) -> bool:
        """The sample at `stamp` is more than the lead past the slowest recorder."""
        slowest = self.slowest
        return slowest is not None and stamp - slowest > self.lead_ns

    def drop(self, wait_since: int, holds_up: Callable[[int], bool]) -> list[tuple[str, str]]:
        """Drop the recorders gone from the graph, and those that hold the wait begun at
        `wait_since` up (`holds_up(their stamp)`) without a move for `timeout_ns`; returns
        (name, why) of each dropped (PENDING for the pending ones)."""
        present = self.on_graph()
        now = self.wall()
        stalled = f"sent no report within {self.timeout_ns * 1e-9:g} s"
        dropped = []
        by_node: dict[str, list[str]] = {}
        for who in self.taken:
            by_node.setdefault(node_of(who), []).append(who)
        for node, names in by_node.items():  # more entries than publishers: the stalest went
            names.sort(key=self.moved_at.__getitem__, reverse=True)
            dropped += [(who, "has gone") for who in names[present.get(node, 0):]]
        for who, stamp in self.taken.items():
            if ((who, "has gone") not in dropped and holds_up(stamp)
                    and now - max(self.moved_at[who], wait_since) > self.timeout_ns):
                dropped.append((who, stalled))
        for who, _ in dropped:
            del self.taken[who], self.moved_at[who]
            self.lost.add(who)
        if len(self.lost) > 4 * MAX_RECORDERS:   # names of long ago: no longer worth a message
            self.lost.clear()
        if self.n_pending:
            if not present:
                dropped.append((PENDING, "have gone"))
            elif (holds_up(self.pending_since)
                  and now - max(self.pending_at, wait_since) > self.timeout_ns):
                dropped.append((PENDING, stalled))
            if dropped and dropped[-1][0] == PENDING:
                self.pending.clear()
                self._pending_lost = True
        return dropped
