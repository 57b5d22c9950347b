"""Splitting the truth stream into the excitation segments and evaluating each one.

The segments come from the segment topic: one message at each segment start (index, frequency_hz,
antiphase, amplitude, dwell_s, eval_s). A segment's truth samples are those stamped from its start
to the next segment's when there are exactly ``dwell_s * plant_rate`` of them (a real-time plant
starts a segment late when the controller acknowledged it late, and slips whole control periods
when it falls behind: the samples are all there, later than the grid from the announced start);
otherwise those stamped in [start, start + dwell), start moved to the first sample recorded if
that is later by whole control periods and the segment then still ends before the next
announcement (a late start with samples lost). Both with half a plant period of tolerance so
that nanosecond rounding of the stamps does not matter. It is evaluated over its last ``eval_s *
plant_rate`` samples: sums over the window at the plant rate, the road input taken at the front
wheel, T_vs = sqrt(sum v_s^2 / sum v_rf^2), T_ws = sqrt(sum w_s^2 / sum v_rf^2), T_as = sqrt(sum
a_s^2 / sum a_rf^2), T_es = sqrt(sum eps_s^2 / sum a_rf^2) (eq. 20-23, docs/model.md). The window
must be complete: a missing or duplicated sample there is an error, never silently summed over; so
is an implausible (non-finite, out-of-range) truth sample there (:mod:`.plausible`). With
``--recover`` such a segment is skipped and listed instead.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mr_halfcar_ros.model.roadcode import BUMPS, AnnouncedRoad, road_of
from mr_halfcar_ros.offline.analyze.errors import AnalysisError
from mr_halfcar_ros.offline.analyze.plausible import truth_problem
from mr_halfcar_ros.offline.analyze.road_metrics import road_metrics
from mr_halfcar_ros.offline.analyze.runinfo import ControllerSetting, RunInfo
from mr_halfcar_ros.offline.bagio import Bag, VectorSeries
from mr_halfcar_ros.offline.evaluation import TRANSMISSIBILITIES, transmissibility
from mr_halfcar_ros.offline.results import controller_label
from mr_halfcar_ros.params import ControllerParams

Span = tuple[int, int, int]          # (segment index, start, end), sample time in ns


@dataclass
class Segment:
    """One evaluated excitation segment of a bag."""
    bag: str
    index: int
    controller: str
    params: ControllerParams
    phase: str
    frequency_hz: float
    amplitude: float
    dwell_s: float
    eval_s: float
    start_ns: int
    n_expected: int
    n_samples: int
    n_eval: int
    T: dict[str, float]                # bump train: eq. 20-23; {} on a road
    faults: list[str] = field(default_factory=list)
    road: AnnouncedRoad = BUMPS
    metrics: dict[str, float] = field(default_factory=dict)   # road: road_metrics.py
    clipped: int = -1        # road: command entries outside [0, i_max] (-1: none recorded)
    window: tuple[int, int] = (0, 0)   # stamps of its evaluation window's first and last sample

    @property
    def excitation(self) -> str:
        return (f"{self.frequency_hz:g} Hz {self.phase}" if self.road.is_bumps
                else self.road.text)

    @property
    def title(self) -> str:
        return f"segment {self.index} ({self.controller}, {self.excitation})"


ANNOUNCED = ("index", "frequency_hz", "antiphase", "amplitude", "dwell_s", "eval_s")


def segment_messages(bag: Bag, seg: VectorSeries) -> list[tuple[int, dict[str, float]]]:
    """The segment announcements (stamp, values by name) in stamp order; a bag of before the
    road fields (model/roadcode.py) has the first six names only."""
    if len(seg) == 0:
        raise AnalysisError(f"{bag.path}: the segment topic has no messages: nothing to evaluate")
    missing = [n for n in ANNOUNCED if n not in seg.names]
    if missing:
        raise AnalysisError(f"{bag.path}: the segment topic lacks {', '.join(missing)} (it has "
                            f"{', '.join(seg.names)})")
    order = np.argsort(seg.stamp, kind="stable")
    return [(int(seg.stamp[k]), dict(zip(seg.names, (float(x) for x in seg.values[k]))))
            for k in order]


def split_segments(bag: Bag, run: RunInfo, truth: VectorSeries,
                   announced: list[tuple[int, dict[str, float]]], recover: bool
                   ) -> tuple[list[Segment], list[str], list[Span]]:
    """Evaluate every announced segment: (segments, skipped, spans). With `recover`, a segment
    whose evaluation window is incomplete is skipped and described in `skipped`; without, it is
    an error. `spans` covers every announced segment, skipped ones too (faults are attributed by
    them)."""
    rate = run.model.timing.plant_rate_hz
    dt_ns = 1e9 / rate
    period_ns = run.model.timing.control_every * dt_ns      # a real-time plant's shifts
    stamps = truth.stamp
    srt = np.argsort(stamps, kind="stable")
    stamps_sorted = stamps[srt]
    dup = np.flatnonzero(np.diff(stamps_sorted) == 0)
    if dup.size:
        raise AnalysisError(f"{bag.path}: duplicate ground-truth stamp {stamps_sorted[dup[0]]} ns "
                            f"({dup.size} duplicates)")
    col = {n: truth.names.index(n) for n in ("v_s", "w_s", "a_s", "eps_s", "v_rf", "a_rf")}
    segments, skipped, spans, seen = [], [], [], set()
    for k, (start, named) in enumerate(announced):
        vec = [named[n] for n in ANNOUNCED]
        index, freq, anti, amp, dwell, eval_s = vec
        idx = int(round(index))
        where = f"{bag.path}: segment {idx}"
        if idx in seen:
            raise AnalysisError(f"{where}: announced twice on the segment topic")
        seen.add(idx)
        try:
            road = road_of(named)
        except ValueError as exc:
            raise AnalysisError(f"{where}: invalid segment message: {exc}") from None
        bumps = road.is_bumps
        if not (all(math.isfinite(x) for x in vec) and dwell > 0 and 0 < eval_s <= dwell
                and anti in (0.0, 1.0) and (not bumps or (freq > 0 and amp > 0))):
            raise AnalysisError(f"{where}: invalid segment message {vec} (index, frequency_hz, "
                                f"antiphase, amplitude, dwell_s, eval_s)")
        freq = round(freq, 9)
        phase = "anti" if anti == 1.0 else "in"
        excitation = f"{freq:g} Hz {phase}" if bumps else road.text
        n_exp = int(round(dwell * rate))
        m = int(round(eval_s * rate))
        end = start + int(round(dwell * 1e9))
        if k + 1 < len(announced) and announced[k + 1][0] < end - dt_ns / 2:
            raise AnalysisError(f"{where}: the next segment starts "
                                f"{(end - announced[k + 1][0]) / 1e9:.3f} s before this one's "
                                f"{dwell:g} s dwell ends")
        lo = np.searchsorted(stamps_sorted, start - dt_ns / 2, side="left")
        until = announced[k + 1][0] - dt_ns / 2 if k + 1 < len(announced) else math.inf
        hi = np.searchsorted(stamps_sorted, until, side="left")
        if hi - lo == n_exp:
            # every sample of the segment is there: its last m, wherever they lie. A real-time
            # plant holds a start back for a late acknowledgement and slips whole control
            # periods when it falls behind, both after the announced stamp
            w_lo = hi - m
            end = max(end, int(stamps_sorted[hi - 1] + round(dt_ns)))
        else:
            # samples lost: the window must be complete on the segment's grid, the announced
            # one, or that of its first sample if a late start explains it (later by whole
            # control periods, and the segment still ending before the next announcement: a
            # lockstep segment's lost first samples must not slide its window into the next)
            if hi > lo:
                off = int(stamps_sorted[lo]) - start
                periods = round(off / period_ns)
                if (periods > 0 and abs(off - periods * period_ns) < dt_ns / 2
                        and end + off <= until + dt_ns / 2):
                    end += off
            hi = min(hi, np.searchsorted(stamps_sorted, end - dt_ns / 2, side="left"))
            w_lo = np.searchsorted(stamps_sorted, end - m * dt_ns - dt_ns / 2, side="left")
        setting, changed = run.controller_for(start, end - int(round(dt_ns)))
        label = setting.label
        spans.append((idx, start, end))
        n_seg, n_win = int(hi - lo), int(hi - w_lo)
        title = f"segment {idx} ({label}, {excitation})"
        if n_win < m:
            if recover:
                skipped.append(f"{title}: {n_win} of the {m} samples of its evaluation window")
                continue
            hint = "; rerun with --recover to skip it" if k == len(announced) - 1 else ""
            raise AnalysisError(f"{where} ({label}, {excitation}) is too short to "
                                f"evaluate: {n_win} of the {m} ground-truth samples its last "
                                f"{eval_s:g} s need{hint}")
        if n_win > m:
            raise AnalysisError(f"{where}: {n_win} ground-truth samples in a window of {m}: the "
                                f"stamps are not at the plant rate of {rate:g} Hz")
        rows = truth.values[srt[w_lo:hi]]
        window = (int(stamps_sorted[w_lo]), int(stamps_sorted[hi - 1]))
        bad = truth_problem(truth.names, rows, stamps_sorted[w_lo:hi], setting.params,
                            run.model.bouc_wen.i_max)
        if bad is not None:
            if recover:
                skipped.append(f"{title}: {bad}")
                continue
            raise AnalysisError(f"{where} ({label}, {excitation}): {bad}; not evaluated "
                                f"(rerun with --recover to skip it)")
        if bumps:
            T = {name: float(transmissibility(rows[:, col[b]], rows[:, col[r]]))
                 for name, (b, r) in TRANSMISSIBILITIES.items()}
            if not all(math.isfinite(v) for v in T.values()):
                zero = not np.any(rows[:, col["v_rf"]]) or not np.any(rows[:, col["a_rf"]])
                raise AnalysisError(f"{where}: transmissibility is not finite ({T})" + (
                    "; the road input is zero over the evaluation window" if zero else ""))
            s = Segment(str(bag.path), idx, label, setting.params, phase, freq, amp, dwell,
                        eval_s, start, n_exp, n_seg, n_win, T, window=window)
        else:
            metrics = road_metrics(rows, run.model, setting.params.damper_travel)
            if not all(math.isfinite(v) for v in metrics.values()):
                raise AnalysisError(f"{where}: a ride metric is not finite over the evaluation "
                                    f"window")
            s = Segment(str(bag.path), idx, label, setting.params, phase, freq, amp, dwell,
                        eval_s, start, n_exp, n_seg, n_win, {}, road=road, metrics=metrics,
                        window=window)
        if n_seg < n_exp:
            s.faults.append(f"{n_exp - n_seg} of its {n_exp} ground-truth samples missing "
                            f"(before the evaluation window)")
        s.faults += _parameter_faults(s, setting, changed, run.plan.get(idx))
        segments.append(s)
    return segments, skipped, spans


def _parameter_faults(s: Segment, setting: ControllerSetting, changed: list[ControllerSetting],
                      planned: ControllerParams | None) -> list[str]:
    """Doubts about a segment's controller: a parameter change after its start, or a run plan
    that disagrees with what the controller published."""
    out = [f"controller parameters changed during the segment, at "
           f"{(c.t - s.start_ns) / 1e9:.3f} s (to {c.label})" for c in changed]
    if planned is not None and planned != setting.params:
        plabel = controller_label(planned.algorithm, planned.passive_current)
        diff = [k for k in ControllerParams.__dataclass_fields__
                if getattr(planned, k) != getattr(setting.params, k)]
        out.append(f"the run plan in the metadata has other controller parameters for "
                   f"this segment ({plabel}; differ: {', '.join(diff)}) than the "
                   f"controller published ({s.controller})")
    return out
