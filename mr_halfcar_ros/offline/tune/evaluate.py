"""Many controller configurations' metrics from ONE call of the batch engine: every
configuration's sweep (phases x frequencies), and the passive 0 A reference the first time, go
into a single `run_batch`, which groups the scenarios per configuration itself."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mr_halfcar_ros.offline.batch import run_batch, sweep_scenarios
from mr_halfcar_ros.offline.results import T_NAMES
from mr_halfcar_ros.offline.tune.metrics import STROKE_FIELDS, config_metrics
from mr_halfcar_ros.offline.tune.spec import Sweep
from mr_halfcar_ros.params import ControllerParams, ModelParams


class BatchEvaluator:
    """Metrics (offline/tune/metrics.py) of controller configurations over one sweep.
    `strokes`: record the damper strokes (memory n_samples x scenarios) for the working-space
    metrics. `n_scenarios` counts the scenarios simulated so far."""

    def __init__(self, mp: ModelParams, sweep: Sweep, reference: ControllerParams,
                 strokes: bool = False, progress: bool = False) -> None:
        self.mp, self.sweep, self.reference = mp, sweep, reference
        self.strokes, self.progress = strokes, progress
        self.freqs = np.asarray(sweep.freqs, dtype=float)
        self._T_ref: dict[str, np.ndarray] | None = None
        self.n_scenarios = 0

    def evaluate(self, configs: Sequence[ControllerParams]) -> list[dict[str, float]]:
        """The metrics of each configuration, in order (equal configurations run once)."""
        unique = list(dict.fromkeys(configs))
        run = unique if self._T_ref is not None else [*unique, self.reference]
        scenarios = sweep_scenarios(run, self.sweep.phases, self.freqs)
        res = run_batch(scenarios, self.mp, dwell=self.sweep.dwell,
                        eval_window=self.sweep.eval_window,
                        record=STROKE_FIELDS if self.strokes else (), progress=self.progress,
                        desc=f"{len(unique)} trials")
        self.n_scenarios += len(scenarios)
        shape = (len(run), len(self.sweep.phases), self.freqs.size)
        T = {n: res.T[n].reshape(shape) for n in T_NAMES}
        clipped = res.clipped.reshape(shape)
        if self._T_ref is None:
            self._T_ref = {n: T[n][-1] for n in T_NAMES}
        per = len(self.sweep.phases) * self.freqs.size
        strokes = (np.stack([res.traces[f] for f in STROKE_FIELDS], axis=-1)
                   if self.strokes else None)
        by_config = {}
        for i, cp in enumerate(unique):
            by_config[cp] = config_metrics(
                self.freqs, self.sweep.phases, {n: T[n][i] for n in T_NAMES}, self._T_ref,
                clipped[i], None if strokes is None else strokes[:, i * per:(i + 1) * per],
                cp.damper_travel)
        return [by_config[cp] for cp in configs]
