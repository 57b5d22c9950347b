"""`mr-halfcar-tune`: tune a controller's parameters with Optuna on the batch engine.

    mr-halfcar-tune [SPEC.yaml] --out DIR [--storage URL] [--study-name NAME] [--trials N]
                    [--batch K] [--sampler tpe|cmaes|random] [--seed S] [--quiet]

SPEC.yaml (default msg_configs/tune_skyhook.yaml, see offline/tune/spec.py) names the
controller, the search space, the objective and constraints, and the sweep. The study lives in
--storage (default sqlite:///DIR/study.db): rerun the same command to carry on a killed run;
point several machines at one database to share a study. --trials N is the number of finished
trials the study should hold. Writes DIR/best_params.yaml (a ROS --params-file for the
controller node), DIR/history.png, DIR/importances.png and DIR/summary.md.

Every input is checked before anything is written: a bad file, parameter, range, count or
database is one `error:` line and exit status 2, and an existing study is left untouched."""
from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from mr_halfcar_ros.config import config_path
from mr_halfcar_ros.offline.cli import CliParser, CommandError, UsageError, run_command
from mr_halfcar_ros.offline.results import out_dir_problem
from mr_halfcar_ros.params import ParameterError

if TYPE_CHECKING:
    import optuna

    from mr_halfcar_ros.offline.tune.spec import TuneSpec

PROG = "mr-halfcar-tune"
DEFAULT_SPEC = "tune_skyhook.yaml"


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(prog=PROG, description="Tune a controller's parameters with Optuna against "
                  "the paper's indices J and other sweep metrics, many trials per batch-engine "
                  "run; the study is resumable and can be shared by several machines.")
    p.add_argument("spec", nargs="?", metavar="SPEC.yaml",
                   help=f"tuning file (default: msg_configs/{DEFAULT_SPEC})")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory (created): best_params.yaml, history.png, "
                        "importances.png, summary.md, and study.db unless --storage")
    p.add_argument("--storage", metavar="URL",
                   help="database URL Optuna accepts, e.g. sqlite:///study.db or "
                        "postgresql://user:pw@host/db (default: sqlite:///DIR/study.db)")
    p.add_argument("--study-name", metavar="NAME", help="default: the tuning file's name")
    p.add_argument("--trials", type=int, metavar="N",
                   help="finished trials the study should hold (default: the file's)")
    p.add_argument("--batch", type=int, metavar="K",
                   help="trials per batch-engine run (default: the file's)")
    p.add_argument("--sampler", metavar="NAME", help="tpe, cmaes or random (default: the file's)")
    p.add_argument("--seed", type=int, metavar="S", help="sampler seed (default: the file's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _sigterm(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt       # like Ctrl-C: the running batch's trials are told FAIL


def main(argv: Sequence[str] | None = None) -> int:
    previous = signal.signal(signal.SIGTERM, _sigterm)
    try:
        return run_command(PROG, lambda: _tune(argv), (ParameterError,))
    finally:
        signal.signal(signal.SIGTERM, previous)


def _tune(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    from mr_halfcar_ros.offline.tune.spec import load_spec
    spec_path = Path(args.spec) if args.spec else config_path(DEFAULT_SPEC)
    spec = load_spec(spec_path).with_study(trials=args.trials, batch=args.batch,
                                           sampler=args.sampler, seed=args.seed)
    out = Path(args.out)
    if problem := out_dir_problem(out):
        raise UsageError(problem)
    name = args.study_name or spec_path.stem
    if not name.strip():
        raise UsageError("--study-name: empty")

    import optuna

    from mr_halfcar_ros.offline.tune.study import open_storage, open_study
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if args.storage is None:
        _mkdir(out)
        url = f"sqlite:///{(out / 'study.db').resolve()}"
    else:
        url = args.storage
    storage = open_storage(url, spec.heartbeat, spec.grace)
    study = open_study(storage, name, spec)
    _mkdir(out)
    return _run(study, spec, out, url, quiet=args.quiet)


def _mkdir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandError(f"--out {out}: {exc.strerror or exc}") from None


def _run(study: optuna.Study, spec: TuneSpec, out: Path, url: str, quiet: bool) -> int:
    from mr_halfcar_ros.offline.tune.evaluate import BatchEvaluator
    from mr_halfcar_ros.offline.tune.figures import importances, plot_history, plot_importances
    from mr_halfcar_ros.offline.tune.loop import finished, run_trials
    from mr_halfcar_ros.offline.tune.metrics import needs_strokes
    from mr_halfcar_ros.offline.tune.report import (
        best_trial,
        summary_text,
        write_params_file,
        write_summary,
    )

    reference = spec.base.replace(algorithm="passive", passive_current=0.0, ideal_sensing=True)
    evaluator = BatchEvaluator(spec.mp, spec.sweep, reference,
                               strokes=needs_strokes([*spec.objective, *spec.constraints]))
    before = finished(study)
    if not quiet:
        print(f"{PROG}: study {study.study_name!r} holds {before} of {spec.trials} trials; "
              f"{spec.sampler}, batches of {spec.batch} x {len(spec.sweep.phases)} phases x "
              f"{len(spec.sweep.freqs)} frequencies x {spec.sweep.dwell:g} s", file=sys.stderr)
        if spec.sampler == "cmaes" and spec.constraints:
            print(f"{PROG}: note: CMA-ES does not steer by the constraints; they still decide "
                  f"which trial is best", file=sys.stderr)
    stats = run_trials(study, spec, evaluator, progress=not quiet)
    try:
        figures = [plot_history(study, out)]
        if (p := plot_importances(study, out)) is not None:
            figures.append(p)
        imp = importances(study)
        written = list(figures)
        best = best_trial(study)
        if best is not None:
            written.insert(0, write_params_file(out / "best_params.yaml", study, spec, best))
        text = summary_text(study, spec, stats, imp, figures, url)
        written.append(write_summary(out / "summary.md", text))
    except OSError as exc:
        raise CommandError(f"writing results to {out}: {exc}") from None
    if best is None:
        print(f"{PROG}: no complete trial meets the constraints: no best_params.yaml",
              file=sys.stderr)
    else:
        params = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                           for k, v in best.params.items())
        print(f"best: trial #{best.number}, objective {best.value:.6g}: {params}")
    if stats.trials:
        print(f"{stats.trials} trials in {stats.wall:.1f} s ({stats.scenarios} scenarios, "
              f"{stats.evaluate:.1f} s in the batch engine): {stats.trials_per_s:.3g} trials/s")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
