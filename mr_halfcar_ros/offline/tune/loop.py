"""The tuning loop: ask a batch of trials, evaluate them all in ONE batch-engine run, tell them;
until the study holds the requested number of finished trials (so a rerun carries on where a
killed one stopped, and several workers on one storage share the count).

While a batch runs, a thread records the heartbeat of each of its trials every
spec.heartbeat s (Optuna's RDBStorage.record_heartbeat). Trials that a killed process left
RUNNING stop beating: before each batch `optuna.storages.fail_stale_trials` fails those older
than spec.grace s, and the storage's retry callback queues their parameters again
(offline/tune/study.py). A rerun first waits, at most grace + 2 heartbeats, for the trials it
finds RUNNING to finish or go stale, so that the trials of a killed run are retried in it."""
from __future__ import annotations

import math
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import optuna
from optuna.exceptions import UpdateFinishedTrialError
from optuna.storages import fail_stale_trials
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


def _fail_stale(study: optuna.Study) -> None:
    with warnings.catch_warnings():     # experimental in Optuna
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        fail_stale_trials(study)


def _running(study: optuna.Study) -> set[int]:
    return {t.number for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))}


def reclaim(study: optuna.Study, spec: TuneSpec, say: bool = False) -> list[int]:
    """Wait until none of the trials RUNNING now is: each either finishes (its process is alive
    and tells it) or goes stale and is failed and queued again; at most spec.grace + 2
    heartbeats. Optuna never fails a RUNNING trial without a heartbeat: one whose process was
    killed between asking it and its first heartbeat (a batch asks several) would stay RUNNING
    for ever. So each RUNNING trial gets one heartbeat here: a live process beats on (nothing
    changes), a dead one's trial goes stale after `grace` like the others. Returns the numbers
    of the trials failed as stale."""
    waiting = _running(study)
    if waiting and _beats(study):
        for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            study._storage.record_heartbeat(t._trial_id)  # type: ignore[attr-defined]
    if waiting and say:
        print(f"study {study.study_name!r}: trial(s) {', '.join(map(str, sorted(waiting)))} "
              f"RUNNING: waiting up to {spec.grace + 2 * spec.heartbeat} s for them to finish "
              f"or go stale (no heartbeat for {spec.grace} s)", file=sys.stderr)
    deadline = time.monotonic() + spec.grace + 2 * spec.heartbeat
    while True:
        _fail_stale(study)
        if not waiting & _running(study) or time.monotonic() > deadline:
            break
        time.sleep(min(1.0, spec.heartbeat / 2))
    return sorted(t.number for t in study.get_trials(deepcopy=False, states=(TrialState.FAIL,))
                  if t.number in waiting)


def _ask(study: optuna.Study, dists: Mapping[str, Any]) -> optuna.Trial:
    """A trial with its first heartbeat recorded at once: a RUNNING trial without one (its
    process killed in the moment in between) would never go stale."""
    trial = study.ask(dict(dists))
    if _beats(study):
        study._storage.record_heartbeat(trial._trial_id)  # type: ignore[attr-defined]
    return trial


def _beats(study: optuna.Study) -> bool:
    """Whether the study's storage (an RDBStorage, wrapped in Optuna's cache) has heartbeats."""
    interval = getattr(study._storage, "get_heartbeat_interval", None)
    return interval is not None and interval() is not None


@contextmanager
def heartbeats(study: optuna.Study, trials: Sequence[optuna.Trial],
               interval: float) -> Iterator[None]:
    """Record the heartbeat of every trial of `trials` now and every `interval` s, on a thread,
    until the block ends (the batch engine is a Python loop: the thread gets the GIL)."""
    storage: Any = study._storage
    if not _beats(study):
        yield
        return
    ids = [t._trial_id for t in trials]
    stop = threading.Event()

    def beat() -> None:
        while True:
            for trial_id in ids:
                storage.record_heartbeat(trial_id)
            if stop.wait(interval):
                return

    thread = threading.Thread(target=beat, name="tune-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def _tell(study: optuna.Study, spec: TuneSpec, trial: optuna.Trial,
          metrics: Mapping[str, float]) -> None:
    """Tell one trial its metrics; a trial already finished (failed as stale by another worker
    that lost its heartbeats: its parameters are queued again) is left alone."""
    try:
        _tell_values(study, spec, trial, metrics)
    except UpdateFinishedTrialError:
        pass


def _tell_values(study: optuna.Study, spec: TuneSpec, trial: optuna.Trial,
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
    reclaim(study, spec, say=progress)
    done = finished(study)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=spec.trials, initial=min(done, spec.trials), unit="trial",
                   desc=study.study_name, leave=False)
    t0 = time.perf_counter()
    try:
        while done < spec.trials:
            _fail_stale(study)
            with warnings.catch_warnings():  # that the heartbeat is meant for Study.optimize:
                warnings.filterwarnings("ignore", "Heartbeat of storage", UserWarning)
                trials = [_ask(study, dists)  # this loop beats itself (heartbeats() below)
                          for _ in range(min(spec.batch, spec.trials - done))]
            try:
                t1 = time.perf_counter()
                configs = [spec.base.replace(**t.params) for t in trials]
                with heartbeats(study, trials, spec.heartbeat):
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
