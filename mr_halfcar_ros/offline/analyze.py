"""`mr-halfcar-analyze`: the paper's comfort figures from recorded bags.

    mr-halfcar-analyze BAG [BAG ...] --out DIR [--reference BAG] [--slow] [--recover] [--quiet]

Per bag: the excitation segments come from the segment topic (one message at each segment
start: index, frequency, antiphase, amplitude, dwell, evaluation window); a segment's truth samples
are those stamped in [start, start + dwell) (half a plant period of tolerance at both ends, so
that nanosecond rounding of the stamps does not matter), and it is evaluated over the last
``eval_s * plant_rate`` of them exactly as SPEC.md "Evaluation" defines (sums over the window at the
plant rate, road input at the front wheel: T_vs = sqrt(sum v_s^2 / sum v_rf^2), ...). The window
must be complete: a missing or duplicated sample there is an error, never silently summed over.

The controller label of each segment (``results.controller_label``) comes from the run parameters
stored with the bag (see :func:`load_run_info`), the phase from the segment message.

J indices (eq. 24-27) are relative to the passive 0 A reference (label ``passive_0A``), taken from,
in this order: ``--reference BAG`` (its passive 0 A segments); the analysed bags' own passive 0 A
segments, if they cover every frequency and phase analysed; else the reference curve computed with
the batch engine (``batch.run_batch``) for the same frequencies, phases, dwell, evaluation window,
amplitude and model parameters. summary.md says which. (When the reference is not the bags' own
passive 0 A run, such rows are labelled ``passive_0A_measured`` so that ``passive_0A`` always
names the reference.)

Writes transmissibility.csv and indices.csv (the columns of ``mr-halfcar-sweep``), the same PNG
plots, and summary.md (bags, controllers and parameters, the J table, faults seen in /diagnostics
and in the command stream). Every input is read and checked before anything is written; the
files are written into a temporary directory next to DIR and then moved into place.

Exit status: 0 done (faults, if any, are reported in summary.md and on stdout), 2 bad input
(one ``error: ...`` line on stderr, nothing written).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.offline.bagio import (
    Bag,
    BagError,
    Recoverable,
    TopicInfo,
    VectorSeries,
)
from mr_halfcar_ros.offline.evaluation import TRANSMISSIBILITIES, transmissibility
from mr_halfcar_ros.offline.results import (
    J_COLUMNS,
    PHASES,
    REFERENCE_LABEL,
    T_COLUMNS,
    IndexRow,
    TransmissibilityRow,
    compute_indices,
    controller_label,
    format_index_table,
    out_dir_problem,
    write_indices_csv,
    write_transmissibility_csv,
)
from mr_halfcar_ros.params import (
    ControllerParams,
    ModelParams,
    ParameterError,
    load_controller_params,
    load_model_params,
)
from mr_halfcar_ros.signals import GroundTruth

MEASURED_REFERENCE_LABEL = REFERENCE_LABEL + "_measured"
FREQ_ATOL = 1e-6


class AnalysisError(Exception):
    """Input that cannot be analysed: reported as one `error: ...` line, exit 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # type: ignore[override]
        raise AnalysisError(message)


# --- run parameters ------------------------------------------------------------------------

CUSTOM_RUN_PARAMS = "mr_halfcar.run_params"      # recorder: latest --params-file set per node


@dataclass
class ControllerSetting:
    """A controller parameter set, published after the sample stamped `t` (ns): it governs the
    samples stamped after `t` (the recorder stamps a headerless run_params message with the
    latest sample stamp it has written)."""
    t: int
    params: ControllerParams
    node: str

    @property
    def label(self) -> str:
        return controller_label(self.params.algorithm, self.params.passive_current)


@dataclass
class RunInfo:
    """The run parameters stored with a bag: the nodes' parameters as published on the
    run_params topic (each message a --params-file mapping {node: {ros__parameters: {...}}}),
    or, without that topic, the recorder's copy of the latest set in the metadata's custom_data.
    `plan`: segment index -> controller parameters, if the bag's metadata holds the run plan of
    mr-halfcar-run (custom data mr_halfcar.plan / mr_halfcar.controllers), as a cross-check."""
    source: str
    controllers: list[ControllerSetting]
    plant: dict
    model: ModelParams
    model_source: str
    notes: list[str] = field(default_factory=list)
    plan: dict[int, ControllerParams] = field(default_factory=dict)

    def controller_for(self, start: int, last: int
                       ) -> tuple[ControllerSetting, list[ControllerSetting]]:
        """The setting in force for a segment whose samples are stamped start .. last, and any
        that replaced it before its last sample. A set stamped `start` counts as in force: it was
        published with the segment's announcement, before its first command."""
        before = [c for c in self.controllers if c.t <= start]
        current = before[-1] if before else self.controllers[0]
        changed = []
        for c in self.controllers:
            if start < c.t < last and c.params != (changed[-1] if changed else current).params:
                changed.append(c)
        return current, changed


def _params_documents(text: str, where: str) -> dict[str, dict]:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise AnalysisError(f"{where}: run parameters are not valid YAML: "
                            f"{str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise AnalysisError(f"{where}: run parameters are not a --params-file mapping")
    out = {}
    for node, body in data.items():
        if isinstance(body, dict) and isinstance(body.get("ros__parameters"), dict):
            out[str(node)] = body["ros__parameters"]
    return out


def _controller_params(values: dict, where: str) -> ControllerParams:
    known = set(ControllerParams.__dataclass_fields__)
    try:
        return load_controller_params(overrides={k: v for k, v in values.items() if k in known})
    except ParameterError as exc:
        raise AnalysisError(f"{where}: stored controller parameters: {exc}") from None


def _model(plant: dict, where: str) -> tuple[ModelParams, str, list[str]]:
    model_file = str(plant.get("model_file") or "")
    if not model_file:
        return load_model_params(), "the paper's model (msg_configs/model.yaml; model_file '')", []
    if not Path(model_file).is_file():
        return (load_model_params(), "package defaults (msg_configs/model.yaml)",
                [f"the run's model_file {model_file} is not readable here: the package's "
                 f"model was used for the analysis (plant rate, current range, batch reference)"])
    try:
        return load_model_params(model_file), f"model_file {model_file}", []
    except ParameterError as exc:
        raise AnalysisError(f"{where}: model_file {model_file}: {exc}") from None


def load_run_info(bag: Bag, to_sample_time) -> RunInfo:
    """The run parameters of `bag` (see RunInfo); `to_sample_time` maps bag time to sample time."""
    topic = load_contract()["run_params"].name
    docs: list[tuple[int, str, dict]] = []
    if topic in bag.topics:
        source = f"topic {topic}"
        for t, msg in bag.read_messages(topic):
            for node, values in _params_documents(msg.data, f"{bag.path}: {topic}").items():
                docs.append((int(to_sample_time(t)), node, values))
    if not docs and CUSTOM_RUN_PARAMS in bag.custom_data:
        source = f"metadata.yaml custom_data {CUSTOM_RUN_PARAMS} (latest set only)"
        for node, values in _params_documents(bag.custom_data[CUSTOM_RUN_PARAMS],
                                              f"{bag.path}: custom_data").items():
            docs.append((-(2 ** 62), node, values))
    where = f"{bag.path}: {source}" if docs else str(bag.path)
    controllers: list[ControllerSetting] = []
    for t, node, v in docs:
        if "algorithm" in v:
            c = ControllerSetting(t, _controller_params(v, where), node)
            # a parameter change arrives as one message per parameter, all at one stamp: only
            # the last set at a stamp is ever in force
            if controllers and controllers[-1].t == t and controllers[-1].node == node:
                controllers[-1] = c
            else:
                controllers.append(c)
    plants = [v for _, _, v in docs if "dwell" in v or "frequencies" in v]
    if not controllers:
        raise AnalysisError(f"{bag.path}: no controller parameters stored with the bag (no "
                            f"{topic} message from a controller, no custom_data "
                            f"{CUSTOM_RUN_PARAMS}): the controller of its segments is unknown")
    controllers.sort(key=lambda c: c.t)
    plant = plants[-1] if plants else {}
    model, msrc, notes = _model(plant, where)
    if not plants:
        notes.append("no plant parameters stored: the package's model was assumed")
    return RunInfo(source, controllers, plant, model, msrc, notes, _plan(bag))


def _plan(bag: Bag) -> dict[int, ControllerParams]:
    """mr-halfcar-run's plan (custom data), segment index -> controller parameters; {} if absent
    or unreadable (it is only a cross-check)."""
    custom = bag.custom_data
    try:
        plan = yaml.safe_load(custom.get("mr_halfcar.plan", "") or "null")
        configs = yaml.safe_load(custom.get("mr_halfcar.controllers", "") or "null")
        if not isinstance(plan, list) or not isinstance(configs, dict):
            return {}
        return {int(p["index"]): _controller_params(configs[p["controller"]], "plan")
                for p in plan}
    except (yaml.YAMLError, KeyError, TypeError, ValueError, AnalysisError):
        return {}


# --- segments --------------------------------------------------------------------------------

@dataclass
class Segment:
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
    T: dict[str, float]
    faults: list[str] = field(default_factory=list)

    @property
    def title(self) -> str:
        return f"segment {self.index} ({self.controller}, {self.frequency_hz:g} Hz {self.phase})"


@dataclass
class Fault:
    source: str            # e.g. "/diagnostics controller" or "current_cmd"
    what: str
    segments: list[int]


@dataclass
class BagAnalysis:
    path: Path
    storage: str
    size_bytes: int
    topics: dict[str, TopicInfo]
    run: RunInfo
    segments: list[Segment]
    skipped: list[str]
    faults: list[Fault]
    truncated: Recoverable | None
    decode: str
    truth_messages: int
    read_seconds: float


# keys of diagnostics values that count faults (whole words of the key): a non-zero increase,
# or "true", during a segment is reported for that segment. Not "saturated": a semi-active
# command at 0 A or i_max is normal operation, not a fault.
_FAULT_WORDS = {"clip", "clips", "clipped", "clipping", "miss", "missed", "misses", "overrun",
                "overruns", "fallback", "fallbacks", "drop", "drops", "dropped", "late", "timeout",
                "timeouts", "lost", "error", "errors", "fault", "faults", "stale", "skipped",
                "nan", "invalid", "rejected", "resets", "unsafe", "failsafe"}
_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def _fault_key(key: str) -> bool:
    return any(tok in _FAULT_WORDS for tok in re.split(r"[^a-z0-9]+", key.lower()) if tok)


def _level(v: Any) -> int:
    if isinstance(v, (bytes, bytearray)):
        return v[0] if v else 0
    return int(v)


class _Timeline:
    """Bag time -> sample time (the stamp of the latest truth sample recorded by then), and
    which segments overlap an interval of sample time."""

    def __init__(self, truth: VectorSeries, spans: Sequence[tuple[int, int, int]]):
        self.log = truth.log_time
        self.stamp = truth.stamp
        self.spans = spans                      # (index, start, end), sample time

    def sample_time(self, t_log: int) -> int:
        if self.log.size == 0:
            return int(t_log)
        k = int(np.searchsorted(self.log, t_log, side="right")) - 1
        return int(self.stamp[k]) if k >= 0 else int(self.stamp[0]) - 1

    def overlapping(self, t0: int, t1: int) -> list[int]:
        """Segments with samples in (t0, t1] (sample time)."""
        return [i for i, a, b in self.spans if a <= t1 and t0 < b]


def _diagnostic_faults(bag: Bag, topic: str, tl: _Timeline) -> list[Fault]:
    """Faults reported on /diagnostics: any status above OK, any fault counter that grew (or a
    fault flag that is true), attributed to the segments overlapping the interval since the
    previous diagnostics message."""
    if topic not in bag.topics:
        return []
    faults: dict[tuple[str, str], Fault] = {}
    last: dict[tuple[str, str], float] = {}
    prev_t: dict[str, int] = {}
    for t_log, msg in bag.read_messages(topic):
        t = tl.sample_time(t_log)
        for st in getattr(msg, "status", []):
            name = str(st.name)
            level = _level(st.level)
            segs = tl.overlapping(prev_t.get(name, -(2 ** 62)), t)
            prev_t[name] = t
            if level >= 1:
                key = (name, f"level {_LEVELS.get(level, level)}: {st.message}")
                f = faults.setdefault(key, Fault(f"/diagnostics {name}", key[1], []))
                f.segments += [s for s in segs if s not in f.segments]
            for kv in st.values:
                k, v = str(kv.key), str(kv.value).strip()
                if not _fault_key(k):
                    continue
                if v.lower() in ("true", "yes"):
                    inc = 1.0
                else:
                    try:
                        x = float(v)
                    except ValueError:
                        continue
                    if not math.isfinite(x):
                        continue
                    before = last.get((name, k), 0.0)
                    inc = x - before if x >= before else x        # a counter, or a reset one
                    last[(name, k)] = x
                if inc > 0:
                    f = faults.setdefault((name, k), Fault(f"/diagnostics {name}", k, []))
                    f.segments += [s for s in segs if s not in f.segments]
    out = []
    for (name, k), f in faults.items():
        if (name, k) in last:
            f.what = f"{k} = {last[(name, k)]:g} at the end of the recording"
        elif not f.what.startswith("level"):
            f.what = f"{k} was true"
        out.append(f)
    return out


def _segment_messages(bag: Bag, seg: VectorSeries) -> list[tuple[int, list[float]]]:
    if len(seg) == 0:
        raise AnalysisError(f"{bag.path}: the segment topic has no messages: nothing to evaluate")
    order = np.argsort(seg.stamp, kind="stable")
    return [(int(seg.stamp[k]), [float(x) for x in seg.values[k]]) for k in order]


def _split(bag: Bag, run: RunInfo, truth: VectorSeries, announced: list[tuple[int, list[float]]],
           recover: bool) -> tuple[list[Segment], list[str], list[tuple[int, int, int]]]:
    rate = run.model.timing.plant_rate_hz
    dt_ns = 1e9 / rate
    stamps = truth.stamp
    srt = np.argsort(stamps, kind="stable")
    stamps_sorted = stamps[srt]
    dup = np.flatnonzero(np.diff(stamps_sorted) == 0)
    if dup.size:
        raise AnalysisError(f"{bag.path}: duplicate ground-truth stamp {stamps_sorted[dup[0]]} ns "
                            f"({dup.size} duplicates)")
    col = {n: truth.names.index(n) for n in ("v_s", "w_s", "a_s", "eps_s", "v_rf", "a_rf")}
    segments, skipped, spans, seen = [], [], [], set()
    for k, (start, vec) in enumerate(announced):
        index, freq, anti, amp, dwell, eval_s = vec
        idx = int(round(index))
        where = f"{bag.path}: segment {idx}"
        if idx in seen:
            raise AnalysisError(f"{where}: announced twice on the segment topic")
        seen.add(idx)
        if not (all(math.isfinite(x) for x in vec) and freq > 0 and dwell > 0
                and 0 < eval_s <= dwell and anti in (0.0, 1.0) and amp > 0):
            raise AnalysisError(f"{where}: invalid segment message {vec} (index, frequency_hz, "
                                f"antiphase, amplitude, dwell_s, eval_s)")
        freq = round(freq, 9)
        phase = "anti" if anti == 1.0 else "in"
        n_exp = int(round(dwell * rate))
        m = int(round(eval_s * rate))
        end = start + int(round(dwell * 1e9))
        if k + 1 < len(announced) and announced[k + 1][0] < end - dt_ns / 2:
            raise AnalysisError(f"{where}: the next segment starts "
                                f"{(end - announced[k + 1][0]) / 1e9:.3f} s before this one's "
                                f"{dwell:g} s dwell ends")
        setting, changed = run.controller_for(start, end - int(round(dt_ns)))
        label = setting.label
        spans.append((idx, start, end))
        lo = np.searchsorted(stamps_sorted, start - dt_ns / 2, side="left")
        hi = np.searchsorted(stamps_sorted, end - dt_ns / 2, side="left")
        w_lo = np.searchsorted(stamps_sorted, end - m * dt_ns - dt_ns / 2, side="left")
        n_seg, n_win = int(hi - lo), int(hi - w_lo)
        title = f"segment {idx} ({label}, {freq:g} Hz {phase})"
        if n_win < m:
            if recover:
                skipped.append(f"{title}: {n_win} of the {m} samples of its evaluation window")
                continue
            hint = "; rerun with --recover to skip it" if k == len(announced) - 1 else ""
            raise AnalysisError(f"{where} ({label}, {freq:g} Hz {phase}) is too short to "
                                f"evaluate: {n_win} of the {m} ground-truth samples its last "
                                f"{eval_s:g} s need{hint}")
        if n_win > m:
            raise AnalysisError(f"{where}: {n_win} ground-truth samples in a window of {m}: the "
                                f"stamps are not at the plant rate of {rate:g} Hz")
        rows = truth.values[srt[w_lo:hi]]
        T = {name: float(transmissibility(rows[:, col[b]], rows[:, col[r]]))
             for name, (b, r) in TRANSMISSIBILITIES.items()}
        if not all(math.isfinite(v) for v in T.values()):
            raise AnalysisError(f"{where}: transmissibility is not finite ({T}); is the road "
                                f"input zero over the evaluation window?")
        s = Segment(str(bag.path), idx, label, setting.params, phase, freq, amp, dwell, eval_s,
                    start, n_exp, n_seg, n_win, T)
        if n_seg < n_exp:
            s.faults.append(f"{n_exp - n_seg} of its {n_exp} ground-truth samples missing "
                            f"(before the evaluation window)")
        for c in changed:
            s.faults.append(f"controller parameters changed during the segment, at "
                            f"{(c.t - start) / 1e9:.3f} s (to {c.label})")
        planned = run.plan.get(idx)
        if planned is not None and planned != setting.params:
            plabel = controller_label(planned.algorithm, planned.passive_current)
            diff = [k for k in ControllerParams.__dataclass_fields__
                    if getattr(planned, k) != getattr(setting.params, k)]
            s.faults.append(f"the run plan in the metadata has other controller parameters for "
                            f"this segment ({plabel}; differ: {', '.join(diff)}) than the "
                            f"controller published ({label})")
        segments.append(s)
    return segments, skipped, spans


def analyze_bag(path: str | Path, *, slow: bool = False, recover: bool = False,
                progress: bool = False) -> BagAnalysis:
    """Read, split and evaluate one bag (raises BagError / AnalysisError on bad input)."""
    contract = load_contract()
    t_truth, t_seg, t_cmd, t_diag = (contract[k] for k in ("truth", "segment", "current_cmd",
                                                           "diagnostics"))
    with Bag(path, recover=recover) as bag:
        bag.require(t_truth.name, t_truth.type)
        bag.require(t_seg.name, t_seg.type)
        bar = _Bar(f"reading {bag.path.name}", bag.size_bytes) if progress else None
        t0 = time.perf_counter()
        try:
            truth = bag.read_vectors(t_truth.name, GroundTruth.names(), slow=slow,
                                     progress=bar.update if bar else None)
        finally:
            if bar:
                bar.close()
        read_s = time.perf_counter() - t0
        if len(truth) == 0:
            raise AnalysisError(f"{bag.path}: the ground-truth topic {t_truth.name} has no messages")
        announced = _segment_messages(bag, bag.read_vectors(t_seg.name, t_seg.names, slow=slow))
        pre = _Timeline(truth, [])
        run = load_run_info(bag, pre.sample_time)
        segments, skipped, spans = _split(bag, run, truth, announced, recover)
        if not segments:
            raise AnalysisError(f"{bag.path}: no segment could be evaluated" +
                                (f" ({'; '.join(skipped)})" if skipped else ""))
        tl = _Timeline(truth, spans)
        faults = _diagnostic_faults(bag, t_diag.name, tl)
        if t_cmd.name in bag.topics:
            cmd = bag.read_vectors(t_cmd.name, t_cmd.names, slow=slow)
            i_max = run.model.bouc_wen.i_max
            v = cmd.values
            bad = ~np.isfinite(v) | (v < 0.0) | (v > i_max)
            rows = np.flatnonzero(bad.any(axis=1))
            if rows.size:
                segs = sorted({i for r in rows for i in tl.overlapping(int(cmd.stamp[r]) - 1,
                                                                       int(cmd.stamp[r]))})
                faults.append(Fault(t_cmd.name, f"{int(bad.sum())} current commands outside "
                                                f"[0, {i_max:g}] A or not finite (the plant clips "
                                                f"them)", segs))
        for f in faults:
            for s in segments:
                if s.index in f.segments:
                    s.faults.append(f"{f.source}: {f.what}")
        decode = truth.path if truth.path == "slow" else (
            f"fast ({truth.n_fallback} per-message fallbacks)" if truth.n_fallback else "fast")
        return BagAnalysis(bag.path, bag.layout.kind, bag.size_bytes, dict(bag.topics), run,
                           segments, skipped, faults, bag.truncated, decode, len(truth), read_s)


class _Bar:
    def __init__(self, desc: str, total: int):
        from tqdm import tqdm
        self.bar = tqdm(total=total, desc=desc, unit="B", unit_scale=True, leave=False,
                        file=sys.stderr, mininterval=0.2)
        self.done = 0

    def update(self, done: int, total: int) -> None:
        self.bar.total = total
        self.bar.update(done - self.done)
        self.done = done

    def close(self) -> None:
        self.bar.close()


# --- reference -------------------------------------------------------------------------------

def _key(phase: str, f: float) -> tuple[str, float]:
    return phase, round(f, 6)


def _rows(segments: Sequence[Segment], label: str | None = None) -> list[TransmissibilityRow]:
    return [TransmissibilityRow(label or s.controller, s.phase, s.frequency_hz,
                                *(s.T[n] for n in TRANSMISSIBILITIES)) for s in segments]


@dataclass
class Reference:
    description: str
    segments: list[Segment]           # measured reference segments, or
    rows: list[TransmissibilityRow]   # the reference rows


def _batch_reference(needed: dict[tuple[str, float], list[Segment]],
                     runs: dict[str, RunInfo], progress: bool) -> Reference:
    from mr_halfcar_ros.offline.batch import Scenario, run_batch
    groups: dict[tuple, list[tuple[str, float]]] = {}
    models: dict[tuple, ModelParams] = {}
    for key, segs in needed.items():
        gk = None
        for s in segs:
            mp = runs[s.bag].model
            mp = dataclasses.replace(mp, road=dataclasses.replace(mp.road, amplitude=s.amplitude))
            g = (s.dwell_s, s.eval_s, repr(mp))
            if gk is not None and g != gk:
                raise AnalysisError(
                    f"the passive 0 A reference at {key[1]:g} Hz {key[0]} would differ between the "
                    f"bags (dwell, evaluation window, amplitude or model parameters differ): give "
                    f"--reference or analyse them separately")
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
    desc = ("computed with the batch engine (mr_halfcar_ros.offline.batch.run_batch, passive 0 A, both "
            "dampers at i = 0) for the bags' frequencies, phases, dwell, evaluation window, "
            "amplitude and stored model parameters: " + "; ".join(parts) +
            ". No reference bag was given and the bags hold no complete passive 0 A run.")
    return Reference(desc, [], rows)


def _measured_reference(segments: Sequence[Segment], needed: dict[tuple[str, float], list[Segment]],
                        where: str) -> list[TransmissibilityRow] | str:
    """The reference rows at the needed points, or the reason they are not there."""
    by_key: dict[tuple[str, float], Segment] = {}
    for s in segments:
        if s.controller == REFERENCE_LABEL:
            k = _key(s.phase, s.frequency_hz)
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


# --- the run --------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mr-halfcar-analyze",
                description="Transmissibilities (eq. 20-23) and quality indices J (eq. 24-27, "
                            "relative to the passive 0 A reference) from recorded bags.")
    p.add_argument("bags", nargs="+", metavar="BAG",
                   help="rosbag2 directory (or bare .mcap/.db3 file) recorded from the graph")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--reference", metavar="BAG",
                   help="bag with the passive 0 A reference run (default: the bags' own passive "
                        "0 A segments, else computed with the batch engine)")
    p.add_argument("--slow", action="store_true",
                   help="decode with rosbags' deserializer message by message (the fast bulk "
                        "decoder is the default; both give identical arrays)")
    p.add_argument("--recover", action="store_true",
                   help="analyse what is recoverable: the complete chunks of a truncated bag; "
                        "segments too short to evaluate are skipped and listed")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:       # --help
            return int(exc.code or 0)
        out = Path(args.out)
        if problem := out_dir_problem(out):
            raise AnalysisError(problem)
        progress = not args.quiet
        paths = list(dict.fromkeys(Path(b).resolve() for b in args.bags))
        analyses: list[BagAnalysis] = []
        for p in paths:
            a = analyze_bag(p, slow=args.slow, recover=args.recover, progress=progress)
            analyses.append(a)
            if progress:
                rate = a.truth_messages / a.read_seconds if a.read_seconds > 0 else float("inf")
                print(f"{a.path}: {len(a.segments)} segment(s), {a.truth_messages} truth messages "
                      f"decoded in {a.read_seconds:.2f} s ({rate:,.0f} msg/s, {a.decode})",
                      file=sys.stderr)
        ref_analysis = None
        if args.reference:
            rp = Path(args.reference).resolve()
            ref_analysis = next((a for a in analyses if a.path == rp), None)
            if ref_analysis is None:
                try:
                    ref_analysis = analyze_bag(rp, slow=args.slow, recover=args.recover,
                                               progress=progress)
                except (BagError, AnalysisError) as exc:
                    raise AnalysisError(f"--reference: {exc}") from None
        report = _assemble(analyses, ref_analysis, progress)
    except (AnalysisError, BagError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except ParameterError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2

    try:
        written = _publish(out, report)
    except OSError as exc:
        print(f"error: writing results to {out}: {exc}", file=sys.stderr)
        return 2
    print(format_index_table(report.indices))
    print("J < 1: better than passive 0 A. Heave: J_vs, J_as (in); pitch: J_ws, J_es (anti).")
    print(f"reference: {report.reference.description}")
    lines = fault_lines(report)
    if lines:
        print(f"WARNING: faults seen during the evaluated segments (details in {out / 'summary.md'}):")
        for line in lines:
            print(f"  {line}")
    for a in report.analyses:
        if a.truncated:
            print(f"NOTE: {a.path.name} was truncated; analysed what it holds: "
                  f"{a.truncated.what()}")
        for s in a.skipped:
            print(f"NOTE: {a.path.name}: skipped {s}")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def fault_lines(report: Report) -> list[str]:
    """One line per fault that touched an evaluated segment."""
    out = []
    for a in _all_bags(report):
        for f in a.faults:
            if f.segments:
                out.append(f"{a.path.name}: {f.source}: {f.what} (segments "
                           f"{', '.join(map(str, f.segments))})")
        listed = {f"{f.source}: {f.what}" for f in a.faults}
        for s in a.segments:
            out += [f"{a.path.name}: {s.title}: {m}" for m in s.faults if m not in listed]
    return out


def _all_bags(report: Report) -> list[BagAnalysis]:
    return list(report.analyses) + ([report.reference_bag] if report.reference_bag else [])


def _one_line(exc: Exception) -> str:
    text = str(exc).strip() or type(exc).__name__
    return " ".join(text.split())


@dataclass
class Report:
    analyses: list[BagAnalysis]
    reference: Reference
    reference_bag: BagAnalysis | None
    table: list[TransmissibilityRow]
    indices: list[IndexRow]


def _assemble(analyses: list[BagAnalysis], ref: BagAnalysis | None, progress: bool) -> Report:
    all_segs = [s for a in analyses for s in a.segments]
    # (controller, phase, frequency) must be unique over the bags
    owner: dict[tuple, Segment] = {}
    for s in all_segs:
        k = (s.controller,) + _key(s.phase, s.frequency_hz)
        if k in owner:
            o = owner[k]
            raise AnalysisError(f"{s.controller} at {s.frequency_hz:g} Hz {s.phase} appears twice: "
                                f"{o.bag} segment {o.index} and {s.bag} segment {s.index}")
        owner[k] = s
    others = [s for s in all_segs if s.controller != REFERENCE_LABEL]
    own_ref = [s for s in all_segs if s.controller == REFERENCE_LABEL]
    needed: dict[tuple[str, float], list[Segment]] = {}
    for s in (others or own_ref):
        needed.setdefault(_key(s.phase, s.frequency_hz), []).append(s)
    runs = {s.bag: a.run for a in analyses for s in a.segments}
    relabel = False
    if ref is not None:
        got = _measured_reference(ref.segments, needed, str(ref.path))
        if isinstance(got, str):
            raise AnalysisError(f"--reference {ref.path} {got}")
        reference = Reference(f"measured: the passive 0 A segments of --reference {ref.path}",
                              ref.segments, got)
        relabel = all(ref is not a for a in analyses)
    else:
        got = _measured_reference(own_ref, needed, "the analysed bags") if own_ref else "none"
        if isinstance(got, list):
            bags = sorted({s.bag for s in own_ref})
            reference = Reference(f"measured: the passive 0 A segments of {', '.join(bags)}",
                                  own_ref, got)
        else:
            reference = _batch_reference(needed, runs, progress)
            relabel = True
    table: list[TransmissibilityRow] = list(reference.rows)
    for s in all_segs:
        if s.controller == REFERENCE_LABEL:
            if not relabel:
                continue                       # these rows are the reference itself
            table += _rows([s], MEASURED_REFERENCE_LABEL)
        else:
            table += _rows([s])
    indices = _indices(table)
    return Report(analyses, reference, ref if ref is not None and relabel else None, table, indices)


def _indices(table: list[TransmissibilityRow]) -> list[IndexRow]:
    """compute_indices per controller, against the reference at that controller's frequencies,
    then in the sweep's order (phase, then controller)."""
    ref = {_key(r.phase, r.frequency_hz): r for r in table if r.controller == REFERENCE_LABEL}
    labels = list(dict.fromkeys(r.controller for r in table))
    out: dict[tuple[str, str], IndexRow] = {}
    for label in labels:
        rows = [r for r in table if r.controller == label]
        sub = [ref[_key(r.phase, r.frequency_hz)] for r in rows] + (
            rows if label != REFERENCE_LABEL else [])
        try:
            for ir in compute_indices(sub, reference=REFERENCE_LABEL):
                if ir.controller == label:
                    out[(ir.phase, label)] = ir
        except ValueError as exc:
            raise AnalysisError(f"J of {label}: {exc}") from None
    return [out[(ph, lab)] for ph in PHASES for lab in labels if (ph, lab) in out]


# --- writing -------------------------------------------------------------------------------

def _publish(out: Path, report: Report) -> list[Path]:
    """Write everything into a temporary directory beside `out`, then move it into place."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        from mr_halfcar_ros.offline.plots import plot_indices, plot_transmissibilities
        files = [write_transmissibility_csv(tmp / "transmissibility.csv", report.table),
                 write_indices_csv(tmp / "indices.csv", report.indices)]
        files += plot_transmissibilities(report.table, tmp)
        files.append(plot_indices(report.indices, tmp))
        (tmp / "summary.md").write_text(summary_markdown(report))
        files.append(tmp / "summary.md")
        names = [f.name for f in files]
        if not out.exists():
            os.rename(tmp, out)
        else:
            for name in names:
                os.replace(tmp / name, out / name)
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / n for n in names]


_SHOWN_PARAMS = {"passive": ("passive_current",), "skyhook": ("g_f", "g_r"),
                 "skyhook2d_heave": ("s_vs", "s_F"), "skyhook2d_pitch": ("s_ws", "s_F"),
                 "mixed_fxlms": ("g_f", "fxlms_taps", "fxlms_mu", "fxlms_leakage", "fxlms_zeta",
                                 "c_avg")}


def _params_text(cp: ControllerParams) -> str:
    shown = ", ".join(f"{k} = {getattr(cp, k):g}" for k in _SHOWN_PARAMS.get(cp.algorithm, ()))
    sensing = "ideal sensing" if cp.ideal_sensing else (
        f"sensor-based estimator (f_hp = {cp.estimator_f_hp:g} Hz, f_obs = {cp.estimator_f_obs:g} Hz)")
    return f"{cp.algorithm}: {shown}; {sensing}" if shown else f"{cp.algorithm}; {sensing}"


def summary_markdown(report: Report) -> str:
    L: list[str] = ["# mr-halfcar-analyze summary", ""]
    L += ["## Bags", "",
          "| bag | storage | size | truth msgs | segments | decoding |",
          "|---|---|--:|--:|--:|---|"]
    bags = _all_bags(report)
    for a in bags:
        role = " (reference)" if a is report.reference_bag else ""
        L.append(f"| `{a.path}`{role} | {a.storage} | {a.size_bytes / 1e6:.2f} MB | "
                 f"{a.truth_messages} | {len(a.segments)} | {a.decode} |")
    L.append("")
    for a in bags:
        L += [f"### `{a.path.name}`", ""]
        labels = {}
        for s in a.segments:
            labels.setdefault(s.controller, s.params)
        for label, cp in labels.items():
            L.append(f"- controller `{label}`: {_params_text(cp)}")
        L.append(f"- model parameters: {a.run.model_source}; plant rate "
                 f"{a.run.model.timing.plant_rate_hz:g} Hz, control rate "
                 f"{a.run.model.timing.control_rate_hz:g} Hz, amplitude "
                 f"{a.run.model.road.amplitude:g} m/s")
        plant = a.run.plant
        if plant:
            # (the program itself, dwell and window, is what the segment messages say)
            keys = ("mode", "fallback", "failsafe_current", "command_timeout", "model_file")
            L.append("- plant: " + ", ".join(
                f"{k} = {plant[k]!r}" if isinstance(plant[k], str) else f"{k} = {plant[k]}"
                for k in keys if k in plant))
        L.append(f"- run parameters from {a.run.source}")
        for note in a.run.notes:
            L.append(f"- **note**: {note}")
        if a.truncated:
            L.append(f"- **truncated**: {a.truncated.file} was cut off at byte "
                     f"{a.truncated.complete_bytes} of {a.truncated.size}; analysed what it holds: "
                     f"{a.truncated.what()}")
        for s in a.skipped:
            L.append(f"- **skipped** {s}")
        L.append("")
    L += ["## Segments", "",
          "| bag | # | controller | phase | f [Hz] | dwell [s] | eval [s] | samples | "
          "T_vs | T_ws | T_as | T_es | faults |",
          "|---|--:|---|---|--:|--:|--:|--:|--:|--:|--:|--:|---|"]
    for a in bags:
        for s in a.segments:
            L.append(f"| {a.path.name} | {s.index} | {s.controller} | {s.phase} | "
                     f"{s.frequency_hz:g} | {s.dwell_s:g} | {s.eval_s:g} | "
                     f"{s.n_samples}/{s.n_expected} | " +
                     " | ".join(f"{s.T[n]:.4f}" for n in TRANSMISSIBILITIES) + " | " +
                     ("; ".join(s.faults) if s.faults else "none") + " |")
    L += ["", "## Reference", "", f"passive 0 A (`{REFERENCE_LABEL}`): {report.reference.description}",
          ""]
    L += ["## Quality indices", "",
          "J < 1 is better than the passive 0 A reference. Heave indices (J_vs, J_as) are the "
          "paper's for in-phase excitation, pitch indices (J_ws, J_es) for antiphase.", "",
          format_index_table(report.indices), ""]
    L += ["## Faults", "",
          "Seen in /diagnostics (any status above OK; clipped commands, missed periods, command "
          "timeouts, dropped samples, late commands, fallback) and in the data (commands outside "
          "the current range, missing truth samples, parameter changes mid-segment). The numbers "
          "above were computed over these segments as recorded: judge them accordingly.", ""]
    lines = fault_lines(report)
    L += [f"- {line}" for line in lines] or [
        "None during the evaluated segments."]
    outside = [(a, f) for a in _all_bags(report) for f in a.faults if not f.segments]
    if outside:
        L += ["", "Outside the evaluated segments (start-up, between or after segments; they do "
                  "not touch the numbers):", ""]
        L += [f"- {a.path.name}: {f.source}: {f.what}" for a, f in outside]
    L += ["", "## Files", "",
          "`transmissibility.csv` (" + ",".join(T_COLUMNS) + "), `indices.csv` (" +
          ",".join(J_COLUMNS) + "): the columns of `mr-halfcar-sweep`; "
          "`transmissibility_<phase>.png`, `indices.png`.", ""]
    return "\n".join(L)


if __name__ == "__main__":
    sys.exit(main())
