"""What realism costs (docs/streams.md): the quality indices J (eq. 24-27) of every controller
with the ideal sensor stream against the stream options of a real vehicle, each alone.

    python -m mr_halfcar_ros.offline.streams_report --out /tmp/streams [--freqs 1:10:0.5]

writes DIR/streams_indices.csv (case, controller, phase, J_vs, J_ws, J_as, J_es) and prints the
Markdown table of docs/streams.md. Every case runs the batch engine (offline/batch.py, through
the input stage of control/input_stage.py when the stream is not ideal) on the same scenarios;
J is relative to the passive 0 A car of the ideal case (a passive damper reads no sensor; so
the reference is the same car in every case, and a case's start-up without data does not move
it)."""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from mr_halfcar_ros.offline.batch import run_batch, sweep_scenarios
from mr_halfcar_ros.offline.results import (
    REFERENCE_LABEL,
    TransmissibilityRow,
    compute_indices,
)
from mr_halfcar_ros.offline.sweep import table_from_batch
from mr_halfcar_ros.params import (
    ALGORITHMS,
    STREAM_NAMES,
    load_controller_params,
    load_model_params,
)

ALL = {f"stream_{t}": {} for t in STREAM_NAMES}
CASES: dict[str, dict[str, dict[str, float]]] = {
    "ideal": {},
    "IMU 400 Hz": {"stream_imu_body_front": {"rate_hz": 400.0},
                   "stream_imu_body_rear": {"rate_hz": 400.0}},
    "jitter 0.2 ms": {k: {"jitter": 2e-4} for k in ALL},
    "delay 2 ms": {k: {"delay": 2e-3} for k in ALL},
    "dropouts 1 %": {k: {"dropout": 0.01} for k in ALL},
    "dropouts 10 %": {k: {"dropout": 0.10} for k in ALL},
    "dead front stroke": {"stream_damper_stroke": {"fail_from": 1e-3, "fail_channel": 1}},
}
INDEX_NAMES = ("J_vs", "J_ws", "J_as", "J_es")


def run(freqs: Sequence[float], dwell: float, eval_window: float, quiet: bool
        ) -> list[tuple[str, str, str, dict[str, float]]]:
    """(case, controller, phase, {J name: value}) for every case, controller and phase."""
    base = load_controller_params()
    configs = [(REFERENCE_LABEL, base.replace(algorithm="passive", passive_current=0.0))]
    configs += [(a, base.replace(algorithm=a)) for a in ALGORITHMS if a != "passive"]
    ref_rows: list[TransmissibilityRow] = []
    out = []
    for case, overrides in CASES.items():
        t0 = time.perf_counter()
        mp = load_model_params(overrides=overrides or None)
        labels, scenarios = [], []
        for label, cp in configs:
            sc = sweep_scenarios([cp], ("in", "anti"), freqs)
            scenarios += sc
            labels += [label] * len(sc)
        res = run_batch(scenarios, mp, dwell=dwell, eval_window=eval_window)
        table = table_from_batch(labels, res)
        if case == "ideal":
            ref_rows = [r for r in table if r.controller == REFERENCE_LABEL]
        rows = [r for r in table if r.controller != REFERENCE_LABEL] + ref_rows
        for r in compute_indices(rows, reference=REFERENCE_LABEL):
            if r.controller != REFERENCE_LABEL:
                out.append((case, r.controller, r.phase,
                            {n: float(getattr(r, n)) for n in INDEX_NAMES}))
        if not quiet:
            print(f"{case}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return out


def markdown(results: list[tuple[str, str, str, dict[str, float]]]) -> str:
    """Per phase, its two indices (heave J_vs, J_as in phase; pitch J_ws, J_es antiphase), one
    row per controller and case."""
    lines = ["| controller | case | J_vs (in) | J_as (in) | J_ws (anti) | J_es (anti) |",
             "|---|---|---:|---:|---:|---:|"]
    by = {(c, k, p): j for c, k, p, j in results}
    for ctrl in dict.fromkeys(k for _, k, _, _ in results):
        for case in CASES:
            i, a = by[(case, ctrl, "in")], by[(case, ctrl, "anti")]
            lines.append(f"| {ctrl} | {case} | {i['J_vs']:.3f} | {i['J_as']:.3f} | "
                         f"{a['J_ws']:.3f} | {a['J_es']:.3f} |")
    return "\n".join(lines) + "\n"


def _freqs(text: str) -> list[float]:
    a, b, s = (float(x) for x in text.split(":"))
    n = int(round((b - a) / s))
    return [round(a + s * j, 10) for j in range(n + 1)]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mr_halfcar_ros.offline.streams_report",
                                description="J of each controller per sensor stream option "
                                            "(docs/streams.md)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--freqs", default="1.0:10.0:0.5", metavar="START:STOP:STEP")
    p.add_argument("--dwell", type=float, default=8.0)
    p.add_argument("--eval-window", type=float, default=4.0)
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    try:
        freqs = _freqs(args.freqs)
    except ValueError:
        p.error(f"--freqs {args.freqs!r}: expected START:STOP:STEP")
    if not 0 < args.eval_window <= args.dwell:
        p.error("need 0 < --eval-window <= --dwell")
    results = run(freqs, args.dwell, args.eval_window, args.quiet)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "streams_indices.csv", "w") as f:
        f.write("case,controller,phase," + ",".join(INDEX_NAMES) + "\n")
        for case, ctrl, phase, j in results:
            f.write(f"{case},{ctrl},{phase}," + ",".join(f"{j[n]:.6f}" for n in INDEX_NAMES)
                    + "\n")
    sys.stdout.write(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
