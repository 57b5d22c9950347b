"""The passive 0 A reference (label ``passive_0A``) that the J indices (eq. 24-27) are relative
to, taken from, in this order:

1. ``--reference BAG``: its passive 0 A segments;
2. the analysed bags' own passive 0 A segments, if they cover every frequency and phase analysed;
3. else the reference curve computed with the batch engine (``batch.run_batch``) for the same
   frequencies, phases, dwell, evaluation window, amplitude and model parameters.

A measured reference must have been evaluated over the same dwell and window as the segments
it is compared with. When the reference is not the bags' own passive 0 A run, their passive 0 A
rows are labelled ``passive_0A_measured``, so that ``passive_0A`` always names the reference.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from mr_halfcar_ros.offline.analyze.bag_analysis import BagAnalysis
from mr_halfcar_ros.offline.analyze.errors import AnalysisError
from mr_halfcar_ros.offline.analyze.runinfo import RunInfo
from mr_halfcar_ros.offline.analyze.segments import Segment
from mr_halfcar_ros.offline.evaluation import TRANSMISSIBILITIES
from mr_halfcar_ros.offline.results import PHASES, REFERENCE_LABEL, TransmissibilityRow
from mr_halfcar_ros.params import ModelParams, load_controller_params

MEASURED_REFERENCE_LABEL = REFERENCE_LABEL + "_measured"

Point = tuple[str, float]            # (phase, frequency rounded to 1e-6 Hz)


def point_key(phase: str, f: float) -> Point:
    return phase, round(f, 6)


def segment_rows(segments: Sequence[Segment], label: str | None = None
                 ) -> list[TransmissibilityRow]:
    """transmissibility.csv rows of `segments`, under their own controller label or `label`."""
    return [TransmissibilityRow(label or s.controller, s.phase, s.frequency_hz,
                                *(s.T[n] for n in TRANSMISSIBILITIES)) for s in segments]


@dataclass
class Reference:
    description: str
    segments: list[Segment]           # measured reference segments, or
    rows: list[TransmissibilityRow]   # the reference rows


def choose_reference(analyses: list[BagAnalysis], ref: BagAnalysis | None, progress: bool
                     ) -> tuple[Reference, bool]:
    """The reference for the points of `analyses` (see the module docstring), and whether the
    bags' own passive 0 A rows must be relabelled passive_0A_measured."""
    all_segs = [s for a in analyses for s in a.segments]
    others = [s for s in all_segs if s.controller != REFERENCE_LABEL]
    own_ref = [s for s in all_segs if s.controller == REFERENCE_LABEL]
    needed: dict[Point, list[Segment]] = {}
    for s in (others or own_ref):
        needed.setdefault(point_key(s.phase, s.frequency_hz), []).append(s)
    if ref is not None:
        got = measured_reference(ref.segments, needed, str(ref.path))
        if isinstance(got, str):
            raise AnalysisError(f"--reference {ref.path} {got}")
        return (Reference(f"measured: the passive 0 A segments of --reference {ref.path}",
                          ref.segments, got),
                all(ref is not a for a in analyses))
    got = measured_reference(own_ref, needed, "the analysed bags") if own_ref else "none"
    if isinstance(got, list):
        bags = sorted({s.bag for s in own_ref})
        return (Reference(f"measured: the passive 0 A segments of {', '.join(bags)}",
                          own_ref, got), False)
    runs = {s.bag: a.run for a in analyses for s in a.segments}
    return batch_reference(needed, runs, progress), True


def batch_reference(needed: dict[Point, list[Segment]], runs: dict[str, RunInfo],
                    progress: bool) -> Reference:
    """The passive 0 A reference at the `needed` points computed with the batch engine, one
    batch per (dwell, window, model with the segments' amplitude)."""
    from mr_halfcar_ros.offline.batch import Scenario, run_batch
    groups: dict[tuple, list[Point]] = {}
    models: dict[tuple, ModelParams] = {}
    for key, segs in needed.items():
        gk = None
        for s in segs:
            mp = runs[s.bag].model
            mp = dataclasses.replace(mp, road=dataclasses.replace(mp.road, amplitude=s.amplitude))
            g = (s.dwell_s, s.eval_s, repr(mp))
            if gk is not None and g != gk:
                raise AnalysisError(
                    f"the passive 0 A reference at {key[1]:g} Hz {key[0]} would differ between "
                    f"the bags (dwell, evaluation window, amplitude or model parameters "
                    f"differ): give --reference or analyse them separately")
            gk = g
            models[g] = mp
        groups.setdefault(gk, []).append(key)
    rows = []
    parts = []
    ref_cp = load_controller_params().replace(algorithm="passive", passive_current=0.0)
    for (dwell, eval_s, _), keys in groups.items():
        mp = models[(dwell, eval_s, _)]
        keys = sorted(keys, key=lambda k: (PHASES.index(k[0]), k[1]))
        scen = [Scenario(ref_cp, phase, needed[(phase, f)][0].frequency_hz) for phase, f in keys]
        res = run_batch(scen, mp, dwell=dwell, eval_window=eval_s, progress=progress,
                        desc="reference")
        for j, sc in enumerate(scen):
            rows.append(TransmissibilityRow(REFERENCE_LABEL, sc.phase, sc.frequency_hz,
                                            *(float(res.T[n][j]) for n in TRANSMISSIBILITIES)))
        parts.append(f"{len(scen)} point(s), dwell {dwell:g} s, last {eval_s:g} s evaluated")
    desc = ("computed with the batch engine (mr_halfcar_ros.offline.batch.run_batch, passive 0 A, "
            "both dampers at i = 0) for the bags' frequencies, phases, dwell, evaluation window, "
            "amplitude and stored model parameters: " + "; ".join(parts) +
            ". No reference bag was given and the bags hold no complete passive 0 A run.")
    return Reference(desc, [], rows)


def measured_reference(segments: Sequence[Segment], needed: dict[Point, list[Segment]],
                       where: str) -> list[TransmissibilityRow] | str:
    """The reference rows at the needed points, or the reason they are not there."""
    by_key: dict[Point, Segment] = {}
    for s in segments:
        if s.controller == REFERENCE_LABEL:
            k = point_key(s.phase, s.frequency_hz)
            if k in by_key:
                raise AnalysisError(f"{where}: two passive 0 A segments at {s.frequency_hz:g} Hz "
                                    f"{s.phase} (segments {by_key[k].index} and {s.index})")
            by_key[k] = s
    if not by_key:
        labels = sorted({s.controller for s in segments})
        return f"holds no passive 0 A segment (it has: {', '.join(labels)})"
    missing = [k for k in needed if k not in by_key]
    if missing:
        ph, f = missing[0]
        have = ", ".join(f"{k[1]:g} Hz {k[0]}" for k in sorted(by_key))
        return (f"has no passive 0 A segment at {f:g} Hz {ph} ({len(missing)} point(s) missing; "
                f"it has {have})")
    for k, segs in needed.items():
        r = by_key[k]
        for s in segs:
            if (abs(s.dwell_s - r.dwell_s) > 1e-9 or abs(s.eval_s - r.eval_s) > 1e-9):
                return (f"evaluates {k[1]:g} Hz {k[0]} over dwell {r.dwell_s:g} s / last "
                        f"{r.eval_s:g} s, but {s.bag} used {s.dwell_s:g} s / {s.eval_s:g} s")
    return [TransmissibilityRow(REFERENCE_LABEL, by_key[k].phase, by_key[k].frequency_hz,
                                *(by_key[k].T[n] for n in TRANSMISSIBILITIES))
            for k in sorted(needed, key=lambda k: (PHASES.index(k[0]), k[1]))]
