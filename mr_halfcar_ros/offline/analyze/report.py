"""The results of an analysis, assembled from the analysed bags: the transmissibility table
with its reference rows, the J indices (eq. 24-27) in the sweep's order, and the faults that
touched the evaluated segments. write.py writes them, summary.py describes them."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from mr_halfcar_ros.offline.analyze.bag_analysis import BagAnalysis
from mr_halfcar_ros.offline.analyze.errors import AnalysisError
from mr_halfcar_ros.offline.analyze.reference import (
    MEASURED_REFERENCE_LABEL,
    Reference,
    choose_reference,
    point_key,
    segment_rows,
)
from mr_halfcar_ros.offline.analyze.segments import Segment
from mr_halfcar_ros.offline.metrics.iso2631 import comfort_reaction
from mr_halfcar_ros.offline.results import (
    PHASES,
    REFERENCE_LABEL,
    IndexRow,
    TransmissibilityRow,
    compute_indices,
)


@dataclass
class Report:
    analyses: list[BagAnalysis]
    reference: Reference
    reference_bag: BagAnalysis | None      # the --reference bag, if it is not one analysed
    table: list[TransmissibilityRow]
    indices: list[IndexRow]
    roads: list = field(default_factory=list)   # roadsweep.tables.MetricsRow per road segment


def road_rows(segments: list[Segment]) -> list:
    """metrics.csv rows (roadsweep/tables.py) of the road segments, in bag order; the same
    controller x road x class x speed x seed twice is an error."""
    from mr_halfcar_ros.offline.roadsweep.tables import MetricsRow
    seen: dict[tuple, Segment] = {}
    rows = []
    for s in segments:
        r = s.road
        key = (s.controller, r.kind, r.road_class, r.speed, r.seed)
        if key in seen:
            o = seen[key]
            raise AnalysisError(f"{s.controller} on {r.text} appears twice: {o.bag} segment "
                                f"{o.index} and {s.bag} segment {s.index}")
        seen[key] = s
        rows.append(MetricsRow(s.controller, r, dict(s.metrics),
                               comfort_reaction(max(s.metrics[f"av_{p}"] for p in
                                                   ("cg", "front", "rear"))), s.clipped))
    return rows


def assemble(analyses: list[BagAnalysis], ref: BagAnalysis | None, progress: bool) -> Report:
    """The report of `analyses` against the reference (`ref`: the --reference bag, if given).
    Road segments give metrics rows; the bump-train segments the transmissibilities and J."""
    roads = road_rows([s for a in analyses for s in a.segments if not s.road.is_bumps])
    if not roads:
        return _assemble_bumps(analyses, ref, progress)
    # the bump-train part alone (the reference and J know nothing of roads)
    copies = {id(a): dataclasses.replace(a, segments=[s for s in a.segments if s.road.is_bumps])
              for a in [*analyses, *([ref] if ref is not None else [])]}
    bumps = [copies[id(a)] for a in analyses]
    if not any(a.segments for a in bumps):
        return Report(analyses, Reference("none: the bags hold road segments only (no "
                                          "transmissibilities, no J)", [], []), None, [], [],
                      roads)
    report = _assemble_bumps(bumps, copies[id(ref)] if ref is not None else None, progress)
    return dataclasses.replace(report, analyses=analyses, roads=roads,
                               reference_bag=ref if report.reference_bag is not None else None)


def _assemble_bumps(analyses: list[BagAnalysis], ref: BagAnalysis | None, progress: bool
                    ) -> Report:
    all_segs = [s for a in analyses for s in a.segments]
    # (controller, phase, frequency) must be unique over the bags
    owner: dict[tuple, Segment] = {}
    for s in all_segs:
        k = (s.controller,) + point_key(s.phase, s.frequency_hz)
        if k in owner:
            o = owner[k]
            raise AnalysisError(f"{s.controller} at {s.frequency_hz:g} Hz {s.phase} appears "
                                f"twice: {o.bag} segment {o.index} and {s.bag} segment {s.index}")
        owner[k] = s
    reference, relabel = choose_reference(analyses, ref, progress)
    table: list[TransmissibilityRow] = list(reference.rows)
    for s in all_segs:
        if s.controller == REFERENCE_LABEL:
            if not relabel:
                continue                       # these rows are the reference itself
            table += segment_rows([s], MEASURED_REFERENCE_LABEL)
        else:
            table += segment_rows([s])
    indices = _indices(table)
    reference_bag = ref if ref is not None and relabel else None
    return Report(analyses, reference, reference_bag, table, indices)


def _indices(table: list[TransmissibilityRow]) -> list[IndexRow]:
    """compute_indices per controller, against the reference at that controller's frequencies,
    then in the sweep's order (phase, then controller)."""
    ref = {point_key(r.phase, r.frequency_hz): r for r in table if r.controller == REFERENCE_LABEL}
    labels = list(dict.fromkeys(r.controller for r in table))
    out: dict[tuple[str, str], IndexRow] = {}
    for label in labels:
        rows = [r for r in table if r.controller == label]
        sub = [ref[point_key(r.phase, r.frequency_hz)] for r in rows] + (
            rows if label != REFERENCE_LABEL else [])
        try:
            for ir in compute_indices(sub, reference=REFERENCE_LABEL):
                if ir.controller == label:
                    out[(ir.phase, label)] = ir
        except ValueError as exc:
            raise AnalysisError(f"J of {label}: {exc}") from None
    return [out[(ph, lab)] for ph in PHASES for lab in labels if (ph, lab) in out]


def all_bags(report: Report) -> list[BagAnalysis]:
    """The analysed bags, then the --reference bag if it is another one."""
    return list(report.analyses) + ([report.reference_bag] if report.reference_bag else [])


def fault_lines(report: Report) -> list[str]:
    """One line per fault that touched an evaluated segment."""
    out = []
    for a in all_bags(report):
        for f in a.faults:
            if f.segments:
                out.append(f"{a.path.name}: {f.source}: {f.what} (segments "
                           f"{', '.join(map(str, f.segments))})")
        listed = {f"{f.source}: {f.what}" for f in a.faults}
        for s in a.segments:
            out += [f"{a.path.name}: {s.title}: {m}" for m in s.faults if m not in listed]
    return out
