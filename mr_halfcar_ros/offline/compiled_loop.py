"""The batch engine's compiled closed loop (offline/batch.py run_batch, where every controller
group's law has compiled rows: Controller.compiled_rows): the estimator, the law, the output
guard and the plant of each scenario run in compiled code (accel/closed_loop.py), BLOCK samples
a call, each group's rows in chunks on numba's threads. No Python runs per sample, and since
no row waits for another, both cores carry the whole batch step.

The controller groups' own objects hold the state: the estimator's rows, the FxLMS filters and
the runtime's counters (rejected samples, blind and unsafe commands, filter resets) are theirs
afterwards as after the serial loop, and the numbers are bit for bit the serial loop's.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

import numba
import numpy as np

from mr_halfcar_ros.accel import closed_loop, rows
from mr_halfcar_ros.control.interface import RowLaw
from mr_halfcar_ros.control.runtime import ESTIMATES_IN_TRUTH, ControllerRuntime
from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.model.sensors import NOISE_CHUNK
from mr_halfcar_ros.offline.loop_state import LoopState

# samples a call: progress and Ctrl-C between calls; a divisor of the sensor model's noise
# chunk, so that a block's noise is a view of it (SensorModel.noise_rows), not a copy
BLOCK = NOISE_CHUNK // 2
MIN_ROWS = 8             # rows a chunk at least: a smaller group stays on one thread

_FROM_TRUTH = np.array(ESTIMATES_IN_TRUTH, dtype=np.int64)
_NO_FILTER = (np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)),
              np.zeros((1, 1)), np.zeros(1), np.zeros(1), 0.0, (0.0, 0.0, 0.0, 0.0, 0.0))


class CompiledLoop(LoopState):
    """run_batch's sample loop in compiled code (module docstring). `plant`: the batch's
    PlantSimulator on the numba kernels (its sensor model's noise and bias included); `laws`:
    each group's Controller.compiled_rows(); `record`, `signals`: truth fields (GroundTruth
    order) traced and summed over the evaluation window (LoopState: sums, traces, clipped
    afterwards)."""

    def __init__(self, plant: PlantSimulator, groups: Sequence[tuple[slice, ControllerRuntime]],
                 laws: Sequence[RowLaw], n_samples: int, k_eval: int, record: Sequence[str],
                 signals: Sequence[str]) -> None:
        super().__init__(plant, n_samples, k_eval, record, signals)
        self.groups, self.laws = list(groups), list(laws)

    def _group_args(self, runtime: ControllerRuntime, law: RowLaw) -> tuple:
        """run_group's controller arguments after (n_chunks, lo, hi, k0, k1), and the counters."""
        est, cp = runtime.estimator, runtime.cp
        counts = np.zeros((runtime.n, closed_loop.N_COUNTS), dtype=np.int64)
        f = law.filter
        if f is None:
            flt = _NO_FILTER
        else:
            p = f.path
            flt = (f.h, f.u, f.r, p.x, p.A, p.B, p.C, p.D,
                   (f.mu, f.leakage, f.zeta, f.weight_limit, law.c_avg))
        # the true states' rows (ideal_sensing) in a buffer of their own: the estimator's rows
        # stay as the serial loop leaves them (untouched)
        rows_in = np.zeros_like(est.est) if cp.ideal_sensing else est.est
        args = (runtime.control_every, law.law, cp.ideal_sensing, _FROM_TRUTH, est.state, rows_in,
                est.C, runtime.bad_run, counts, law.gains, law.tanh,
                cp.failsafe_current, cp.sensor_timeout, *flt)
        return args, counts

    def run(self, tick: Callable[[int], None] | None = None) -> None:
        """All samples; sums, traces, clipped hold the records afterwards, the groups' objects
        their state and counters. `tick(k)` after sample k (called after each block)."""
        p = self.plant
        # sample 0 of every scenario, its noise-free readings: the noise of each sample is
        # drawn below (SensorModel.noise_rows), the same rows `sample_arrays` would add
        truth, clean = p.model.sample(p.x, p.t, p.road, p.currents, own=True)
        truth, clean = truth.copy(), clean.copy()  # (rows are written here)
        sensors = p.sensors
        bias = sensors.bias
        no_noise = np.zeros((1, 1, clean.shape[1]))
        bias_row = np.zeros(clean.shape[1]) if bias is None else bias
        rows.record_all(truth, 0, self.k_eval <= 0, self.sums, self.sig, self.traces, self.rec)
        plant_args = (self.x, p.dt, p.substeps, self.n_samples, self.k_eval, p.road.kernel_args,
                      self.commands, self.held, self.clipped, p.i_max, self.polys, p.model.P,
                      p.model.g, truth, clean, self.sums, self.sig, self.traces, self.rec)
        threads = numba.get_num_threads()
        jobs = []
        for (sl, runtime), law in zip(self.groups, self.laws):
            args, counts = self._group_args(runtime, law)
            n_chunks = max(1, min(threads, (sl.stop - sl.start) // MIN_ROWS))
            jobs.append((n_chunks, sl.start, sl.stop, args, counts))
        for k0 in range(0, self.n_samples, BLOCK):
            k1 = min(k0 + BLOCK, self.n_samples)
            noise = sensors.noise_rows(k1 - k0) if sensors.noisy else no_noise
            sensed = (sensors.noisy, noise, bias is not None, bias_row)
            for n_chunks, lo, hi, args, _ in jobs:
                closed_loop.run_group(n_chunks, lo, hi, k0, k1, *args, *sensed, *plant_args)
            if tick is not None:
                for k in range(k0, k1):
                    tick(k)
        for (_, runtime), (*_, counts) in zip(self.groups, jobs):
            total = counts.sum(axis=0)
            runtime.rejected += int(total[closed_loop.COUNT_REJECTED])
            runtime.blind_commands += int(total[closed_loop.COUNT_BLIND])
            runtime.unsafe_outputs += int(total[closed_loop.COUNT_UNSAFE])
            resets = int(total[closed_loop.COUNT_RESETS])
            if resets:
                runtime.controller.weight_resets += resets   # type: ignore[attr-defined]
