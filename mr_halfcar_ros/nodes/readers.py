"""Whether a publisher has matched readers, asked of DDS once every few publications instead of
at every one.

The plant publishes the ground truth (and the lockstep `sensor_sync`) only while someone reads
it (nodes/plant_node.py). `Publisher.get_subscription_count()` goes through rcl and rmw into
Fast DDS's matching tables, under their locks: at 1 kHz, two such queries a period cost the
real-time plant several microseconds of CPU per period on the 2-core machine of BENCHMARKS.md.
A reader that matches is noticed at the next refresh (at most `every` publications later);
`refresh()` forces one, which the plant does at the start of every segment, so a reader matched
before a segment starts gets every sample of it, as before. A volatile writer's message reaches
only the readers matched at that moment anyway: a late reader never had the earlier samples.
A plain class: the count is any callable, tested without DDS."""
from __future__ import annotations

from collections.abc import Callable


class MatchedReaders:
    """`any()`: the latest answer of `count() > 0`, asked again every `every` calls."""

    def __init__(self, count: Callable[[], int], every: int = 16) -> None:
        if every < 1:
            raise ValueError("every must be >= 1")
        self._count = count
        self.every = every
        self._left = 0
        self._any = False

    def refresh(self) -> bool:
        """Ask now (and restart the countdown)."""
        self._any = self._count() > 0
        self._left = self.every - 1
        return self._any

    def any(self) -> bool:
        if self._left <= 0:
            return self.refresh()
        self._left -= 1
        return self._any
