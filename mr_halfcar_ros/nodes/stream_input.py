"""The controller node's input for non-ideal sensor streams (docs/streams.md): the five sensor
topics into control/input_stage.InputStage, the same object the batch engine uses, so that a
lockstep run reproduces the batch numbers for every stream option.

- Lockstep (use_sim_time): the plant publishes, after each plant sample's sensor messages, a
  sensor_sync message stamped with the sample and saying how many messages it published per
  topic. Per topic the messages queue in arrival order (one writer, reliable: in order); a sync
  is served once every topic's queue holds its count: those messages go to the stage, arrived at
  the sync's stamp, then the stage ticks at that stamp (the batch engine's order: deliver, tick).
  Topics may interleave in any way: a message only touches its own topic's state.
- Real time: each message goes to the stage when it comes, arrived at the node clock's now; a
  1 kHz timer ticks the stage (the law at every control_every-th tick), commands stamped now.
Segments reset the stage (estimator, law, held values, stamp clocks) at the first tick at or
after the segment's start, as the exact-stamp path resets its runtime.
"""
from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from mr_halfcar_ros.control.input_stage import InputStage
from mr_halfcar_ros.model.streams import StreamMessage
from mr_halfcar_ros.nodes import controller_segments
from mr_halfcar_ros.nodes.codec import SensorCodec, codec
from mr_halfcar_ros.nodes.endpoints import ros_name, subscription
from mr_halfcar_ros.params import STREAM_NAMES

SYNC_BACKLOG = 200        # syncs waiting for messages that never come: served with what came


def attach(node: Any, sensor_rel: str, depth: int) -> StreamInput | None:
    """The stream input when `input_sync` asks for it ('streams', or 'auto' with a non-ideal
    stream in the model); None: the exact-stamp path."""
    mode = node.get_parameter("input_sync").value
    if mode == "exact" or (mode == "auto" and node.mp.ideal_streams):
        return None
    return StreamInput(node, sensor_rel, depth)


class StreamInput:
    def __init__(self, node: Any, sensor_rel: str, depth: int) -> None:
        self.node = node
        self.stage = InputStage(node.runtime, node.mp)
        sc = SensorCodec()
        self.codecs = [sc.codecs[k] for k in STREAM_NAMES]
        self.queues: list[deque] = [deque() for _ in STREAM_NAMES]
        self.syncs: deque = deque()
        self.ticks = 0
        self.sync_codec = codec("sensor_sync")
        self.lockstep = bool(node.use_sim)
        g = node.guard                            # the lifecycle's fault guard
        node.inputs = [subscription(node, key, g(key, self._cb(i)), reliability=sensor_rel,
                                    min_depth=depth,
                                    event_callbacks=node.qos_watch.subscription(ros_name(key)))
                       for i, key in enumerate(STREAM_NAMES)]
        # what the node destroys on cleanup besides its inputs
        self.endpoints = ([subscription(node, "sensor_sync", g("sensor_sync", self._on_sync),
                                        min_depth=depth)] if self.lockstep else
                          [node.create_timer(node.mp.timing.dt, g("stream tick", self._on_timer))])

    def _cb(self, i: int):
        c = self.codecs[i]
        node = self.node

        def cb(data: bytes) -> None:
            try:
                stamp, values = c.decode(data)
            except Exception:                    # a foreign publisher's junk: drop, count
                node.n_invalid_msgs += 1
                return
            msg = StreamMessage(i, np.array([stamp], dtype=np.int64),
                                np.array([values], dtype=float), np.ones(1, dtype=bool))
            if self.lockstep:
                self.queues[i].append(msg)
                self._serve()
            else:
                self.stage.receive(msg, node.now_ns())
        return cb

    def _on_sync(self, data: bytes) -> None:
        try:
            stamp, counts = self.sync_codec.decode(data)
        except Exception:
            self.node.n_invalid_msgs += 1
            return
        self.syncs.append((stamp, [int(c) for c in counts]))
        self._serve()

    def _serve(self) -> None:
        while self.syncs:
            stamp, counts = self.syncs[0]
            if (any(len(q) < c for q, c in zip(self.queues, counts))
                    and len(self.syncs) < SYNC_BACKLOG):
                return
            self.syncs.popleft()
            msgs = [q.popleft() for q, c in zip(self.queues, counts) for _ in range(c) if q]
            self._tick(stamp, msgs)

    def _on_timer(self) -> None:
        now = self.node.now_ns()
        self._tick(now, [], k=self.ticks)
        self.ticks += 1

    def _reset(self) -> None:
        self.stage.reset()
        self.ticks = 0

    def _tick(self, stamp: int, msgs: list, k: int | None = None) -> None:
        n = self.node
        now_wall = n._admit(stamp)
        if now_wall is None:
            return
        if controller_segments.enter_segments(n, stamp, self._reset) and k is not None:
            k = 0
        for m in msgs:
            self.stage.receive(m, stamp)
        if k is None:
            k = (stamp - n.seg_start) // n.dt_ns
        out = self.stage.tick(k, stamp)
        if out is not None:
            n._publish_cmd(stamp, out, now_wall)
            n._watch_law()

    def status(self) -> tuple[int, str, dict[str, Any]]:
        """(level, message, values) of the per-sensor health for /diagnostics: ERROR in the
        fail-safe mode, WARN in a degraded one, with the sensors that put it there."""
        st = self.stage
        report = st.sensor_report(0) if self.node.n_samples else {}
        mode = st.mode(0)
        vals: dict[str, Any] = {"input": "streams", "input_mode": mode}
        for topic, state in report.items():
            vals[f"sensor.{topic}"] = state
        for topic, (back, jumps) in st.stamp_rejects.items():
            vals[f"sensor.{topic}.stamp_backwards"] = back
            vals[f"sensor.{topic}.stamp_jumps"] = jumps
        for j, name in enumerate(("acc_body_f", "acc_body_r", "gyro_pitch", "acc_axle_f",
                                  "acc_axle_r", "stroke_f", "stroke_r")):
            vals[f"implausible.{name}"] = int(st.implausible[j])
        bad = ", ".join(f"{t} {s}" for t, s in report.items() if s != "ok")
        if not self.node.n_samples or mode == "full":
            return 0, "", vals
        if mode == "failsafe":
            return 2, f"sensors {bad}: fail-safe current {self.node.cp.failsafe_current:g} A", vals
        return 1, f"degraded ({mode}): {bad}", vals
