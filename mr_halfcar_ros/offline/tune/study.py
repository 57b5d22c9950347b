"""The Optuna side: the storage (any database URL Optuna accepts; an SQLite file by default),
the study (created, or loaded to carry on), and the sampler.

The storage has Optuna's heartbeat on: a running trial's process records a heartbeat every
`heartbeat` s (offline/tune/loop.py), and a RUNNING trial whose last heartbeat is older than
`grace` s was left by a killed process: `optuna.storages.fail_stale_trials` marks it FAIL and
Optuna's RetryHeartbeatStaleTrialCallback queues its parameters again as a WAITING trial, which
the next `study.ask` hands out (up to MAX_RETRY times per original trial)."""
from __future__ import annotations

import math
import warnings
from typing import Any

import optuna
from optuna.distributions import BaseDistribution, FloatDistribution, IntDistribution
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

from mr_halfcar_ros.offline.cli import CommandError
from mr_halfcar_ros.offline.tune.spec import TuneSpec

SPEC_ATTR = "mr_halfcar_tune_spec"          # study user attribute: TuneSpec.fingerprint()
MAX_RETRY = 2            # a trial whose process was killed is retried at most this often


def _first_line(exc: BaseException) -> str:
    orig = getattr(exc, "orig", None) or exc          # sqlalchemy wraps the driver's error
    text = " ".join(str(orig).split())
    return text[:200] or type(orig).__name__


def open_storage(url: str, heartbeat: int = 5, grace: int = 30) -> RDBStorage:
    """Connect to `url` (creating Optuna's tables in a new database), or a CommandError; with
    heartbeats every `heartbeat` s and stale trials after `grace` s (see the module text)."""
    import sqlalchemy.exc
    try:
        with warnings.catch_warnings():     # the heartbeat is experimental in Optuna
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return RDBStorage(url, heartbeat_interval=heartbeat, grace_period=grace,
                              heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(
                                  max_retry=MAX_RETRY))
    except ModuleNotFoundError as exc:
        raise CommandError(f"--storage {url}: the database driver {exc.name!r} is not "
                           f"installed (docs/tuning.md, several machines)") from None
    except (sqlalchemy.exc.SQLAlchemyError, ValueError, ImportError, OSError) as exc:
        raise CommandError(f"--storage {url}: cannot open the database: "
                           f"{_first_line(exc)}") from None


def distributions(spec: TuneSpec) -> dict[str, BaseDistribution]:
    out: dict[str, BaseDistribution] = {}
    for d in spec.space:
        if d.type is int:
            out[d.name] = IntDistribution(int(d.low), int(d.high), log=d.log)
        else:
            out[d.name] = FloatDistribution(d.low, d.high, log=d.log)
    return out


def make_sampler(spec: TuneSpec, seed: int | None) -> optuna.samplers.BaseSampler:
    """TPE (multivariate, with the constant liar so that one batch's trials spread out),
    CMA-ES (a generation per batch when the batch is at least CMA-ES's default population,
    4 + 3 ln(dimensions): smaller ones make its weights degenerate) or random."""
    if spec.sampler == "cmaes":
        popsize = max(spec.batch, 4 + math.floor(3 * math.log(len(spec.space))))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.CmaEsSampler(seed=seed, popsize=popsize,
                                                warn_independent_sampling=False)
    if spec.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)


def open_study(storage: RDBStorage, name: str, spec: TuneSpec) -> optuna.Study:
    """Load study `name` if it exists (its objective must be `spec`'s: else a CommandError and
    nothing written), else create it. The sampler's seed is spec.seed plus the number of trials
    already there, so that a resumed study does not repeat its first proposals."""
    fingerprint = spec.fingerprint()
    exists = name in optuna.study.get_all_study_names(storage)
    if exists:
        study = optuna.load_study(study_name=name, storage=storage)
        stored = study.user_attrs.get(SPEC_ATTR)
        if stored is not None and stored != fingerprint:
            raise CommandError(f"study {name!r} in {storage.url} was made with another "
                               f"controller, space, objective, constraints or sweep; tune that "
                               f"file into a new study (--study-name) or a new --storage")
        if study.direction != optuna.study.StudyDirection.MINIMIZE:
            raise CommandError(f"study {name!r} in {storage.url} is not a minimisation")
    else:
        study = optuna.create_study(storage=storage, study_name=name, direction="minimize",
                                    load_if_exists=True)
        stored = study.user_attrs.get(SPEC_ATTR)
    if stored is None:
        study.set_user_attr(SPEC_ATTR, fingerprint)
    n_before = len(study.get_trials(deepcopy=False))
    seed: Any = None if spec.seed is None else spec.seed + n_before
    study.sampler = make_sampler(spec, seed)
    return study
