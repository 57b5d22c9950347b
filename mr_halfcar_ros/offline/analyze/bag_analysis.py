"""One bag analysed: read its truth and segment topics, learn its run, split and evaluate its
segments, and collect the faults seen while it was recorded."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.offline.analyze.errors import AnalysisError
from mr_halfcar_ros.offline.analyze.faults import (
    Fault,
    attach,
    command_faults,
    diagnostic_faults,
)
from mr_halfcar_ros.offline.analyze.loss import command_window_loss, recorder_loss_faults
from mr_halfcar_ros.offline.analyze.road_metrics import count_clipped
from mr_halfcar_ros.offline.analyze.runinfo import RunInfo, load_run_info
from mr_halfcar_ros.offline.analyze.segments import Segment, segment_messages, split_segments
from mr_halfcar_ros.offline.analyze.timeline import Timeline
from mr_halfcar_ros.offline.bagio import Bag, Recoverable, TopicInfo
from mr_halfcar_ros.signals import GroundTruth


@dataclass
class BagAnalysis:
    """What one bag gave: its evaluated segments, the ones skipped (--recover), its faults, and
    how it was read (for summary.md)."""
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
            raise AnalysisError(f"{bag.path}: the ground-truth topic {t_truth.name} has no "
                                f"messages")
        # the bag's own names: one of before the road fields has six (segments.py)
        announced = segment_messages(bag, bag.read_vectors(t_seg.name, slow=slow))
        run = load_run_info(bag, Timeline(truth, []).sample_time)
        segments, skipped, spans = split_segments(bag, run, truth, announced, recover)
        if not segments:
            raise AnalysisError(f"{bag.path}: no segment could be evaluated" +
                                (f" ({'; '.join(skipped)})" if skipped else ""))
        tl = Timeline(truth, spans)
        faults = diagnostic_faults(bag, t_diag.name, tl, run.namespace)
        faults += command_faults(bag, t_cmd.name, t_cmd.names, run.model.bouc_wen.i_max, tl,
                                 slow=slow)
        faults += recorder_loss_faults(bag, segments)
        attach(faults, segments)
        command_window_loss(bag, t_cmd.name, t_cmd.names, segments,
                            run.model.timing.control_every, run.model.timing.plant_rate_hz,
                            slow=slow)
        if t_cmd.name in bag.topics and any(not s.road.is_bumps for s in segments):
            cmds = bag.read_vectors(t_cmd.name, t_cmd.names, slow=slow)
            count_clipped(cmds.stamp, cmds.values, segments, run.model.bouc_wen.i_max,
                          run.model.timing.plant_rate_hz)
        decode = truth.path if truth.path == "slow" else (
            f"fast ({truth.n_fallback} per-message fallbacks)" if truth.n_fallback else "fast")
        return BagAnalysis(bag.path, bag.layout.kind, bag.size_bytes, dict(bag.topics), run,
                           segments, skipped, faults, bag.truncated, decode, len(truth), read_s)


class _Bar:
    """A tqdm byte progress bar on stderr, fed by the bag reader's (done, total) callback."""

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
