"""The plant node's sensor topics for a non-ideal sensor stream (model/streams.py, the same
SensorStreams as the batch engine): each plant sample's delivered messages, stamped with the
segment start plus the stream's own stamp; in lockstep, after them, the sensor_sync message
(per topic: the messages published for this plant sample), by which the controller ticks
deterministically."""
from __future__ import annotations

from typing import Any

from mr_halfcar_ros.model.streams import STREAM_CHANNELS, SensorStreams
from mr_halfcar_ros.nodes.codec import SensorCodec, codec
from mr_halfcar_ros.nodes.endpoints import raw_publish
from mr_halfcar_ros.params import STREAM_NAMES


class StreamOutput:
    def __init__(self, node: Any, pubs: dict[str, Any], pub_sync: Any | None) -> None:
        self.streams = SensorStreams(node.mp, 1)
        sc = SensorCodec()
        self.out = [(raw_publish(pubs[k]), sc.codecs[k]) for k in STREAM_NAMES]
        self.dt_ns = node.dt_ns
        self.sync_codec = codec("sensor_sync")
        self.send_sync = raw_publish(pub_sync) if pub_sync is not None else None
        assert all(tuple(sc.index[k]) == STREAM_CHANNELS[k] for k in STREAM_NAMES)

    def publish(self, k: int, stamp: int, readings) -> None:
        """Plant sample k of the segment, stamped `stamp`, readings (1, 7)."""
        if k == 0:
            self.streams.reset()                 # each segment from the streams' seeds
        seg_start = stamp - k * self.dt_ns
        counts = [0.0] * len(STREAM_NAMES)
        for m in self.streams.step(k, readings):
            if m.delivered[0]:
                send, c = self.out[m.stream]
                send(c.encode(seg_start + int(m.stamps[0]), m.values[0].tolist()))
                counts[m.stream] += 1.0
        if self.send_sync is not None:
            self.send_sync(self.sync_codec.encode(stamp, counts))


def sync_ones(stamp: int) -> bytes:
    """The sensor_sync of an ideal stream's sample: one message on every topic."""
    return codec("sensor_sync").encode(stamp, [1.0] * len(STREAM_NAMES))
