"""The command line of ``mr-halfcar-analyze``: arguments, the run over the bags, the console
report. Bad input (an AnalysisError, a BagError, a ParameterError, an unwritable output) is one
``error: ...`` line with exit status 2 and nothing written; Ctrl-C exits 130."""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from mr_halfcar_ros.offline.analyze.errors import AnalysisError
from mr_halfcar_ros.offline.cli import CliParser, CommandError, ResultError, run_command
from mr_halfcar_ros.params import ParameterError

if TYPE_CHECKING:
    from mr_halfcar_ros.offline.analyze.bag_analysis import BagAnalysis
    from mr_halfcar_ros.offline.analyze.report import Report

# The bag reader, the analysis and the plots are imported after the arguments are parsed:
# `--help` and a bad option answer without loading them (scripts/bench startup).

PROG = "mr-halfcar-analyze"


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(prog=PROG,
                  description="Transmissibilities (eq. 20-23) and quality indices J (eq. 24-27, "
                              "relative to the passive 0 A reference) from recorded bags; "
                              "for road segments the ride metrics of mr-halfcar-sweep "
                              "--road (metrics.csv, summary.csv).")
    p.add_argument("bags", nargs="+", metavar="BAG",
                   help="rosbag2 directory (or bare .mcap/.db3 file) recorded from the graph")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--reference", metavar="BAG",
                   help="bag with the passive 0 A reference run (default: the bags' own passive "
                        "0 A segments, else computed with the batch engine)")
    p.add_argument("--slow", action="store_true",
                   help="decode with rosbags' deserializer message by message (the fast bulk "
                        "decoder is the default; both give identical arrays)")
    p.add_argument("--recover", action="store_true",
                   help="analyse what is recoverable: the complete chunks of a truncated bag; "
                        "segments too short to evaluate are skipped and listed")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Exit status: 0 done (faults, if any, are reported in summary.md and on stdout), 2 bad
    input (one ``error: ...`` line on stderr, nothing written), 3 a result is not finite (the
    line names the scenarios; nothing written), 130 interrupted."""
    return run_command(PROG, lambda: _analyze(argv))


def _analyze(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    from mr_halfcar_ros.offline.analyze.write import publish
    from mr_halfcar_ros.offline.bagio import BagError
    from mr_halfcar_ros.offline.results import non_finite
    out = Path(args.out)
    try:
        report = _report(args, out)
    except (AnalysisError, BagError, ParameterError) as exc:
        raise CommandError(_one_line(exc)) from None
    if bad := non_finite(report.table, report.indices):
        raise ResultError(f"{bad}; nothing written to {out}")
    try:
        written = publish(out, report)
    except OSError as exc:
        raise CommandError(f"writing results to {out}: {exc}") from None
    _print_report(report, out, written)
    return 0


def _report(args: argparse.Namespace, out: Path) -> Report:
    """Read and check every input (nothing is written yet)."""
    from mr_halfcar_ros.offline.analyze.bag_analysis import analyze_bag
    from mr_halfcar_ros.offline.analyze.report import assemble
    from mr_halfcar_ros.offline.bagio import BagError
    from mr_halfcar_ros.offline.results import out_dir_problem
    if problem := out_dir_problem(out):
        raise AnalysisError(problem)
    progress = not args.quiet
    paths = list(dict.fromkeys(Path(b).resolve() for b in args.bags))
    analyses: list[BagAnalysis] = []
    for p in paths:
        a = analyze_bag(p, slow=args.slow, recover=args.recover, progress=progress)
        analyses.append(a)
        if progress:
            rate = a.truth_messages / a.read_seconds if a.read_seconds > 0 else float("inf")
            print(f"{a.path}: {len(a.segments)} segment(s), {a.truth_messages} truth messages "
                  f"decoded in {a.read_seconds:.2f} s ({rate:,.0f} msg/s, {a.decode})",
                  file=sys.stderr)
    ref_analysis = None
    if args.reference:
        rp = Path(args.reference).resolve()
        ref_analysis = next((a for a in analyses if a.path == rp), None)
        if ref_analysis is None:
            try:
                ref_analysis = analyze_bag(rp, slow=args.slow, recover=args.recover,
                                           progress=progress)
            except (BagError, AnalysisError) as exc:
                raise AnalysisError(f"--reference: {exc}") from None
    return assemble(analyses, ref_analysis, progress)


def _print_report(report: Report, out: Path, written: list[Path]) -> None:
    from mr_halfcar_ros.offline.analyze.report import fault_lines
    from mr_halfcar_ros.offline.results import format_index_table
    if report.table:
        print(format_index_table(report.indices))
        print("J < 1: better than passive 0 A. Heave: J_vs, J_as (in); pitch: J_ws, J_es "
              "(anti).")
        print(f"reference: {report.reference.description}")
    for s in (s for a in report.analyses for s in a.segments if not s.road.is_bumps):
        m = s.metrics
        print(f"{s.controller} on {s.road.text}: a_w CG {m['aw_cg']:.4f} m/s^2, tyre load "
              f"f/r {m['tyre_load_f']:.4f}/{m['tyre_load_r']:.4f}, stroke RMS f/r "
              f"{1e3 * m['stroke_rms_f']:.2f}/{1e3 * m['stroke_rms_r']:.2f} mm")
    lines = fault_lines(report)
    if lines:
        print(f"WARNING: faults seen during the evaluated segments (details in "
              f"{out / 'summary.md'}):")
        for line in lines:
            print(f"  {line}")
    for a in report.analyses:
        if a.truncated:
            print(f"NOTE: {a.path.name} was truncated; analysed what it holds: "
                  f"{a.truncated.what()}")
        for s in a.skipped:
            print(f"NOTE: {a.path.name}: skipped {s}")
    print("wrote " + ", ".join(str(p) for p in written))


def _one_line(exc: Exception) -> str:
    text = str(exc).strip() or type(exc).__name__
    return " ".join(text.split())
