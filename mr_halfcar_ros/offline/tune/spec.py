"""A tuning file (YAML, e.g. msg_configs/tune_skyhook.yaml), read and checked whole before
anything is run or written:

    controller: {algorithm: skyhook, ideal_sensing: true}   # fixed: the base of every trial
    model: {}                          # model overrides (msg_configs/model.yaml names)
    space: {g_f: {low: 0, high: 8000}, g_r: {low: 0, high: 8000, log: false}}
    objective: {J_avg: 1.0}            # minimise sum weight * metric (offline/tune/metrics.py)
    constraints: {stroke_peak: 0.05}   # metric <= limit
    sweep: {freqs: "1.0:10.0:0.1", phases: [in, anti], dwell: 8.0, eval_window: 4.0}
    study: {sampler: tpe, seed: 0, trials: 48, batch: 8, heartbeat: 5, grace: 30}

`heartbeat` (s) is how often a running trial's process records that it is alive in the
storage, `grace` (s) how long after its last heartbeat a RUNNING trial counts as left by a
killed process: it is then failed and its parameters retried (offline/tune/loop.py). Neither is
part of the study's fingerprint.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from mr_halfcar_ros.offline.cli import UsageError, parse_freqs
from mr_halfcar_ros.offline.evaluation import PHASES
from mr_halfcar_ros.offline.tune.metrics import metric_names
from mr_halfcar_ros.offline.tune.space import Dimension, parse_space
from mr_halfcar_ros.params import (
    ControllerParams,
    ModelParams,
    ParameterError,
    load_controller_params,
    load_model_params,
    read_yaml_file,
)

SAMPLERS = ("tpe", "cmaes", "random")
SECTIONS = ("controller", "model", "space", "objective", "constraints", "sweep", "study")


@dataclass(frozen=True)
class Sweep:
    freqs: tuple[float, ...]
    phases: tuple[str, ...]
    dwell: float
    eval_window: float


@dataclass(frozen=True)
class TuneSpec:
    fixed: dict[str, Any]                  # the file's controller: section
    model_overrides: dict[str, Any]
    base: ControllerParams
    mp: ModelParams
    space: tuple[Dimension, ...]
    objective: dict[str, float]            # metric -> weight
    constraints: dict[str, float]          # metric -> upper limit
    sweep: Sweep
    sampler: str
    seed: int | None
    trials: int
    batch: int
    heartbeat: int = 5                     # s between a running trial's heartbeats
    grace: int = 30                        # s without one before a RUNNING trial is stale

    def fingerprint(self) -> str:
        """What defines the study's objective (not how it is searched): a study made with one
        fingerprint refuses to be continued with another."""
        return json.dumps({"controller": self.fixed, "model": self.model_overrides,
                           "space": {d.name: d.as_dict() for d in self.space},
                           "objective": self.objective, "constraints": self.constraints,
                           "sweep": asdict(self.sweep)}, sort_keys=True)

    def with_study(self, **changes: Any) -> TuneSpec:
        """A copy with study settings from the command line (None: keep the file's)."""
        spec = replace(self, **{k: v for k, v in changes.items() if v is not None})
        _check_study(spec.sampler, spec.seed, spec.trials, spec.batch, len(spec.space))
        return spec


def _mapping(data: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key) or {}
    if not isinstance(value, Mapping):
        raise ParameterError(f"{key}: expected a mapping")
    return dict(value)


def _finite(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{where} = {value!r}: must be a finite number")
    return float(value)


def _count(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise UsageError(f"{where} = {value!r}: must be an integer > 0")
    return value


def _check_study(sampler: str, seed: Any, trials: Any, batch: Any, n_dims: int) -> None:
    if sampler not in SAMPLERS:
        raise UsageError(f"sampler {sampler!r}: choose from {', '.join(SAMPLERS)}")
    if sampler == "cmaes" and n_dims < 2:
        raise UsageError("sampler cmaes needs at least 2 tuned parameters (Optuna's CMA-ES "
                         "samples a single one at random); use tpe")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise UsageError(f"seed = {seed!r}: must be an integer")
    _count("trials", trials)
    _count("batch", batch)


def _metrics_section(data: Mapping[str, Any], key: str, known: tuple[str, ...],
                     what: str) -> dict[str, float]:
    section = _mapping(data, key)
    unknown = sorted(set(section) - set(known))
    if unknown:
        raise ParameterError(f"{key}: unknown metric(s) {', '.join(unknown)} for this sweep; "
                             f"known: {', '.join(known)}")
    return {str(k): _finite(f"{key}.{k} ({what})", v) for k, v in section.items()}


def _sweep(section: Mapping[str, Any], dt: float) -> Sweep:
    unknown = sorted(set(section) - {"freqs", "phases", "dwell", "eval_window"})
    if unknown:
        raise ParameterError(f"sweep: unknown key(s) {', '.join(unknown)}")
    raw = section.get("freqs", "1.0:10.0:0.1")
    if isinstance(raw, str):
        freqs = parse_freqs(raw)
    elif isinstance(raw, list) and raw:
        freqs = [_finite("sweep.freqs", f) for f in raw]
    else:
        raise ParameterError("sweep.freqs: expected START:STOP:STEP or a list of frequencies")
    if not any(1.0 - 1e-9 <= f <= 10.0 + 1e-9 for f in freqs) or min(freqs) <= 0.0:
        raise ParameterError("sweep.freqs: need frequencies > 0 with one inside 1-10 Hz, the "
                             "range of J")
    phases = section.get("phases", list(PHASES))
    if not isinstance(phases, list) or not phases or any(p not in PHASES for p in phases):
        raise ParameterError(f"sweep.phases = {phases!r}: a list from {', '.join(PHASES)}")
    dwell = _finite("sweep.dwell", section.get("dwell", 8.0))
    window = _finite("sweep.eval_window", section.get("eval_window", 4.0))
    if not dt <= window <= dwell:
        raise ParameterError(f"sweep: need one plant period ({dt:g} s) <= eval_window "
                             f"{window:g} <= dwell {dwell:g}")
    return Sweep(tuple(sorted(set(freqs))), tuple(dict.fromkeys(phases)), dwell, window)


def spec_from_mapping(data: Any) -> TuneSpec:
    """Check a tuning file's content (see the module docstring); ParameterError/UsageError."""
    if not isinstance(data, Mapping):
        raise ParameterError("tuning file: expected a mapping at the top level")
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ParameterError(f"tuning file: unknown section(s) {', '.join(unknown)}; "
                             f"known: {', '.join(SECTIONS)}")
    fixed, model = _mapping(data, "controller"), _mapping(data, "model")
    base = load_controller_params(overrides=fixed)
    mp = load_model_params(overrides=model)
    space = parse_space(base, data.get("space"))
    overlap = sorted(set(fixed) & {d.name for d in space})
    if overlap:
        raise ParameterError(f"{', '.join(overlap)}: both fixed (controller:) and tuned (space:)")
    sweep = _sweep(_mapping(data, "sweep"), mp.timing.dt)
    known = metric_names(sweep.phases)
    objective = _metrics_section(data, "objective", known, "weight")
    if not objective:
        raise ParameterError("objective: name at least one metric with its weight, e.g. "
                             "{J_avg: 1.0}")
    constraints = _metrics_section(data, "constraints", known, "upper limit")
    study = _mapping(data, "study")
    unknown = sorted(set(study) - {"sampler", "seed", "trials", "batch", "heartbeat", "grace"})
    if unknown:
        raise ParameterError(f"study: unknown key(s) {', '.join(unknown)}")
    heartbeat = _count("study.heartbeat", study.get("heartbeat", 5))
    grace = _count("study.grace", study.get("grace", 6 * heartbeat))
    if grace <= heartbeat:
        raise UsageError(f"study.grace = {grace}: must be longer than study.heartbeat = "
                         f"{heartbeat} s, or live trials would count as stale")
    spec = TuneSpec(fixed, model, base, mp, space, objective, constraints, sweep,
                    str(study.get("sampler", "tpe")), study.get("seed", 0),
                    study.get("trials", 48), study.get("batch", 8), heartbeat, grace)
    _check_study(spec.sampler, spec.seed, spec.trials, spec.batch, len(space))
    return spec


def load_spec(path: str | Path) -> TuneSpec:
    path = Path(path)
    try:
        data = read_yaml_file(path, "tuning file")
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    try:
        return spec_from_mapping(data)
    except (ParameterError, UsageError) as exc:
        raise UsageError(f"{path}: {exc}") from None
