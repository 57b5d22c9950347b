"""Two clocks of a bag: the time a message was recorded (bag time) and the stamp of the truth
samples (sample time). Messages without a sample stamp of their own (run parameters,
diagnostics) are placed in sample time by the latest truth sample recorded before them."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mr_halfcar_ros.offline.bagio import VectorSeries


class Timeline:
    """Bag time -> sample time (the stamp of the latest truth sample recorded by then), and
    which segments overlap an interval of sample time."""

    def __init__(self, truth: VectorSeries, spans: Sequence[tuple[int, int, int]]):
        self.log = truth.log_time
        self.stamp = truth.stamp
        self.spans = spans                      # (index, start, end), sample time

    def sample_time(self, t_log: int) -> int:
        if self.log.size == 0:
            return int(t_log)
        k = int(np.searchsorted(self.log, t_log, side="right")) - 1
        return int(self.stamp[k]) if k >= 0 else int(self.stamp[0]) - 1

    def overlapping(self, t0: int, t1: int) -> list[int]:
        """Segments with samples in (t0, t1] (sample time)."""
        return [i for i, a, b in self.spans if a <= t1 and t0 < b]

    def before_program(self, t: int) -> bool:
        """Sample time t is at or before the first segment's start, or before the first truth
        sample recorded: what a node reported then describes no sample of the program. (On sim
        time a node's clock reads 0 until the first /clock, and a lockstep program's first
        sample is at 0 too: the start-up states of a launch, "inactive", "no sensor data yet",
        are logged at the first sample's time. A real-time segment that starts late, for a
        late acknowledgement, has them logged after its announced start.)"""
        if not self.spans:
            return False
        return (t <= min(a for _, a, _ in self.spans)
                or (self.stamp.size > 0 and t < int(self.stamp[0])))
