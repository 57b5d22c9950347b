"""The batch engine's sample loop on both cores: the plant of one part of the batch runs while the
controllers of the other part run (offline/batch.py run_batch: ideal streams, noise-free sensors).

The sorted scenarios (batch.prepare) are split at a controller-group boundary into two segments
A and B. With C(s, k) the controllers of segment s on sample k and P(s, k) its plant period k
(hold the commands of sample k, RK4 to (k + 1) dt, sample k + 1 and record it), each segment is
the chain C(s, 0) -> P(s, 0) -> C(s, 1) -> ..., independent of the other one, so the loop runs
the phases {C(A, k), P(B, k - 1)} then {C(B, k), P(A, k)}: the controllers (Python, the calling
thread) of one segment beside the plant (accel/rows.py, compiled without the GIL) of the other.
The plant's rows of a phase are claimed in chunks by a worker thread from the front and, once
its controllers are done, by the calling thread from the back (accel/rows.py), so both finish
together whatever the controllers cost, and each row stays on one core but near where they
meet. A batch of one group runs C(k) then P(k) over both threads. The controllers read the
truth and readings of sample k as views of a ring of RING samples (the serial loop gives fresh
arrays): they stay valid for RING samples. Each scenario's arithmetic and its order are those
of the serial loop (the plant kernels' row loops on the same rows, sums of squares accumulated
per scenario in sample order), so the numbers are bit for bit the same on any split and any
thread count; with one numba thread the same loop runs on the calling thread alone.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from mr_halfcar_ros.accel import rows
from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.entry import compiled_entry
from mr_halfcar_ros.model.halfcar import N_READINGS, N_TRUTH
from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.offline.loop_state import LoopState
from mr_halfcar_ros.signals import GroundTruth

RING = 8                 # samples of truth and readings kept for the controllers


def split_point(groups: Sequence[tuple[slice, ControllerRuntime]]) -> int:
    """The group boundary nearest the middle of the batch (0: one segment)."""
    n = groups[-1][0].stop
    bounds = [sl.stop for sl, _ in groups[:-1]]
    return min(bounds, key=lambda b: abs(2 * b - n)) if bounds else 0


class PipelinedLoop(LoopState):
    """run_batch's sample loop (module docstring). `plant`: the batch's PlantSimulator on the
    numba kernels, noise-free sensors; `record`, `signals`: truth fields (GroundTruth order)
    traced and summed over the evaluation window (LoopState); `threads`: 1 or 2."""

    def __init__(self, plant: PlantSimulator,
                 groups: Sequence[tuple[slice, ControllerRuntime]], n_samples: int, k_eval: int,
                 record: Sequence[str], signals: Sequence[str], threads: int) -> None:
        super().__init__(plant, n_samples, k_eval, record, signals)
        self.groups = list(groups)
        m = split_point(self.groups) if threads > 1 else 0
        bounds = [(0, m), (m, self.n)] if m else [(0, self.n)]
        self.segments = [(lo, hi, [(sl, rt) for sl, rt in self.groups if lo <= sl.start < hi])
                         for lo, hi in bounds]
        if self.n > rows.MAX_ROWS:
            raise ValueError(f"the pipelined loop takes at most {rows.MAX_ROWS} scenarios, "
                             f"not {self.n} (accel/rows.py: the claim word)")
        self.threads = threads
        # the samples in flight: segment A's k + 1 while B's controllers read k (RING > 2)
        self.ring_truth = np.empty((RING, self.n, N_TRUTH))
        self.ring_clean = np.empty((RING, self.n, N_READINGS))
        self.first: tuple[np.ndarray, np.ndarray] = (self.ring_truth[0], self.ring_clean[0])
        self.ctl = np.zeros(rows.CTL_SIZE, dtype=np.int64)
        self.seq = 0
        self.own_rows = 0            # plant rows this thread took (the worker the rest)
        self.worker: threading.Thread | None = None
        self.yield_fn = rows.sched_yield_address()
        # the caller's two calls a phase through their compiled entries (entry.py): numba's
        # dispatcher would work out the types of 22 arguments, two of them long tuples, every
        # call; the arrays are this loop's own for its whole life
        self._row_args = self._args()
        self._start = compiled_entry(rows.start_job, (self.ctl, 1, 0, 1, 0, 0, 1))
        self._finish = compiled_entry(rows.finish_job,
                                      (self.ctl, 1, self.yield_fn, *self._row_args))

    # -- the two kinds of work ------------------------------------------------------------
    def _args(self) -> tuple:
        """The arguments the row kernels share, after (ctl, seq[, yield_fn])."""
        p = self.plant
        return (self.x, p.dt, p.substeps, self.n_samples, self.k_eval, p.road.kernel_args,
                self.commands, self.held, self.clipped, p.i_max, self.polys, p.model.P,
                p.model.g, self.ring_truth, self.ring_clean, self.sums, self.sig, self.traces,
                self.rec)

    def _control(self, s: int, k: int, replay: np.ndarray | None,
                 order: Sequence[int]) -> None:
        """C(segment s, k): the commands of its rows for sample k."""
        lo, hi, groups = self.segments[s]
        if replay is not None:
            self.commands[lo:hi] = replay[k][order[lo:hi]]
            return
        truth, clean = self._sample(k)
        for sl, runtime in groups:
            out = runtime.on_sample(k, clean[sl], GroundTruth.from_matrix(truth[sl])
                                    if runtime.cp.ideal_sensing else None)
            if out is not None:
                self.commands[sl] = out

    def _sample(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        if k == 0:
            return self.first
        return self.ring_truth[k % RING], self.ring_clean[k % RING]

    def _plant(self, s: int, k: int, control: Callable[[], None] | None) -> None:
        """P(segment s, k) in chunks on the worker and this thread, this thread's share after
        `control` (the other segment's controllers)."""
        lo, hi, _ = self.segments[s]
        self.seq = seq = self.seq + 1
        self._start(self.ctl, seq, lo, hi, k, (k + 1) % RING,
                    rows.CHUNK if self.worker is not None else hi - lo)
        if control is not None:
            control()
        self.own_rows += self._finish(self.ctl, seq, self.yield_fn, *self._row_args)

    # -- the loop -------------------------------------------------------------------------
    def run(self, replay: np.ndarray | None, order: Sequence[int],
            tick: Callable[[int], None] | None = None) -> None:
        """All samples; sums, traces, clipped hold the records afterwards. `replay`: the
        commands (n_samples, N, 2) in the caller's order, `order` the sorted scenarios' indices
        into it; `tick(k)` after sample k's controllers."""
        clean, truth = self.plant.sample_arrays()          # sample 0 of every scenario
        self.first = (truth, clean)
        rows.record_all(truth, 0, self.k_eval <= 0, self.sums, self.sig, self.traces,
                        self.rec)
        if self.threads > 1:
            self.ctl[rows.CTL_READY] = self.ctl[rows.CTL_QUIT] = 0
            self.worker = threading.Thread(
                target=rows.worker_loop, args=(self.ctl, self.yield_fn, *self._row_args),
                name="mr-halfcar-plant", daemon=True)
            self.worker.start()
        try:
            # until the worker is in its compiled loop: starting it takes the GIL several times,
            # which this thread's Python controllers would hold for ~5 ms each (the switch
            # interval): the first ~100 samples ran on this thread alone (30-45 ms). Inside
            # the try: an exception here (Ctrl-C) still tells the worker to quit
            while (self.worker is not None and not self.ctl[rows.CTL_READY]
                   and self.worker.is_alive()):
                time.sleep(50e-6)
            for k in range(self.n_samples):
                if len(self.segments) == 1:
                    self._control(0, k, replay, order)
                    self._plant(0, k, None)
                else:
                    # {C(A, k), P(B, k - 1)}, then {C(B, k), P(A, k)}
                    if k > 0:
                        self._plant(1, k - 1, lambda k=k: self._control(0, k, replay, order))
                    else:
                        self._control(0, k, replay, order)
                    self._plant(0, k, lambda k=k: self._control(1, k, replay, order))
                if tick is not None:
                    tick(k)
            if len(self.segments) == 2:
                self._plant(1, self.n_samples - 1, None)
        finally:
            if self.worker is not None:
                rows.publish(self.ctl, rows.CTL_QUIT, 1)
                self.worker.join()
                self.worker = None
