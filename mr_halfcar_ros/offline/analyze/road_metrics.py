"""The ride metrics of a road segment of a bag: the segment's ground truth over its evaluation
window fed, sample by sample in stamp order, to the same streamed metrics as the batch engine
(offline/metrics/stream.py: ISO 2631-1 weighted accelerations and VDV, road holding, working
space), from rest at the window's first sample. A segment of mr-halfcar-run --road (or of the
plant node with its road parameters and eval_window = dwell) is evaluated whole, like a scenario
of mr-halfcar-sweep --road, and gives its numbers (to rounding: test_road_analysis.py)."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mr_halfcar_ros.offline.metrics.stream import METRICS, RunMetrics
from mr_halfcar_ros.params import ModelParams


def road_metrics(rows: np.ndarray, model: ModelParams, travel: float,
                 block: int = 250) -> dict[str, float]:
    """Every metric of METRICS over `rows` ((n, 24) truth in GroundTruth order, stamp order);
    `travel`: the controller's damper_travel (m)."""
    m = RunMetrics(model.vehicle, 1, model.timing.plant_rate_hz, travel, block=block,
                   psd_segment=16)
    for row in rows:
        m.add(row[None, :])
    values = m.results()
    return {name: float(values[name][0]) for name in METRICS}


def count_clipped(stamps: np.ndarray, values: np.ndarray, segments: Sequence[Any],
                  i_max: float, rate_hz: float) -> None:
    """Set each road segment's `clipped`: the current-command entries stamped in its evaluation
    window (Segment.window) that are outside [0, i_max] or not finite (what the plant clips,
    counted as the batch engine's `clipped`). `segments`: segments.Segment (which imports this
    module)."""
    dt_ns = 1e9 / rate_hz
    order = np.argsort(stamps, kind="stable")
    stamps, values = stamps[order], values[order]
    bad = (~np.isfinite(values) | (values < 0.0) | (values > i_max)).sum(axis=1)
    for s in segments:
        if s.road.is_bumps:
            continue
        first, last = s.window
        lo = np.searchsorted(stamps, first - dt_ns / 2)
        hi = np.searchsorted(stamps, last + dt_ns / 2)
        s.clipped = int(bad[lo:hi].sum())
