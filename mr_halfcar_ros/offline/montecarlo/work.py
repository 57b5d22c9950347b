"""The unit of work: one uncertain vehicle's sweep (controllers x phases x frequencies, the
passive 0 A reference included) as ONE `run_batch`, reduced to its quality indices J; and a
chunk, a list of samples run one after the other. This is what a Dask task runs, and what the
plain in-process run runs: a sample's numbers depend on the sample alone (its ModelParams, its
noise stream = its index), never on its chunk, its worker or the number of workers.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.offline.montecarlo.sampling import Sample
from mr_halfcar_ros.offline.results import (
    J_NAMES,
    REFERENCE_LABEL,
    T_NAMES,
    TransmissibilityRow,
    compute_indices,
    controller_label,
)
from mr_halfcar_ros.params import ControllerParams


@dataclass(frozen=True)
class Plan:
    """What every sample runs: (label, controller) pairs with the reference first, and the
    excitation; `reported` are the labels the outputs show (the reference only if asked for).
    Small and picklable: it travels with each chunk."""
    controllers: tuple[tuple[str, ControllerParams], ...]
    reported: tuple[str, ...]
    phases: tuple[str, ...]
    freqs: tuple[float, ...]
    dwell: float
    eval_window: float

    @property
    def scenarios_per_sample(self) -> int:
        return len(self.controllers) * len(self.phases) * len(self.freqs)


@dataclass(frozen=True)
class SampleResult:
    """One sample's J (eq. 24-27) per (controller label, phase): {(label, phase): (J_vs, J_ws,
    J_as, J_es)}, and the current commands the plant clipped."""
    index: int
    J: dict[tuple[str, str], tuple[float, ...]]
    clipped: int


def make_plan(algorithms: Sequence[str], base: ControllerParams, phases: Sequence[str],
              freqs: Sequence[float], dwell: float, eval_window: float) -> Plan:
    """The passive 0 A reference first, then each algorithm once (passive at 0 A is the
    reference itself)."""
    configs = {REFERENCE_LABEL: base.replace(algorithm="passive", passive_current=0.0)}
    reported = []
    for a in algorithms:
        cp = base.replace(algorithm=a)
        label = controller_label(cp.algorithm, cp.passive_current)
        configs.setdefault(label, cp)
        reported.append(label)
    return Plan(tuple(configs.items()), tuple(dict.fromkeys(reported)), tuple(phases),
                tuple(freqs), dwell, eval_window)


def run_sample(sample: Sample, plan: Plan) -> SampleResult:
    """One vehicle's sweep as one batch; every scenario reads the sample's noise stream."""
    labels, scenarios = [], []
    for label, cp in plan.controllers:
        for phase in plan.phases:
            for f in plan.freqs:
                labels.append(label)
                scenarios.append(Scenario(cp, phase, float(f), seed=sample.index))
    result = run_batch(scenarios, sample.mp, dwell=plan.dwell, eval_window=plan.eval_window)
    table = [TransmissibilityRow(label, s.phase, s.frequency_hz,
                                 *(float(result.T[n][j]) for n in T_NAMES))
             for j, (label, s) in enumerate(zip(labels, scenarios))]
    rows = compute_indices(table, reference=REFERENCE_LABEL)
    return SampleResult(sample.index, {(r.controller, r.phase): tuple(r.J(n) for n in J_NAMES)
                                       for r in rows}, int(result.clipped.sum()))


def run_chunk(samples: Sequence[Sample], plan: Plan) -> list[SampleResult]:
    """A Dask task: its samples one after the other, numba on the calling thread alone (a
    worker per core, each single-threaded, so that workers do not oversubscribe the cores)."""
    import numba
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return [run_sample(s, plan) for s in samples]
    finally:
        numba.set_num_threads(before)
