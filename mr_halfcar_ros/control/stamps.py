"""Stamp check of one sensor stream (per scenario): which samples may count as newer.

A sample's stamp is accepted when it is later than the stream's last accepted stamp by at most
`max_jump` ns (the first sample of a stream is accepted as it is). Anything else is rejected and
counted, and it moves nothing:
- `backwards`: not later than the last accepted stamp (a repeat, an out-of-order or a late
  message);
- `jumps`: more than max_jump after it, or more than max_jump before it: one sample stamped far
  in the future (or past) no longer makes every later sample look "older" (issue 16, item 4).
A real change of the stream's clock (a restarted plant or sensor, a clock step) shows as
RESYNC samples in a row, each later than the one before by at most max_jump, all off the old
clock: the stream then takes the new clock (counted in `resyncs`). A sample within max_jump
after the last one always breaks such a run, so the one wild sample cannot take over.
"""
from __future__ import annotations

import numpy as np

RESYNC = 3            # consecutive consistent samples off the clock that make a new clock


class StampGate:
    """Stamp check for N scenarios of one stream (module doc); `check` per message."""

    def __init__(self, n: int, max_jump_ns: int) -> None:
        self.n = n
        self.max_jump_ns = int(max_jump_ns)
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.last = np.zeros(n, dtype=np.int64)
        self.started = np.zeros(n, dtype=bool)
        self.cand = np.zeros(n, dtype=np.int64)     # newest off-clock sample of a run
        self.cand_run = np.zeros(n, dtype=np.int64)
        self.backwards = 0
        self.jumps = 0
        self.resyncs = 0

    def forget_clock(self) -> None:
        """A new program (the controller saw the plant restart): every stream's next sample is
        taken as its first; the counters stay."""
        self.started[:] = False
        self.cand_run[:] = 0

    def check(self, stamps: np.ndarray, present: np.ndarray | None = None) -> np.ndarray:
        """(N,) bool: which of `stamps` (N,) int64 ns (only where `present`) are accepted; the
        accepted ones become the streams' last stamps."""
        stamps = np.asarray(stamps, dtype=np.int64)
        present = np.ones(self.n, dtype=bool) if present is None else np.asarray(present, bool)
        step = stamps - self.last
        on_clock = self.started & (np.abs(step) <= self.max_jump_ns)
        ok = present & (~self.started | (on_clock & (step > 0)))
        back = present & on_clock & (step <= 0)
        off = present & self.started & ~on_clock
        if off.any():
            follows = (self.cand_run > 0) & (stamps > self.cand) & (
                stamps - self.cand <= self.max_jump_ns)
            self.cand_run = np.where(off, np.where(follows, self.cand_run + 1, 1), self.cand_run)
            self.cand = np.where(off, stamps, self.cand)
            resync = off & (self.cand_run >= RESYNC)
            if resync.any():
                self.resyncs += int(resync.sum())
                ok |= resync
                off &= ~resync
            self.jumps += int(off.sum())
        if ok.any():
            self.cand_run = np.where(ok, 0, self.cand_run)
        self.backwards += int(back.sum())
        self.last = np.where(ok, stamps, self.last)
        self.started |= ok
        return ok


class ScalarStampGate:
    """StampGate for one stream of one scenario, on plain ints (the controller node's
    per-message path); the same rules, checked against StampGate (test/test_streams_stamps.py)."""

    __slots__ = ("max_jump_ns", "last", "started", "cand", "cand_run", "backwards", "jumps",
                 "resyncs")

    def __init__(self, max_jump_ns: int) -> None:
        self.max_jump_ns = int(max_jump_ns)
        self.reset()

    def reset(self) -> None:
        self.last = self.cand = self.cand_run = 0
        self.started = False
        self.backwards = self.jumps = self.resyncs = 0

    def forget_clock(self) -> None:
        """As StampGate.forget_clock."""
        self.started, self.cand_run = False, 0

    def check(self, stamp: int) -> bool:
        if not self.started:
            self.started, self.last, self.cand_run = True, stamp, 0
            return True
        step = stamp - self.last
        if -self.max_jump_ns <= step <= self.max_jump_ns:
            if step > 0:
                self.last, self.cand_run = stamp, 0
                return True
            self.backwards += 1
            return False
        follows = self.cand_run > 0 and 0 < stamp - self.cand <= self.max_jump_ns
        self.cand_run = self.cand_run + 1 if follows else 1
        self.cand = stamp
        if self.cand_run >= RESYNC:
            self.resyncs += 1
            self.last, self.cand_run = stamp, 0
            return True
        self.jumps += 1
        return False
