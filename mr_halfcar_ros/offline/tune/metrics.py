"""The metrics a tuning objective or constraint can name, computed for one controller
configuration from its sweep (frequencies x phases) on the batch engine.

- `J_<x>_<phase>`: the quality index J (eq. 24-27) of T_<x> in that phase against the passive
  0 A reference, x in vs, ws, as, es and phase in in, anti (e.g. J_vs_in, J_ws_anti);
- `J_avg` = (J_vs_in + J_ws_anti) / 2, what the reproduction's quarter-Skyhook search minimises;
- `T_<x>_<phase>_peak`: the largest transmissibility over the frequencies run;
- `stroke_peak`, `stroke_rms`, `stroke_beyond`: the damper working space
  (offline/metrics/working_space.py) of the worst scenario, both dampers, over the whole dwell:
  peak |z_mr| (m), RMS z_mr (m), fraction of samples beyond the controller's damper_travel;
- `clipped`: current commands the plant had to clip to [0, i_max], summed over the sweep."""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from mr_halfcar_ros.offline.evaluation import INDICES, quality_index
from mr_halfcar_ros.offline.metrics.working_space import working_space

STROKE_METRICS = ("stroke_peak", "stroke_rms", "stroke_beyond")
STROKE_FIELDS = ("z_mr_f", "z_mr_r")           # GroundTruth fields the stroke metrics need
AVERAGE = "J_avg"
AVERAGE_TERMS = (("T_vs", "in"), ("T_ws", "anti"))


def _suffix(t_name: str) -> str:
    return t_name.split("_", 1)[1]             # T_vs -> vs


def metric_names(phases: Sequence[str]) -> tuple[str, ...]:
    """Every metric a sweep over `phases` gives."""
    out = [f"J_{_suffix(t)}_{p}" for p in phases for t in INDICES.values()]
    if all(p in phases for _, p in AVERAGE_TERMS):
        out.append(AVERAGE)
    out += [f"T_{_suffix(t)}_{p}_peak" for p in phases for t in INDICES.values()]
    return (*out, *STROKE_METRICS, "clipped")


def needs_strokes(names: Iterable[str]) -> bool:
    return any(n in STROKE_METRICS for n in names)


def config_metrics(freqs: np.ndarray, phases: Sequence[str], T: dict[str, np.ndarray],
                   T_ref: dict[str, np.ndarray], clipped: np.ndarray,
                   strokes: np.ndarray | None, travel: float) -> dict[str, float]:
    """The metrics of one configuration. T, T_ref: T name -> (n_phases, n_freqs), this
    configuration's and the reference's; clipped (n_phases, n_freqs); strokes
    (n_samples, n_scenarios, 2) or None (then no stroke metrics)."""
    out: dict[str, float] = {}
    for i, p in enumerate(phases):
        for t in INDICES.values():
            out[f"J_{_suffix(t)}_{p}"] = quality_index(freqs, T[t][i], T_ref[t][i])
    if all(p in phases for _, p in AVERAGE_TERMS):
        out[AVERAGE] = float(np.mean([out[f"J_{_suffix(t)}_{p}"] for t, p in AVERAGE_TERMS]))
    for i, p in enumerate(phases):
        for t in INDICES.values():
            out[f"T_{_suffix(t)}_{p}_peak"] = float(np.max(T[t][i]))
    if strokes is not None:
        ws = working_space(strokes, travel)        # per (scenario, damper)
        out["stroke_peak"] = float(np.max(ws.peak))
        out["stroke_rms"] = float(np.max(ws.rms))
        out["stroke_beyond"] = float(np.max(ws.beyond))
    out["clipped"] = float(np.sum(clipped))
    return out
