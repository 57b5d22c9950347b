"""What a tuning run leaves in --out: the best parameters as a ROS --params-file for the
controller node (best_params.yaml, the form of msg_configs/params_*.yaml) and summary.md."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.trial import FrozenTrial, TrialState

from mr_halfcar_ros.offline.results import _atomic_write_text
from mr_halfcar_ros.offline.tune.loop import LoopStats
from mr_halfcar_ros.offline.tune.spec import TuneSpec


def best_trial(study: optuna.Study) -> FrozenTrial | None:
    """The best complete trial that meets every constraint (Optuna's choice), or None."""
    try:
        return study.best_trial
    except ValueError:
        return None


def node_parameters(spec: TuneSpec, trial: FrozenTrial) -> dict[str, Any]:
    """The controller node's parameters: the file's fixed ones, then the trial's."""
    return {**spec.fixed, **trial.params}


def write_params_file(path: Path, study: optuna.Study, spec: TuneSpec,
                      trial: FrozenTrial) -> Path:
    head = (f"# mr-halfcar-tune: the best trial (#{trial.number}, objective "
            f"{trial.value:.6g}) of study {study.study_name!r}.\n"
            f"# mr-halfcar-controller --ros-args --params-file {path.name}\n")
    # keyed `/**` like the shipped parameter files: it applies under any namespace and name
    body = yaml.safe_dump({"/**": {"ros__parameters": node_parameters(spec, trial)}},
                          sort_keys=False)
    return _atomic_write_text(path, head + body)


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.5g}" if math.isfinite(x) else str(x)
    return str(x)


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows])


def _feasible(t: FrozenTrial) -> bool:
    return all(v <= 0.0 for v in t.constraints.values())


def summary_text(study: optuna.Study, spec: TuneSpec, stats: LoopStats | None,
                 importances: Mapping[str, float], figures: Sequence[Path],
                 storage_url: str, top: int = 10) -> str:
    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    best = best_trial(study)
    names = [d.name for d in spec.space]
    metrics = list(spec.objective) + [m for m in spec.constraints if m not in spec.objective]
    obj = " + ".join(f"{w:g} {m}" for m, w in spec.objective.items())
    lines = [f"# Tuning study `{study.study_name}`", "",
             f"- controller: `{spec.base.algorithm}`, fixed {spec.fixed or '{}'}",
             f"- objective: minimise {obj}"
             + (", subject to " + ", ".join(f"{m} <= {v:g}" for m, v in spec.constraints.items())
                if spec.constraints else ""),
             f"- sweep: {len(spec.sweep.freqs)} frequencies {spec.sweep.freqs[0]:g}.."
             f"{spec.sweep.freqs[-1]:g} Hz x phases {', '.join(spec.sweep.phases)}, "
             f"{spec.sweep.dwell:g} s each (evaluated over the last {spec.sweep.eval_window:g} s)",
             f"- sampler: {spec.sampler}, batches of {spec.batch} trials; storage `{storage_url}`",
             f"- trials: {len(complete)} complete, {len(trials) - len(complete)} other "
             f"(failed, interrupted or running)", ""]
    lines += ["## Search space", ""]
    lines += _table(["parameter", "type", "low", "high", "log", "importance"],
                    [(d.name, d.type.__name__, d.low, d.high, d.log,
                      importances.get(d.name, math.nan)) for d in spec.space])
    lines += ["", "## Best trial", ""]
    if best is None:
        lines += ["No complete trial meets the constraints."]
    else:
        lines += [f"Trial #{best.number}: objective **{best.value:.6g}**", ""]
        lines += _table(["parameter", "value"], [(n, best.params[n]) for n in names])
        lines += [""]
        lines += _table(["metric", "value"], [(m, best.user_attrs.get(m, math.nan))
                                              for m in sorted(best.user_attrs)
                                              if isinstance(best.user_attrs[m], float)])
    ranked = sorted(complete, key=lambda t: (not _feasible(t), t.value))[:top]
    lines += ["", f"## The {len(ranked)} best trials", ""]
    lines += _table(["#", "objective", *names, *metrics, "feasible"],
                    [(t.number, t.value, *(t.params[n] for n in names),
                      *(t.user_attrs.get(m, math.nan) for m in metrics), _feasible(t))
                     for t in ranked])
    if stats is not None and stats.trials:
        lines += ["", "## This run", "",
                  f"{stats.trials} trials in {stats.batches} batches, {stats.scenarios} "
                  f"scenarios, {stats.wall:.1f} s ({stats.evaluate:.1f} s in the batch engine): "
                  f"**{stats.trials_per_s:.3g} trials/s**"]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    return "\n".join(lines) + "\n"


def write_summary(path: Path, text: str) -> Path:
    return _atomic_write_text(path, text)
