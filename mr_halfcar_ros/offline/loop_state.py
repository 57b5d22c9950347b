"""What run_batch's compiled sample loops share (offline/compiled_loop.py, offline/pipeline.py):
the records they keep and the plant state they advance in place, as compiled code takes them."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.signals import GroundTruth


class LoopState:
    """`plant`: the batch's PlantSimulator (its state, held currents and clip counts are copied:
    the loop advances its own); `record`, `signals`: truth fields (GroundTruth order) traced
    and summed over the evaluation window, from sample `k_eval` of `n_samples`. Afterwards
    `sums` (N, len(signals)), `traces` (len(record), n_samples, N) and `clipped` (N,) hold the
    run's records; `commands` (N, 2) are the latest currents the controllers asked for."""

    def __init__(self, plant: PlantSimulator, n_samples: int, k_eval: int,
                 record: Sequence[str], signals: Sequence[str]) -> None:
        if n_samples < 1:          # (sample 0 is recorded before the loop, unchecked)
            raise ValueError(f"a sample loop needs at least one sample, not {n_samples}")
        self.plant = plant
        self.n, self.n_samples, self.k_eval = plant.n, n_samples, k_eval
        names = GroundTruth.names()
        self.sig = np.array([names.index(s) for s in signals], dtype=np.int64)
        self.rec = np.array([names.index(s) for s in record], dtype=np.int64)
        self.sums = np.zeros((self.n, self.sig.size))
        self.traces = np.empty((self.rec.size, n_samples if self.rec.size else 1, self.n))
        self.x = plant.x.copy()
        self.held = plant.currents.copy()
        self.clipped = plant.clipped.copy()
        self.commands = np.zeros((self.n, 2))
        bw = plant.params.bouc_wen               # eq. 5's polynomials, as HalfCarModel holds them
        self.polys = np.array([bw.alpha_poly, bw.c_poly], dtype=float)
