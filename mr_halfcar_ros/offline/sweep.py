"""`mr-halfcar-sweep`: the paper's frequency sweep (Section 4) offline, with the batch engine.

All controllers x phases x frequencies run as ONE vectorised `run_batch`; the passive 0 A
reference (label `passive_0A`) is always added for the quality indices. Writes
transmissibility.csv, indices.csv, transmissibility_in.png, transmissibility_anti.png and
indices.png into --out, and prints the J table and the throughput.

With `--road` other than bumps (ISO 8608 roads at speed, single obstacles, measured profiles)
it runs every controller over those instead and writes the ride metrics: offline/roadsweep,
docs/roads.md.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from mr_halfcar_ros.control import registry
from mr_halfcar_ros.offline.cli import (
    CliParser,
    CommandError,
    ResultError,
    UsageError,
    parse_freqs,
    positive_float,
    run_command,
)
from mr_halfcar_ros.offline.evaluation import PHASES
from mr_halfcar_ros.offline.results import (
    REFERENCE_LABEL,
    TransmissibilityRow,
    compute_indices,
    controller_label,
    format_index_table,
    non_finite,
    out_dir_problem,
    publish_dir,
    write_indices_csv,
    write_transmissibility_csv,
)
from mr_halfcar_ros.offline.roadsweep.options import add_road_arguments
from mr_halfcar_ros.params import (
    ALGORITHMS,
    ControllerParams,
    ParameterError,
    load_controller_params,
    load_model_params,
    load_yaml,
)

if TYPE_CHECKING:
    from mr_halfcar_ros.offline.batch import BatchResult

# the files a sweep writes into --out (those of an earlier run that this one does not write
# are removed)
SWEEP_OUTPUTS = ("transmissibility.csv", "indices.csv", "transmissibility_*.png", "indices.png")

# The batch engine (the compiled kernels), the road sweep (scipy.signal) and the plots
# (matplotlib) are imported where they are used, after the arguments are parsed: `--help` and a
# bad option answer without loading them (scripts/bench startup).


def _parse_list(text: str, allowed: Sequence[str], option: str) -> list[str]:
    items = list(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    if not items:
        raise UsageError(f"{option}: empty list")
    bad = [s for s in items if s not in allowed]
    if bad:
        raise UsageError(f"{option}: unknown {', '.join(bad)}; choose from {', '.join(allowed)}")
    return items


def _controller_names(text: str) -> list[str]:
    """--controllers: names the registry resolves ('all' = the built-ins); a bad one is a
    usage error naming it and the reason."""
    names = list(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    if not names:
        raise UsageError("--controllers: empty list")
    if "all" in names:
        i = names.index("all")
        names[i:i + 1] = [n for n in registry.BUILTINS if n not in names]
    for name in names:
        try:
            registry.resolve(name)
        except ParameterError as exc:
            raise UsageError(f"--controllers: {exc}") from None
    return names


def _parse_set(items: Sequence[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. g_f=1500")
        try:
            out[key] = load_yaml(value) if value.strip() else None
        except yaml.YAMLError:
            raise UsageError(f"--set {item!r}: VALUE is not a YAML scalar") from None
    return out


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(prog="mr-halfcar-sweep",
                description="Frequency sweep of the half-car with MR dampers (paper Section 4): "
                            "transmissibilities (eq. 20-23) and quality indices J (eq. 24-27, "
                            "relative to the passive 0 A reference, label passive_0A).")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--controllers", default=",".join(ALGORITHMS), metavar="LIST",
                   help=f"comma list of controller names (default: the paper's five, "
                        f"{','.join(ALGORITHMS)}; 'all': those and the comparison laws "
                        f"{','.join(registry.COMPARISON)}): built-ins, installed entry points "
                        f"(group {registry.ENTRY_POINT_GROUP}), passive_<current>A (e.g. "
                        f"passive_0.5A) or module:Class; the passive 0 A reference is always run "
                        f"too")
    p.add_argument("--phases", default=",".join(PHASES), metavar="LIST",
                   help="comma list from in,anti (default: in,anti)")
    p.add_argument("--freqs", default="1.0:10.0:0.1", metavar="START:STOP:STEP",
                   help="bump frequencies in Hz, inclusive (default 1.0:10.0:0.1 = 91 points)")
    p.add_argument("--dwell", type=positive_float, default=8.0, metavar="S",
                   help="simulated seconds per point, from rest (default 8.0)")
    p.add_argument("--eval-window", type=positive_float, default=4.0, metavar="S",
                   help="evaluate over the last S seconds of the dwell (default 4.0)")
    p.add_argument("--ideal-sensing", action="store_true",
                   help="controllers read the true states (the paper's simulation) instead of "
                        "estimating them from the sensors")
    p.add_argument("--params-file", metavar="YAML",
                   help="controller parameter overrides (subset of msg_configs/controller.yaml)")
    p.add_argument("--model-params", metavar="YAML",
                   help="model parameter overrides (subset of msg_configs/model.yaml)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="sets",
                   help="controller parameter override, VALUE a YAML scalar (repeatable), "
                        "e.g. --set g_f=1500; applied after --params-file, to every controller "
                        "(the algorithm itself comes from --controllers)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_road_arguments(p)
    return p


def _configs(algorithms: Sequence[str], base: ControllerParams, ideal: bool
             ) -> list[tuple[str, ControllerParams]]:
    """(label, params) per controller, the passive 0 A reference first, no duplicates."""
    changes = {"ideal_sensing": True} if ideal else {}
    ref = base.replace(algorithm="passive", passive_current=0.0, **changes)
    out = {REFERENCE_LABEL: ref}
    for a in algorithms:
        cp = base.replace(algorithm=a, **changes)
        out.setdefault(controller_label(cp.algorithm, cp.passive_current), cp)
    return list(out.items())


def table_from_batch(labels: Sequence[str], result: BatchResult) -> list[TransmissibilityRow]:
    """Rows of transmissibility.csv; `labels[j]` names `result.scenarios[j]`'s controller."""
    return [TransmissibilityRow(label, s.phase, s.frequency_hz,
                                *(float(result.T[n][j]) for n in ("T_vs", "T_ws", "T_as", "T_es")))
            for j, (label, s) in enumerate(zip(labels, result.scenarios))]


def main(argv: Sequence[str] | None = None) -> int:
    return run_command("mr-halfcar-sweep", lambda: _sweep(argv), (ParameterError, OSError))


def _sweep(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    algorithms = _controller_names(args.controllers)
    if args.road != "bumps":            # ISO 8608 roads, obstacles, profiles: offline/roadsweep
        base = load_controller_params(args.params_file, overrides=_parse_set(args.sets))
        from mr_halfcar_ros.offline.roadsweep.run import road_sweep
        return road_sweep(args, _configs(algorithms, base, args.ideal_sensing),
                          load_model_params(args.model_params))
    phases = _parse_list(args.phases, PHASES, "--phases")
    freqs = parse_freqs(args.freqs)
    if not any(1.0 - 1e-9 <= f <= 10.0 + 1e-9 for f in freqs):
        raise UsageError(f"--freqs {args.freqs!r}: no point inside 1-10 Hz, the range of J")
    if args.eval_window > args.dwell:
        raise UsageError(f"--eval-window {args.eval_window:g} must be <= --dwell {args.dwell:g}")
    sets = _parse_set(args.sets)
    mp = load_model_params(args.model_params)
    if args.eval_window < mp.timing.dt or args.dwell < mp.timing.dt:
        raise UsageError(f"--dwell and --eval-window must be at least one plant period "
                         f"({mp.timing.dt:g} s)")
    base = load_controller_params(args.params_file, overrides=sets)
    configs = _configs(algorithms, base, args.ideal_sensing)
    for _, cp in configs:
        registry.check(cp)                     # law parameters: known names, types, ranges
    out = Path(args.out)
    if problem := out_dir_problem(out):
        raise UsageError(problem)

    from mr_halfcar_ros.offline.batch import run_batch, sweep_scenarios
    labels: list[str] = []
    scenarios = []
    for label, cp in configs:
        sc = sweep_scenarios([cp], phases, freqs)
        scenarios += sc
        labels += [label] * len(sc)
    n_points = len(scenarios)
    if not args.quiet:
        names = ", ".join(label for label, _ in configs)
        print(f"mr-halfcar-sweep: {len(configs)} controllers ({names}) x "
              f"{len(phases)} phases x {len(freqs)} frequencies = {n_points} scenarios, "
              f"{args.dwell:g} s each", file=sys.stderr)
    t0 = time.perf_counter()
    result = run_batch(scenarios, mp, dwell=args.dwell, eval_window=args.eval_window,
                       progress=not args.quiet, desc="sweep")
    wall = time.perf_counter() - t0

    table = table_from_batch(labels, result)
    rows = compute_indices(table, reference=REFERENCE_LABEL)
    if bad := non_finite(table, rows):
        raise ResultError(f"{bad}; nothing written to {out}")
    def write(d: Path) -> list[Path]:
        files = [write_transmissibility_csv(d / "transmissibility.csv", table),
                 write_indices_csv(d / "indices.csv", rows)]
        from mr_halfcar_ros.offline.plots import plot_indices, plot_transmissibilities
        files += plot_transmissibilities(table, d)
        files.append(plot_indices(rows, d))
        return files
    try:
        written = publish_dir(out, write, SWEEP_OUTPUTS)
    except OSError as exc:
        raise CommandError(f"writing results to {out}: {exc}") from None

    print(format_index_table(rows))
    print("J < 1: better than passive 0 A. Heave: J_vs, J_as (in); pitch: J_ws, J_es (anti).")
    clipped = int(result.clipped.sum())
    if clipped:
        print(f"current commands clipped to [0, i_max]: {clipped}")
    sim = n_points * args.dwell
    print(f"wall time {wall:.2f} s for {n_points} scenarios x {args.dwell:g} s = {sim:g} "
          f"scenario-s: {sim / wall:.1f} scenario-s per wall-s")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
