"""`mr-halfcar-montecarlo`: the distribution of the controllers' quality indices J over
uncertain vehicles and roads (docs/montecarlo.md).

Everything that can be wrong with the input (the uncertainty file, the options, the output
directory, the scheduler) is found before any simulation and before anything is written: one
`error: ...` line, exit status 2.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any

from mr_halfcar_ros.offline.cli import (
    CliParser,
    CommandError,
    UsageError,
    positive_float,
    run_command,
)
from mr_halfcar_ros.offline.montecarlo import execute, outputs
from mr_halfcar_ros.offline.montecarlo.sampling import make_samples
from mr_halfcar_ros.offline.montecarlo.spec import check_samples, load_experiment
from mr_halfcar_ros.offline.montecarlo.work import make_plan
from mr_halfcar_ros.offline.results import out_dir_problem, publish_dir
from mr_halfcar_ros.params import ParameterError, load_controller_params, load_model_params

PROG = "mr-halfcar-montecarlo"


MONTECARLO_OUTPUTS = ("samples.csv", "samples.parquet", "percentiles.csv", "sensitivity.csv",
                      "ecdf.png", "sensitivity.png")

def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(prog=PROG, description="Monte Carlo over uncertain vehicles and roads: the "
                  "quality indices J (eq. 24-27, each vehicle against its own passive 0 A run) "
                  "of each controller, their percentiles, ECDFs and rank-correlation "
                  "sensitivities. Runs on Dask (an in-process LocalCluster by default).")
    p.add_argument("uncertainty", metavar="UNCERTAINTY.yaml",
                   help="distributions and experiment (msg_configs/uncertainty_example.yaml)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--samples", type=_int, metavar="N", help="number of vehicles (overrides "
                   "the file's samples)")
    p.add_argument("--seed", type=_int, metavar="S", help="sampling seed (overrides the file's)")
    p.add_argument("--scheduler", default="local", metavar="ADDR",
                   help="local (default: a LocalCluster of --workers processes on this "
                        "machine), none (plain run in this process, no Dask), or the address "
                        "of a running scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--workers", type=_int, default=execute.cpu_count(), metavar="W",
                   help="worker processes of the local cluster (default: the cores, "
                        f"{execute.cpu_count()})")
    p.add_argument("--chunk", type=_int, metavar="K", help="samples per Dask task (default: "
                   f"about {execute.CHUNKS_PER_WORKER} tasks per worker)")
    p.add_argument("--timeout", type=positive_float, default=10.0, metavar="S",
                   help="seconds to wait for --scheduler ADDR (default 10)")
    p.add_argument("--format", choices=outputs.FORMATS, default="csv",
                   help="per-sample table: csv (default) or parquet (needs pyarrow)")
    p.add_argument("--model-params", metavar="YAML", help="base model (overrides of "
                   "msg_configs/model.yaml) that the uncertainty is applied to")
    p.add_argument("--params-file", metavar="YAML", help="controller parameter overrides "
                   "(subset of msg_configs/controller.yaml)")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    return run_command(PROG, lambda: _montecarlo(argv), (ParameterError,))


def _cluster(args: argparse.Namespace) -> AbstractContextManager[Any]:
    if args.scheduler == "none":
        return nullcontext(None)
    if args.scheduler == "local":
        if args.workers < 1:
            raise UsageError(f"--workers {args.workers}: must be >= 1")
        return execute.local_cluster(args.workers)
    execute.check_address(args.scheduler)
    if not args.timeout > 0:
        raise UsageError("--timeout must be > 0")
    return execute.remote_cluster(args.scheduler, args.timeout)


def _montecarlo(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    base = load_model_params(args.model_params)
    exp = load_experiment(args.uncertainty, base)
    if args.samples is not None:
        exp = dataclasses.replace(exp, samples=check_samples(args.samples, "--samples"))
    if args.seed is not None:
        if args.seed < 0:
            raise UsageError(f"--seed {args.seed}: must be >= 0")
        exp = dataclasses.replace(exp, seed=args.seed)
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk {args.chunk}: must be >= 1")
    if problem := outputs.parquet_problem(args.format):
        raise UsageError(problem)
    out = Path(args.out)
    if problem := out_dir_problem(out):
        raise UsageError(problem)
    plan = make_plan(exp.controllers, load_controller_params(args.params_file), exp.phases,
                     exp.freqs, exp.dwell, exp.eval_window)
    samples = make_samples(exp, base)       # every vehicle's ModelParams, validated

    with _cluster(args) as client:
        workers = 1 if client is None else execute.worker_count(client)
        size = args.chunk or execute.chunk_size(len(samples), workers)
        where = ("this process" if client is None
                 else f"{workers} Dask worker thread(s) at {client.scheduler.address}")
        if not args.quiet:
            print(f"{PROG}: {len(samples)} vehicles x {plan.scenarios_per_sample} scenarios "
                  f"({len(plan.controllers)} controllers incl. passive_0A x {len(plan.phases)} "
                  f"phases x {len(plan.freqs)} frequencies, {plan.dwell:g} s each), "
                  f"{exp.method} seed {exp.seed}, chunks of {size} on {where}", file=sys.stderr)
        t0 = time.perf_counter()
        if client is None:
            results = execute.run_plain(samples, plan, size, progress=not args.quiet)
        else:
            results = execute.run_dask(client, samples, plan, size, progress=not args.quiet)
        wall = time.perf_counter() - t0

    import numpy as np
    values = np.array([s.values for s in samples])
    table = outputs.make_table(results, values, exp.names, plan)
    prows = outputs.percentile_rows(table, plan)
    srows = outputs.sensitivity_rows(table, plan)
    def write(d: Path) -> list[Path]:
        files = [outputs.write_samples(d, table, args.format),
                 outputs.write_rows(d / "percentiles.csv", outputs.P_COLUMNS, prows),
                 outputs.write_rows(d / "sensitivity.csv", outputs.S_COLUMNS, srows)]
        if not args.no_plots:
            from mr_halfcar_ros.offline.montecarlo.figures import plot_ecdf, plot_sensitivity
            files += [plot_ecdf(table, plan, d), plot_sensitivity(srows, plan, exp.names, d)]
        return files
    try:                   # a previous run's files this one does not write (plots) are removed
        written = publish_dir(out, write, MONTECARLO_OUTPUTS)
    except OSError as exc:
        raise CommandError(f"writing results to {out}: {exc}") from None
    print(outputs.format_percentiles(prows))
    sim = len(samples) * plan.scenarios_per_sample * plan.dwell
    print(f"wall time {wall:.2f} s for {len(samples)} vehicles = {sim:g} scenario-s: "
          f"{sim / wall:.1f} scenario-s per wall-s")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
