"""`mr-halfcar-reproduce --out DIR`: argument parsing and `main`. Bad arguments give one
`error: ...` line and exit 2, Ctrl-C exits 130 (offline/cli.py's run_command)."""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from mr_halfcar_ros.offline.cli import (
    CliParser,
    CommandError,
    UsageError,
    parse_freqs,
    positive_float,
    run_command,
)
from mr_halfcar_ros.offline.results import out_dir_problem
from mr_halfcar_ros.params import ParameterError, load_controller_params, load_model_params

# The reproduction itself (the batch engine, the compiled kernels, matplotlib) is imported after
# the arguments are parsed: `--help` and a bad option answer without it (scripts/bench startup).

PROG = "mr-halfcar-reproduce"


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(prog=PROG,
                  description="Reproduce the paper's Section 4 (Fig. 6-11, the gain optimisation "
                              "and the claims) with the batch engine; writes PNGs and report.md.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--quick", action="store_true",
                   help="coarse grids, few frequencies (1:10:1.5), dwell 1 s: a smoke run (~30 s)")
    p.add_argument("--dwell", type=positive_float, metavar="S",
                   help="simulated seconds per point from rest (default 8, --quick 1)")
    p.add_argument("--eval-window", type=positive_float, metavar="S",
                   help="evaluate over the last S s (default: half the dwell)")
    p.add_argument("--freqs", metavar="START:STOP:STEP",
                   help="bump frequencies in Hz, inclusive (default 1.0:10.0:0.1, --quick "
                        "1.0:10.0:1.5)")
    p.add_argument("--laws-only", action="store_true",
                   help="evaluate only the comparison laws (groundhook, hybrid, skyhook_onoff, "
                        "add) and replace their section in the existing DIR/report.md")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    return run_command(PROG, lambda: _reproduce(argv), (ParameterError,))


def _reproduce(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    freqs = parse_freqs(args.freqs or ("1.0:10.0:1.5" if args.quick else "1.0:10.0:0.1"))
    if not any(1.0 - 1e-9 <= f <= 10.0 + 1e-9 for f in freqs):
        raise UsageError(f"--freqs {args.freqs!r}: no point inside 1-10 Hz, the range of J")
    if len(freqs) < 2:
        raise UsageError("--freqs: need at least 2 frequencies")
    dwell = args.dwell if args.dwell is not None else (1.0 if args.quick else 8.0)
    window = args.eval_window if args.eval_window is not None else dwell / 2.0
    if window > dwell:
        raise UsageError(f"--eval-window {window:g} must be <= --dwell {dwell:g}")
    mp = load_model_params()
    if window < 10 * mp.timing.dt:
        raise UsageError(f"--eval-window {window:g}: must be at least {10 * mp.timing.dt:g} s")
    base = load_controller_params()
    out = Path(args.out)
    if problem := out_dir_problem(out):
        raise UsageError(problem)
    from mr_halfcar_ros.offline.reproduce import laws
    from mr_halfcar_ros.offline.reproduce.claims import format_claims
    from mr_halfcar_ros.offline.reproduce.plans import MODE_TITLES, MODES, full_plan, quick_plan
    from mr_halfcar_ros.offline.reproduce.run import log_stderr, reproduce
    plan = (quick_plan if args.quick else full_plan)(freqs, dwell, window)
    log = (lambda msg: None) if args.quiet else log_stderr
    if args.laws_only:
        if not (out / "report.md").is_file():
            raise UsageError(f"--laws-only: {out / 'report.md'} does not exist (run the full "
                             f"reproduction first)")
        try:
            path = laws.laws_only(out, plan, mp, base, progress=not args.quiet, log=log,
                                  regenerate=f"{PROG} {' '.join(argv)}")
        except OSError as exc:
            raise CommandError(f"writing to {args.out}: {exc}") from None
        print(f"wrote the comparison laws into {path}")
        return 0
    try:
        s = reproduce(out, plan, mp, base, progress=not args.quiet, log=log,
                      argv_text=" ".join(argv))
    except OSError as exc:
        raise CommandError(f"writing to {args.out}: {exc}") from None
    if not args.quiet:
        for mode in MODES:
            print(f"## {MODE_TITLES[mode]}")
            print(format_claims(s["modes"][mode]["claims"]))
    print(f"wrote {s['report']} and {len(s['figures'])} figures in {s['wall']:.0f} s")
    return 0
