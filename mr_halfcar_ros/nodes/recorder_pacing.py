"""What a lockstep plant knows of the recorders it paces on (nodes/scheduler.py, WAIT_REC): a
plain class, no rclpy.

Each recorder reports, under its own name (nodes/recorder_progress.py: its node's fully
qualified name and a token of its own, "/recorder#3fa2c1d9", so that two recorders of the same
node name stay apart), the sample up to which it has taken every per-sample message. The plant
may run `lead_ns` past the slowest of them: with two recorders the slower sets the pace, so
neither falls out of the writers' history. A recorder present when the program starts has
taken nothing yet (`start`); one that joins later counts from its first report. A recorder is
dropped from the pacing when it has gone from the graph, or when it holds a wait up and has
sent no report that moves for `timeout_ns`, counted from the later of its last move and the
wait's start (`drop`; another recorder that moves meanwhile is not dropped with it); its next
report brings it back.

Only the reports of a recorder on the graph count: a name whose node is no recorder there (a
node that publishes the report and reads the truth or the sync), or no name at all, is
refused and counted, so that a junk publisher of the topic cannot hold the plant back. The
name is what the report says, not who sent it (rclpy's events executor gives no publisher id):
a node that spoofs a recorder's name can loosen the pacing, or, by re-announcing a recorder
that was dropped with an old stamp, hold the plant for one `timeout_ns`. The graph is asked
at most once per LOOKUP_NS, whatever arrives.
"""
from __future__ import annotations

from collections.abc import Callable

from mr_halfcar_ros.nodes.recorder_progress import MAX_RECORDERS

LOOKUP_NS = 20_000_000        # the recorders on the graph, asked at most this often
UNNAMED = "?"                 # in recorders(): a report publisher whose node is not known yet


def node_of(who: str) -> str:
    """The node name in a recorder's report name ("/ns/recorder#token" -> "/ns/recorder")."""
    return who.split("#", 1)[0]


class RecorderPacing:
    """`recorders()`: the fully qualified node names of the recorders on the graph now, and
    UNNAMED while a publisher of the report has no node name yet (discovery gives a node's
    name after its endpoints); asked at the program's start, for a name first reported, and
    while a wait is held up, at most once per LOOKUP_NS. `wall()`: wall-clock ns.

    A recorder present at the start whose name is not known yet is the entry "" until its
    name shows on the graph or its first report comes."""

    def __init__(self, lead_ns: int, timeout_ns: int,
                 recorders: Callable[[], frozenset[str]], wall: Callable[[], int]) -> None:
        self.lead_ns = int(lead_ns)          # 0: never wait for a recorder
        self.timeout_ns = int(timeout_ns)
        self.recorders = recorders
        self.wall = wall
        self.taken: dict[str, int] = {}      # recorder -> it has every sample up to this stamp
        self.moved_at: dict[str, int] = {}   # recorder -> wall ns its stamp last moved
        self.lost: set[str] = set()          # dropped: its next report says it is back
        self.refused = 0                     # reports of no recorder on the graph, or too many
        self._seen: frozenset[str] = frozenset()
        self._seen_at: int | None = None

    @property
    def on(self) -> bool:
        return self.lead_ns > 0

    @property
    def slowest(self) -> int | None:
        """The stamp up to which every recorder paced on has taken every sample."""
        return min(self.taken.values()) if self.taken else None

    def on_graph(self, fresh: bool = False) -> frozenset[str]:
        """The recorders' node names on the graph, asked again if older than LOOKUP_NS."""
        now = self.wall()
        if fresh or self._seen_at is None or now - self._seen_at >= LOOKUP_NS:
            self._seen, self._seen_at = self.recorders(), now
            if "" in self.taken:             # the unnamed one of the start, named now?
                known = {node_of(k) for k in self.taken}
                named = sorted(n for n in self._seen if n != UNNAMED and n not in known)
                if named:
                    self._rename("", named[0])
        return self._seen

    def _rename(self, old: str, new: str) -> None:
        self.taken[new] = self.taken.pop(old)
        self.moved_at[new] = self.moved_at.pop(old)

    def reset(self) -> None:
        """A new program: no recorder known."""
        self.taken.clear()
        self.moved_at.clear()
        self.lost.clear()
        self._seen_at = None

    def start(self, before_ns: int) -> None:
        """The program starts: each recorder present has taken nothing before `before_ns`.
        Its reports are not known by name yet: it is known by node name until it reports."""
        now = self.wall()
        for name in self.on_graph(fresh=True):
            key = "" if name == UNNAMED else name
            self.taken[key] = before_ns
            self.moved_at[key] = now

    def report(self, stamp: int, who: str) -> tuple[bool, bool]:
        """Recorder `who` has every sample up to `stamp`. Returns (the slowest moved, `who`
        is back after it was dropped)."""
        before = self.slowest
        prev = self.taken.get(who)
        if prev is None:
            if not self._admit(who):
                self.refused += 1
                return False, False
            # its first report: it replaces the entry that start() made for it, by its node
            # name or, not known by name then, the unnamed one
            start_entry = node_of(who) if node_of(who) in self.taken else ""
            prev = self.taken.pop(start_entry, None)
            self.moved_at.pop(start_entry, None)
        stamp = int(stamp)
        if prev is None or stamp > prev:
            self.taken[who] = stamp
            self.moved_at[who] = self.wall()
        else:
            self.taken[who] = prev
        back = who in self.lost or node_of(who) in self.lost   # dropped before its first report
        self.lost.difference_update((who, node_of(who)))
        now = self.slowest
        return (before is None or (now is not None and now > before)), back

    def _admit(self, who: str) -> bool:
        """A name first reported is paced on if its node is a recorder on the graph."""
        if len(self.taken) >= MAX_RECORDERS or "#" not in who:
            return False
        return node_of(who) in self.on_graph()

    def behind(self, stamp: int) -> bool:
        """The sample at `stamp` is more than the lead past the slowest recorder."""
        slowest = self.slowest
        return slowest is not None and stamp - slowest > self.lead_ns

    def drop(self, wait_since: int, holds_up: Callable[[int], bool]) -> list[tuple[str, str]]:
        """Drop the recorders gone from the graph, and those that hold the wait begun at
        `wait_since` up (`holds_up(their stamp)`) without a move for `timeout_ns`; returns
        (name, why) of each dropped."""
        present = self.on_graph()
        now = self.wall()
        dropped = []
        for who, stamp in self.taken.items():
            if (node_of(who) not in present) if who else not present:
                dropped.append((who, "has gone"))
            elif holds_up(stamp) and now - max(self.moved_at[who], wait_since) > self.timeout_ns:
                dropped.append((who, f"sent no report within {self.timeout_ns * 1e-9:g} s"))
        for who, _ in dropped:
            del self.taken[who], self.moved_at[who]
            self.lost.add(who)
        return dropped
