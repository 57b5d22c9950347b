"""The tuning loop: ask a batch of trials, evaluate them all in ONE batch-engine run, tell them;
until the study holds the requested number of finished trials (so a rerun carries on where a
killed one stopped, and several workers on one storage share the count)."""
from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import optuna
from optuna.trial import TrialState

from mr_halfcar_ros.offline.tune.evaluate import BatchEvaluator
from mr_halfcar_ros.offline.tune.spec import TuneSpec
from mr_halfcar_ros.offline.tune.study import distributions

NOT_FINITE = "objective_not_finite"         # user attribute of a trial whose metrics diverged


@dataclass
class LoopStats:
    trials: int = 0              # trials this process evaluated
    batches: int = 0
    scenarios: int = 0
    wall: float = 0.0            # s, the whole loop (ask, evaluate, tell)
    evaluate: float = 0.0        # s, of which in the batch engine

    @property
    def trials_per_s(self) -> float:
        return self.trials / self.wall if self.wall > 0 else math.nan


def objective_value(spec: TuneSpec, metrics: Mapping[str, float]) -> float:
    """The weighted sum the study minimises."""
    return float(sum(w * metrics[name] for name, w in spec.objective.items()))


def finished(study: optuna.Study) -> int:
    """Trials that count towards the target: complete ones, and those that failed because
    their metrics were not finite (an interrupted batch's trials do not count)."""
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL))
    return sum(1 for t in trials if t.state == TrialState.COMPLETE or NOT_FINITE in t.user_attrs)


def _tell(study: optuna.Study, spec: TuneSpec, trial: optuna.Trial,
          metrics: Mapping[str, float]) -> None:
    for name, value in metrics.items():
        trial.set_user_attr(name, value)
    value = objective_value(spec, metrics)
    if not math.isfinite(value) or not all(math.isfinite(metrics[c]) for c in spec.constraints):
        trial.set_user_attr(NOT_FINITE, True)
        study.tell(trial, state=TrialState.FAIL)
        return
    for name, limit in spec.constraints.items():      # feasible: metric - limit <= 0
        trial.set_constraint(name, metrics[name] - limit)
    with warnings.catch_warnings():     # CMA-ES's, once per trial: the command says it once
        warnings.filterwarnings("ignore", "Constraints have been set", UserWarning)
        study.tell(trial, value)


def run_trials(study: optuna.Study, spec: TuneSpec, evaluator: BatchEvaluator,
               progress: bool = True) -> LoopStats:
    """Evaluate batches of spec.batch trials until `finished(study)` reaches spec.trials. An
    exception (Ctrl-C) while a batch runs tells that batch's trials as FAIL, then goes on up."""
    stats = LoopStats()
    dists = distributions(spec)
    done = finished(study)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=spec.trials, initial=min(done, spec.trials), unit="trial",
                   desc=study.study_name, leave=False)
    t0 = time.perf_counter()
    try:
        while done < spec.trials:
            trials = [study.ask(dists) for _ in range(min(spec.batch, spec.trials - done))]
            try:
                t1 = time.perf_counter()
                configs = [spec.base.replace(**t.params) for t in trials]
                results = evaluator.evaluate(configs)
                stats.evaluate += time.perf_counter() - t1
                for trial, metrics in zip(trials, results):
                    _tell(study, spec, trial, metrics)
            except BaseException:
                for trial in trials:
                    study.tell(trial, state=TrialState.FAIL, skip_if_finished=True)
                raise
            stats.trials += len(trials)
            stats.batches += 1
            new_done = finished(study)          # other workers' trials count too
            if bar is not None:
                bar.update(max(min(new_done, spec.trials) - bar.n, 0))
            done = new_done
    finally:
        stats.wall = time.perf_counter() - t0
        stats.scenarios = evaluator.n_scenarios
        if bar is not None:
            bar.close()
    return stats
