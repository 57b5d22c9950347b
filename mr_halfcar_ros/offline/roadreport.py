"""docs/roads/report.md: which controller wins on ISO 8608 roads and on a single obstacle, and
whether the mixed Skyhook/FxLMS controller's preview pays at pitch, from road sweeps run by
`mr-halfcar-sweep --road` (the sweep's own machinery, its summary.csv read back).

    python -m mr_halfcar_ros.offline.roadreport --out docs/roads [--seeds N]
        [--duration S] [--speeds LIST] [--classes LIST] [--quick]

The preview question (issue 10): the mixed controller's FxLMS reference is the front axle's
road-velocity estimate and its error the rear's; on a road the rear wheel meets the front's input
tau = (L_f + L_r) / v later. Its FIR filter of M taps at the control period T_c spans M T_c
(128 x 2 ms = 256 ms): it can shape the rear's command from the front's input only when tau fits
inside that window. The report compares the mixed controller with quarter Skyhook at pitch (the
We-weighted pitch acceleration, ISO 2631-1) and at heave (the Wk-weighted CG acceleration) at
each speed, with tau beside M T_c, and says where the difference exceeds the seeds' spread.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from mr_halfcar_ros.offline import sweep
from mr_halfcar_ros.offline.cli import CliParser, CommandError, UsageError, run_command
from mr_halfcar_ros.offline.plots import controller_name
from mr_halfcar_ros.offline.results import REFERENCE_LABEL
from mr_halfcar_ros.params import load_controller_params, load_model_params

PROG = "python -m mr_halfcar_ros.offline.roadreport"
# the judged metrics: comfort (worst point's total value), pitch and heave comfort, road
# holding (mean of the axles), working space (the larger axle's RMS stroke)
JUDGED = {"comfort": "a_v worst point [m/s^2]", "pitch": "a_w pitch [rad/s^2]",
          "heave": "a_w CG [m/s^2]", "holding": "tyre load RMS/static, mean f r",
          "space": "stroke RMS, max f r [mm]"}

Summary = dict[tuple[str, str, float], dict[str, tuple[float, float, int]]]


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(prog=PROG, description="Regenerate docs/roads/report.md from road sweeps.")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="report directory (report.md; the sweeps in DIR/iso, DIR/obstacle)")
    p.add_argument("--classes", default="A,B,C,D", metavar="LIST")
    p.add_argument("--speeds", default="5,8,10,15,20,30", metavar="LIST",
                   help="m/s (default 5,8,10,15,20,30: the wheelbase delay from 0.47 to "
                        "0.08 s, across the FxLMS window)")
    p.add_argument("--seeds", default="3", metavar="N")
    p.add_argument("--duration", default="20", metavar="S")
    p.add_argument("--obstacle-speeds", default="5,10,20", metavar="LIST")
    p.add_argument("--controllers", default="all", metavar="LIST")
    p.add_argument("--quick", action="store_true",
                   help="a smoke run (one class, two speeds, one seed, 2 s): not the report's "
                        "numbers")
    return p


def _read_summary(path: Path) -> Summary:
    out: Summary = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["controller"], r["class"] or r["road"], float(r["speed_m_s"]))
            stats = {}
            for col, v in r.items():
                if col.endswith("_mean"):
                    base = col[:-len("_mean")]
                    stats[base] = (float(v), float(r[base + "_sd"]), int(r["n_seeds"]))
            out[key] = stats
    return out


def _judged(s: dict[str, tuple[float, float, int]]) -> dict[str, tuple[float, float]]:
    """(mean, sd) of each JUDGED quantity from a summary row (sd of a max / mean: the larger /
    the mean of the parts' sd, an estimate only)."""
    g = lambda k: s[k]                     # noqa: E731
    worst = max(("av_cg_m_s2", "av_front_m_s2", "av_rear_m_s2"), key=lambda k: g(k)[0])
    space = max(("stroke_rms_f_m", "stroke_rms_r_m"), key=lambda k: g(k)[0])
    return {"comfort": g(worst)[:2], "pitch": g("aw_pitch_rad_s2")[:2],
            "heave": g("aw_cg_m_s2")[:2],
            "holding": (0.5 * (g("tyre_load_f_1")[0] + g("tyre_load_r_1")[0]),
                        0.5 * (g("tyre_load_f_1")[1] + g("tyre_load_r_1")[1])),
            "space": (1e3 * g(space)[0], 1e3 * g(space)[1])}


def _winners(summary: Summary, where: str, speeds: Sequence[float]) -> list[str]:
    ctrls = list(dict.fromkeys(k[0] for k in summary))
    L = ["| speed [m/s] | " + " | ".join(f"best {q}" for q in JUDGED) + " |",
         "|--:|" + "---|" * len(JUDGED)]
    for v in speeds:
        vals = {c: _judged(summary[(c, where, v)]) for c in ctrls if (c, where, v) in summary}
        ref = vals.get(REFERENCE_LABEL)
        cells = []
        for q in JUDGED:
            best = min(vals, key=lambda c: vals[c][q][0])
            rel = (f" ({vals[best][q][0] / ref[q][0]:.2f} x passive)"
                   if ref and ref[q][0] > 0 else "")
            cells.append(f"{best}{rel}")
        L.append(f"| {v:g} | " + " | ".join(cells) + " |")
    return L


def _overall(summary: Summary, classes: Sequence[str], speeds: Sequence[float]) -> list[str]:
    """Per judged quantity: how often each controller is best over the class x speed points,
    and its mean ratio to passive 0 A over them."""
    ctrls = list(dict.fromkeys(k[0] for k in summary))
    points = [(c, v) for c in classes for v in speeds]
    L = ["| quantity | most often best (points won of " + str(len(points)) + ") | mean ratio "
         "to passive 0 A: " + ", ".join(ctrls) + " |", "|---|---|---|"]
    for q, title in JUDGED.items():
        wins = dict.fromkeys(ctrls, 0)
        ratio = dict.fromkeys(ctrls, 0.0)
        for cls, v in points:
            vals = {c: _judged(summary[(c, cls, v)])[q][0] for c in ctrls}
            wins[min(vals, key=vals.__getitem__)] += 1
            for c in ctrls:
                ratio[c] += vals[c] / vals[REFERENCE_LABEL] / len(points)
        top = sorted(wins, key=lambda c: -wins[c])
        L.append(f"| {q} ({title}) | " + ", ".join(f"{c} {wins[c]}" for c in top if wins[c])
                 + " | " + ", ".join(f"{ratio[c]:.3f}" for c in ctrls) + " |")
    return L


def _full_table(summary: Summary, where: str, v: float) -> list[str]:
    ctrls = [k[0] for k in summary if k[1] == where and k[2] == v]
    L = ["| controller | " + " | ".join(JUDGED.values()) + " |",
         "|---|" + "--:|" * len(JUDGED)]
    for c in ctrls:
        j = _judged(summary[(c, where, v)])
        L.append(f"| {c} | " + " | ".join(
            f"{j[q][0]:.3f} ± {j[q][1]:.3f}" if q != "space" else f"{j[q][0]:.2f} ± {j[q][1]:.2f}"
            for q in JUDGED) + " |")
    return L


def _preview(summary: Summary, classes: Sequence[str], speeds: Sequence[float],
             wheelbase: float, window: float) -> tuple[list[str], dict[str, list[tuple]]]:
    """mixed_fxlms against skyhook at pitch and heave per class x speed: the table and, per
    quantity, (class, speed, inside-window, ratio, significant) for the verdict."""
    L = ["| class | speed [m/s] | tau = (L_f+L_r)/v [ms] | inside the FIR window | pitch: "
         "mixed / skyhook | heave: mixed / skyhook |", "|---|--:|--:|---|--:|--:|"]
    found: dict[str, list[tuple]] = {"pitch": [], "heave": []}
    for cls in classes:
        for v in speeds:
            m, s = summary.get(("mixed_fxlms", cls, v)), summary.get(("skyhook", cls, v))
            if m is None or s is None:
                continue
            jm, js = _judged(m), _judged(s)
            n = next(iter(m.values()))[2]
            tau = wheelbase / v
            inside = tau <= window
            cells = []
            for q in ("pitch", "heave"):
                ratio = jm[q][0] / js[q][0]
                # the difference against the seeds' spread of the mean (2 sigma), if >1 seed
                se = math.hypot(jm[q][1], js[q][1]) / math.sqrt(n) if n > 1 else 0.0
                sig = n > 1 and abs(jm[q][0] - js[q][0]) > 2.0 * se
                found[q].append((cls, v, inside, ratio, sig))
                cells.append(f"{ratio:.3f}{'' if sig or n == 1 else ' (within spread)'}")
            L.append(f"| {cls} | {v:g} | {1e3 * tau:.0f} | {'yes' if inside else 'no'} | "
                     + " | ".join(cells) + " |")
    return L, found


def _verdict(found: list[tuple], what: str) -> str:
    def part(rows: list[tuple]) -> str:
        if not rows:
            return "no point"
        better = [r for r in rows if r[3] < 1.0 and r[4]]
        worse = [r for r in rows if r[3] > 1.0 and r[4]]
        mean = sum(r[3] for r in rows) / len(rows)
        return (f"mean ratio {mean:.3f} over {len(rows)} class x speed points; mixed "
                f"significantly better at {len(better)}, significantly worse at {len(worse)}")
    inside = [r for r in found if r[2]]
    outside = [r for r in found if not r[2]]
    return (f"- **{what}**: where the delay fits the window, {part(inside)}; where it does "
            f"not, {part(outside)}.")


def write_report(out: Path, args: argparse.Namespace, iso: Summary, obstacle: Summary,
                 classes: Sequence[str], speeds: Sequence[float], ob_speeds: Sequence[float],
                 walls: tuple[float, float]) -> Path:
    mp, cp = load_model_params(), load_controller_params()
    wheelbase = mp.vehicle.L_f + mp.vehicle.L_r
    t_c = 1.0 / mp.timing.control_rate_hz
    window = cp.fxlms_taps * t_c
    ctrls = list(dict.fromkeys(k[0] for k in iso))
    table, found = _preview(iso, classes, speeds, wheelbase, window)
    cmd = (f"{PROG} --out {args.out}" +
           ("" if args.quick else f" --classes {args.classes} --speeds {args.speeds} --seeds "
            f"{args.seeds} --duration {args.duration}"))
    L = ["# Controllers on roads: ISO 8608 classes, a single obstacle, and the mixed "
         "controller's preview", "",
         f"Regenerate: `{cmd}{' --quick' if args.quick else ''}` (the road sweeps of "
         "`mr-halfcar-sweep --road`, their `summary.csv` in `iso/` and `obstacle/` beside this "
         "file, read back; this text is written from those numbers).", "",
         f"Controllers: {', '.join(f'`{c}` ({controller_name(c)})' for c in ctrls)}, each "
         "with its default parameters (msg_configs/controller.yaml; the comparison laws' "
         "gains from docs/controllers.md), the sensor-based estimator, sensor noise stream 0. "
         f"ISO 8608 classes {', '.join(classes)} at {', '.join(f'{v:g}' for v in speeds)} m/s, "
         f"seeds 0..{int(args.seeds) - 1}, {args.duration} s from rest per run; metrics over "
         "the whole run (docs/roads.md). Each cell: the mean over the seeds ± their sample "
         "standard deviation. Wall time of the sweeps: "
         f"{walls[0]:.0f} s (roads) and {walls[1]:.0f} s (obstacle), shared machine.", "",
         "Judged: comfort = the ISO 2631-1 point vibration total value a_v of the worst of CG, "
         "front and rear points (vertical Wk and pitch We x 0.4 m/rad); pitch = the We-weighted "
         "pitch acceleration; heave = the Wk-weighted CG acceleration; holding = the RMS "
         "dynamic tyre load over the static load, mean of the axles; space = the RMS damper "
         "stroke of the axle that uses more. Lower is better in every column.", ""]
    if args.quick:
        L += ["**Quick run: smoke-test numbers, not the report's.**", ""]
    L += ["## Who wins on ISO 8608 roads", "", "### Overall", "",
          *_overall(iso, classes, speeds), ""]
    for cls in classes:
        L += [f"### Class {cls}", "", *_winners(iso, cls, speeds), ""]
    mid = speeds[len(speeds) // 2]
    L += [f"All controllers on class {classes[-1]} at {mid:g} m/s:", "",
          *_full_table(iso, classes[-1], mid), ""]
    L += ["## The mixed controller's preview: mixed Skyhook/FxLMS against quarter Skyhook", "",
          f"The FxLMS filter has M = {cp.fxlms_taps} taps at the control period T_c = "
          f"{1e3 * t_c:g} ms: it spans M T_c = {1e3 * window:.0f} ms. The rear wheel meets the "
          f"front's input tau = (L_f + L_r) / v = {wheelbase:.3f} m / v later, inside the window "
          f"for v >= {wheelbase / window:.2f} m/s. Ratio < 1: the mixed controller is better. "
          "'within spread': the difference of the means is under twice its standard error over "
          "the seeds.", "", *table, "",
          _verdict(found["pitch"], "Pitch (the paper's claim C5, here with genuine preview)"),
          _verdict(found["heave"], "Heave"), ""]
    L += ["## A single obstacle", "",
          f"A (1 - cos) bump of {args_obstacle['height']:g} m and a pothole of the same depth, "
          f"{args_obstacle['length']:g} m long, at {', '.join(f'{v:g}' for v in ob_speeds)} "
          "m/s (one run each: no seeds).", ""]
    for road in ("bump", "pothole"):
        L += [f"### {road}", "", *_winners(obstacle_of(obstacle, road), road, ob_speeds), ""]
    L += ["## How to read this", "",
          "- Every figure is a simulation of the paper's half car with the Bouc-Wen dampers; "
          "the controllers were tuned (by the reproduction) on the bump train, not on roads.",
          "- The comfort column is far above the CG's a_w: this light body (m_s = "
          f"{mp.vehicle.m_s:g} kg) has its pitch mode near 5 Hz, where Wk weights most, so the "
          "vertical acceleration above the axles, a_s -/+ L eps_s, is several times the CG's "
          "(docs/roads.md, 'Comfort'). Read the CG column for heave alone.",
          "- A pothole gives the same numbers as the bump of that height: the model is "
          "odd-symmetric (linear springs and tyres, a damper force odd in stroke and velocity, "
          "sign-symmetric laws), so the response to -z_r is the negated response to z_r (checked "
          "to the last bit). Only `lift_off` (F_dyn < -F_stat: one sign) may differ.",
          "- A controller's 'best' is by the mean; where two are close, the tables' ± give the "
          "spread over road profiles (seeds).",
          "- 'within spread' is an unpaired test over the seeds, which are road profiles both "
          "controllers drive: it is conservative; a paired test (the ratio per seed, from "
          "iso/metrics.csv) would resolve smaller differences.", ""]
    path = out / "report.md"
    path.write_text("\n".join(L))
    return path


args_obstacle = {"height": 0.05, "length": 0.5, "position": 5.0}


def obstacle_of(summary: Summary, road: str) -> Summary:
    return {k: v for k, v in summary.items() if k[1] == road}


def _floats(option: str, text: str) -> list[float]:
    try:
        return [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UsageError(f"{option} {text!r}: a comma list of numbers") from None


def _run_sweep(argv: list[str]) -> float:
    t0 = time.perf_counter()
    rc = sweep.main(argv)
    if rc != 0:
        raise CommandError(f"mr-halfcar-sweep {' '.join(argv)}: exit status {rc}")
    return time.perf_counter() - t0


def _report(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.quick:
        args.classes, args.speeds, args.seeds, args.duration = "C", "8,20", "1", "2"
        args.obstacle_speeds = "10"
    classes = [c.strip() for c in args.classes.split(",") if c.strip()]
    speeds = _floats("--speeds", args.speeds)
    ob_speeds = _floats("--obstacle-speeds", args.obstacle_speeds)
    out = Path(args.out)
    common = ["--quiet", "--controllers", args.controllers]
    w_iso = _run_sweep(["--out", str(out / "iso"), *common, "--road", "iso8608",
                        "--road-class", ",".join(classes), "--speed", args.speeds,
                        "--seeds", args.seeds, "--duration", args.duration])
    iso = _read_summary(out / "iso" / "summary.csv")
    obstacle: Summary = {}
    w_ob = 0.0
    for road in ("bump", "pothole"):
        d = out / "obstacle" / road
        w_ob += _run_sweep(["--out", str(d), *common, "--road", road, "--speed",
                            args.obstacle_speeds, "--obstacle-height",
                            str(args_obstacle["height"]), "--obstacle-length",
                            str(args_obstacle["length"]), "--obstacle-position",
                            str(args_obstacle["position"]), "--duration",
                            "4" if not args.quick else "2"])
        obstacle.update(_read_summary(d / "summary.csv"))
    path = write_report(out, args, iso, obstacle, classes, speeds, ob_speeds, (w_iso, w_ob))
    print(f"wrote {path}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run_command(PROG, lambda: _report(argv))


if __name__ == "__main__":
    sys.exit(main())
