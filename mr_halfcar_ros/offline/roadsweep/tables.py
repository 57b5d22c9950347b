"""metrics.csv (one row per scenario) and summary.csv (mean and spread over seeds per
controller x road x class x speed); each metric's column name ends in its unit."""
from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mr_halfcar_ros.model.roadcode import AnnouncedRoad
from mr_halfcar_ros.model.roadspec import RoadSpec
from mr_halfcar_ros.offline.metrics.stream import METRIC_UNITS, METRICS

_SUFFIX = {"m/s^2": "m_s2", "rad/s^2": "rad_s2", "m/s^1.75": "m_s1.75",
           "rad/s^1.75": "rad_s1.75", "m": "m"}

# the files a road sweep writes into --out (those of an earlier run that this one does not
# write are removed; the analysis of road bags writes the same but the PSD)
ROAD_OUTPUTS = ("metrics.csv", "summary.csv", "comfort_vs_speed.png", "tyre_load_vs_speed.png",
                "tradeoff.png", "psd_body_acceleration.png")


def column(metric: str) -> str:
    """The CSV column of a metric: its name and unit, e.g. aw_cg_m_s2, tyre_load_f_1."""
    unit = METRIC_UNITS[metric]
    return f"{metric}_{_SUFFIX.get(unit, '1')}"


KEYS = ("controller", "road", "class", "speed_m_s", "seed")


@dataclass(frozen=True)
class MetricsRow:
    controller: str
    road: RoadSpec | AnnouncedRoad           # a sweep's spec, or a bag segment's announcement
    values: dict[str, float]
    comfort: str
    clipped: int


def write_metrics_csv(path: Path, rows: Sequence[MetricsRow]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*KEYS, *(column(m) for m in METRICS), "comfort_annex_c", "clipped"])
        for r in rows:
            w.writerow([r.controller, r.road.label, r.road.road_class, f"{r.road.speed:g}",
                        r.road.seed, *(f"{r.values[m]:.8g}" for m in METRICS), r.comfort,
                        r.clipped])
    return path


def group_key(r: MetricsRow) -> tuple[str, str, str, float]:
    return (r.controller, r.road.label, r.road.road_class, r.road.speed)


def summarise(rows: Sequence[MetricsRow]) -> dict[tuple, dict[str, tuple[float, float, int]]]:
    """Per controller x road x class x speed: metric -> (mean, sample standard deviation over
    the seeds (0 for one seed), number of seeds), in first-seen order."""
    groups: dict[tuple, list[MetricsRow]] = {}
    for r in rows:
        groups.setdefault(group_key(r), []).append(r)
    out = {}
    for key, members in groups.items():
        stats = {}
        for m in METRICS:
            x = np.array([r.values[m] for r in members])
            sd = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
            stats[m] = (float(np.mean(x)), sd, x.size)
        out[key] = stats
    return out


def write_summary_csv(path: Path, rows: Sequence[MetricsRow]) -> Path:
    summary = summarise(rows)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        head = ["controller", "road", "class", "speed_m_s", "n_seeds"]
        for m in METRICS:
            head += [f"{column(m)}_mean", f"{column(m)}_sd"]
        w.writerow(head)
        for (ctrl, road, cls, speed), stats in summary.items():
            n = next(iter(stats.values()))[2]
            line = [ctrl, road, cls, f"{speed:g}", n]
            for m in METRICS:
                line += [f"{stats[m][0]:.8g}", f"{stats[m][1]:.4g}"]
            w.writerow(line)
    return path
