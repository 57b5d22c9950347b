"""The road sweep itself: every controller configuration x road spec as ONE run_batch, the
metrics streamed (offline/metrics/stream.py), then metrics.csv, summary.csv and the plots."""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mr_halfcar_ros.model.profile_csv import ProfileError
from mr_halfcar_ros.model.roadspec import RoadSpec
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.offline.cli import CommandError, UsageError
from mr_halfcar_ros.offline.metrics.iso2631 import comfort_reaction
from mr_halfcar_ros.offline.metrics.stream import METRICS, RunMetrics, worst_point
from mr_halfcar_ros.offline.results import out_dir_problem, publish_dir
from mr_halfcar_ros.offline.roadsweep.options import road_specs
from mr_halfcar_ros.offline.roadsweep.tables import (
    ROAD_OUTPUTS,
    MetricsRow,
    write_metrics_csv,
    write_summary_csv,
)
from mr_halfcar_ros.params import ControllerParams, ModelParams


def run_roads(configs: Sequence[tuple[str, ControllerParams]], specs: Sequence[RoadSpec],
              mp: ModelParams, duration: float, progress: bool = False
              ) -> tuple[list[MetricsRow], np.ndarray, np.ndarray, float]:
    """(rows in configs x specs order, PSD frequencies, PSD (n_freq, N), batch wall time s).
    Sensor noise stream 0 for every scenario (as the plant node), the road's own seed for the
    profile."""
    labels = [label for label, _ in configs for _ in specs]
    scenarios = [Scenario(cp, "in", 0.0, 0, road=s) for _, cp in configs for s in specs]
    travel = configs[0][1].damper_travel
    fs = mp.timing.plant_rate_hz
    metrics = RunMetrics(mp.vehicle, len(scenarios), fs, travel,
                         psd_segment=max(min(2048, int(round(duration * fs))), 16))
    t0 = time.perf_counter()
    result = run_batch(scenarios, mp, dwell=duration, eval_window=duration, progress=progress,
                       desc="roads", observe=metrics.add)
    wall = time.perf_counter() - t0
    values = metrics.results()
    worst = worst_point(values)
    rows = [MetricsRow(label, s.road, {m: float(values[m][j]) for m in METRICS},  # type: ignore
                       comfort_reaction(float(worst[j])), int(result.clipped[j]))
            for j, (label, s) in enumerate(zip(labels, scenarios))]
    f, psd = metrics.psd()
    return rows, f, psd, wall


def road_sweep(args: argparse.Namespace, configs: Sequence[tuple[str, ControllerParams]],
               mp: ModelParams) -> int:
    wheelbase = mp.vehicle.L_f + mp.vehicle.L_r
    specs, duration = road_specs(args, wheelbase, mp.timing.dt)
    out = Path(args.out)
    if problem := out_dir_problem(out):
        raise UsageError(problem)
    n = len(configs) * len(specs)
    if not args.quiet:
        print(f"mr-halfcar-sweep: {len(configs)} controllers x {len(specs)} roads "
              f"({args.road}) = {n} scenarios, {duration:g} s each", file=sys.stderr)
    try:
        rows, f, psd, wall = run_roads(configs, specs, mp, duration, progress=not args.quiet)
    except ProfileError as exc:
        raise UsageError(f"--profile-file: {exc}") from None
    def write(d: Path) -> list[Path]:
        from mr_halfcar_ros.offline.roadsweep.plots import plot_all
        return ([write_metrics_csv(d / "metrics.csv", rows),
                 write_summary_csv(d / "summary.csv", rows)] + plot_all(rows, f, psd, d))
    try:
        written = publish_dir(out, write, ROAD_OUTPUTS)
    except OSError as exc:
        raise CommandError(f"writing results to {out}: {exc}") from None
    sim = n * duration
    print(f"wall time {wall:.2f} s for {n} scenarios x {duration:g} s = {sim:g} scenario-s: "
          f"{sim / wall:.1f} scenario-s per wall-s")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
