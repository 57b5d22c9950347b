"""The evaluator of controller configurations on the batch engine: transmissibility curves
(eq. 20-23) over a frequency grid and both road phases, cached per configuration, and the
quality indices J (eq. 24-27) relative to the passive 0 A reference."""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from mr_halfcar_ros.offline.batch import PHASES, run_batch, sweep_scenarios
from mr_halfcar_ros.offline.evaluation import quality_index
from mr_halfcar_ros.offline.results import T_NAMES, TransmissibilityRow
from mr_halfcar_ros.params import ControllerParams, ModelParams


class Evaluator:
    """Runs controller configurations over plan.freqs x both phases and caches their
    transmissibility curves; many configurations go into one run_batch."""

    def __init__(self, mp: ModelParams, freqs: Sequence[float], dwell: float, eval_window: float,
                 progress: bool, log: Callable[[str], None]) -> None:
        self.mp, self.freqs = mp, np.asarray(freqs, dtype=float)
        self.dwell, self.eval_window = dwell, eval_window
        self.progress, self.log = progress, log
        self.cache: dict[ControllerParams, dict[str, dict[str, np.ndarray]]] = {}
        self.n_scenarios = 0
        self.reference: ControllerParams | None = None

    def run(self, configs: Sequence[ControllerParams], desc: str) -> None:
        new = [c for c in dict.fromkeys(configs) if c not in self.cache]
        if not new:
            return
        scenarios = sweep_scenarios(new, PHASES, self.freqs)
        self.log(f"{desc}: {len(new)} configurations x {len(PHASES)} phases x "
                 f"{self.freqs.size} frequencies = {len(scenarios)} scenarios of {self.dwell:g} s")
        t0 = time.perf_counter()
        res = run_batch(scenarios, self.mp, dwell=self.dwell, eval_window=self.eval_window,
                        progress=self.progress, desc=desc)
        self.log(f"  {time.perf_counter() - t0:.1f} s")
        self.n_scenarios += len(scenarios)
        shape = (len(new), len(PHASES), self.freqs.size)
        T = {n: res.T[n].reshape(shape) for n in T_NAMES}
        for i, c in enumerate(new):
            self.cache[c] = {p: {n: T[n][i, j].copy() for n in T_NAMES}
                             for j, p in enumerate(PHASES)}

    def T(self, cfg: ControllerParams, phase: str) -> dict[str, np.ndarray]:
        return self.cache[cfg][phase]

    def J(self, cfg: ControllerParams, phase: str, t_name: str) -> float:
        T0 = self.cache[self.reference][phase][t_name]
        return quality_index(self.freqs, self.cache[cfg][phase][t_name], T0)

    def j_pair(self, cfg: ControllerParams) -> dict[str, float]:
        """The paper's two velocity indices and their average."""
        j_vs, j_ws = self.J(cfg, "in", "T_vs"), self.J(cfg, "anti", "T_ws")
        return {"J_vs": j_vs, "J_ws": j_ws, "J_avg": 0.5 * (j_vs + j_ws)}

    def rows(self, labelled: Sequence[tuple[str, ControllerParams]]) -> list[TransmissibilityRow]:
        out = []
        for label, cfg in labelled:
            for p in PHASES:
                T = self.cache[cfg][p]
                for k, f in enumerate(self.freqs):
                    out.append(TransmissibilityRow(label, p, float(f),
                                                   *(float(T[n][k]) for n in T_NAMES)))
        return out
