"""Two graphs on one ROS domain (issue 16, item 8): a run that shares its topics with another
graph's nodes takes their messages (J_vs 0.929 instead of 0.825, exit 0, in a probe).

- `claim_domain`: the automatic domain id of a one-process graph is one that no other process
  of this package on the machine holds: an exclusive lock on a file per id (held until the
  process exits), probed from a PID-derived start; `101 - pid % 20` (before) gave two
  concurrent runs the same id one time in 20.
- `ForeignPublishers`: graph introspection (rclpy `get_publishers_info_by_topic`): a topic of
  this run with more publishers than this run's own nodes created has a publisher of another
  graph. No rclpy at import; the nodes are passed in.
"""
from __future__ import annotations

import os
import tempfile
from collections import Counter
from collections.abc import Iterable, Sequence
from typing import Any

PRIVATE_DOMAINS = range(82, 102)        # the one-process graphs' range (tests use 1..81)
_HELD: list[Any] = []                   # the lock files of the ids this process holds


def claim_domain(candidates: Sequence[int] = PRIVATE_DOMAINS, lock_dir: str | None = None,
                 start: int | None = None) -> int:
    """A domain id of `candidates` whose lock file this process could lock exclusively (the
    lock is held until exit). RuntimeError if every id is held."""
    import fcntl
    lock_dir = lock_dir or os.path.join(tempfile.gettempdir(), "mr_halfcar_domains")
    os.makedirs(lock_dir, exist_ok=True)
    n = len(candidates)
    first = os.getpid() if start is None else start
    for k in range(n):
        domain = candidates[(first + k) % n]
        f = open(os.path.join(lock_dir, f"{domain}.lock"), "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _HELD.append(f)
        return domain
    raise RuntimeError(f"every ROS domain id {candidates[0]}..{candidates[-1]} is held by "
                       f"another run on this machine; set ROS_DOMAIN_ID")


class ForeignPublishers:
    """Publishers of this run's topics that none of its `nodes` created."""

    def __init__(self, nodes: Iterable[Any]) -> None:
        self.nodes = list(nodes)
        self.seen: dict[str, set[str]] = {}          # topic -> "namespace/name" of foreigners

    def own_counts(self) -> Counter:
        return Counter(p.topic_name for n in self.nodes for p in n.publishers)

    def check(self) -> dict[str, set[str]]:
        """Look now; returns (and accumulates in `seen`) topic -> foreign node names."""
        probe = self.nodes[0]
        found: dict[str, set[str]] = {}
        for topic, own in self.own_counts().items():
            if topic in ("/rosout", "/parameter_events", "/diagnostics"):
                continue                            # every node has these: not a graph's data
            infos = probe.get_publishers_info_by_topic(topic)
            if len(infos) > own:
                ours = {self._name(n) for n in self.nodes}
                names = {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos}
                found[topic] = (names - ours) or names      # same names: another copy of ours
        for topic, names in found.items():
            self.seen.setdefault(topic, set()).update(names)
        return found

    @staticmethod
    def _name(node: Any) -> str:
        return node.get_fully_qualified_name()

    def summary(self) -> str:
        return "; ".join(f"{t} (also by {', '.join(sorted(n))})"
                         for t, n in sorted(self.seen.items()))
