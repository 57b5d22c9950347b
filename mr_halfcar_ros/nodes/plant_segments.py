"""The plant node's segments (nodes/plant_node.py): a segment's start (the plant reset to rest
on its road: a bump train of its frequency and phase, or the `road` parameters' road; the sensor
noise restarting; the running sums of the evaluation window zeroed; the announcement on the
segment topic) and its end (the transmissibilities from the running sums, as the batch engine's
offline/evaluation.py: one result row). Functions of the node, run on the scheduler's ANNOUNCE
and END_SEGMENT actions (nodes/scheduler.py)."""
from __future__ import annotations

from typing import Any

import numpy as np

from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.model.roadspec import track_road
from mr_halfcar_ros.nodes import road_params
from mr_halfcar_ros.nodes.scheduler import Action
from mr_halfcar_ros.offline.evaluation import SIGNALS, transmissibilities_from_sums


def announce(node: Any, a: Action) -> None:
    """Segment a.segment from rest; announce it."""
    seg = node.program[a.segment]
    if node.on_segment_start is not None:
        node.on_segment_start(seg)
    # from rest; the sensor noise stream restarts too (stream 0 = batch Scenario's default
    # seed: every segment, and so every controller, meets the same noise)
    # the `road` parameter drives every segment of a program that does not name its own
    road = seg.road if seg.road is not None else road_params.road_spec(
        lambda n: node.get_parameter(n).value)
    node.seg_road = road
    node.sim.reset(BumpTrain([seg.frequency_hz], [seg.antiphase], seg.amplitude)
                   if road is None else track_road([road], seg.dwell, node.wheelbase))
    node.seg_clipped0 = int(node.sim.clipped.sum())
    node.k_eval = node._n_samples(seg.dwell) - node._n_samples(seg.eval_window)
    node.sum_sq = [0.0] * len(SIGNALS)
    node.truth_readers.refresh()          # a reader matched by now gets the whole segment
    if node.sync_readers is not None:
        node.sync_readers.refresh()
    node.pub_segment.publish(node.seg_codec.encode(a.stamp,
                                                   road_params.segment_vector(seg, road)))
    node.published["segment"] += 1
    node.get_logger().info(f"segment {seg.index}: {road_params.segment_text(seg, road)}, "
                           f"{seg.dwell:g} s, starts at {a.stamp * 1e-9:.3f} s")


def end_segment(node: Any, a: Action) -> None:
    seg = node.program[a.segment]
    T = transmissibilities_from_sums({name: np.array([node.sum_sq[i]])
                                      for i, name in enumerate(SIGNALS)})
    res = {"index": seg.index, "frequency_hz": seg.frequency_hz, "phase": seg.phase,
           **{k: float(v[0]) for k, v in T.items()},
           "clipped": int(node.sim.clipped.sum()) - node.seg_clipped0, "seed": 0}
    if node.seg_road is not None:
        res |= {"road": node.seg_road.kind, "road_class": node.seg_road.road_class,
                "speed": node.seg_road.speed, "road_seed": node.seg_road.seed}
    node.results.append(res)
    node.get_logger().debug(f"segment {seg.index} done: " + ", ".join(
        f"{k} {res[k]:.4g}" for k in T))
