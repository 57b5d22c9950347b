"""The controller node's exact-stamp inputs (nodes/controller_node.py): the callback of each
sensor topic, which decodes the message (nodes/codec.py), checks its stamp against the topic's
clock (nodes/stamp_checks.py) and files its values into the sample of that stamp; once all five
topics of a stamp have come the sample goes to the node's `_process`, and older incomplete
samples are dropped and counted (a straggler of a sample given up on too). And the ground truth
topic's callback (`ideal_sensing`: its row of floats to `_process`, ControllerRuntime.
on_truth_values).

Per message this is the hot path of the lockstep graph (five messages per plant step), so it
works on plain Python values: a sample is a list of its 7 readings (SensorReadings field order)
that the runtime copies into its own buffer (ControllerRuntime.on_values); the decoder, the
stamp check and the topic's place in the row are looked up once, when the callback is made.
Functions of the node, as nodes/controller_segments.py."""
from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from typing import Any

from mr_halfcar_ros.nodes.stamp_checks import stamp_gate
from mr_halfcar_ros.signals import SensorReadings

N_READINGS = len(SensorReadings.names())


def sensor_callback(node: Any, key: str, bit: int) -> Callable[[bytes], None]:
    """The raw-message callback of sensor topic `key`, whose arrival sets `bit` of its sample's
    mask (node._full: every topic in). It does the lifecycle guard's part itself (an exception
    that escapes is the node's unhandled fault, ManagedController._unhandled, as through
    ManagedController.guard), without a wrapper's call per message."""
    decode = node.sensor_codec.codecs[key].decode
    index = node.sensor_codec.index[key]
    first = index[0]
    span = (slice(first, first + len(index))
            if index == tuple(range(first, first + len(index))) else None)
    check = stamp_gate(node, key).check
    pending = node.pending                  # stamp -> [row, mask, first arrival wall ns]
    full = node._full
    monotonic_ns = time.monotonic_ns

    def cb(data: bytes) -> None:
        try:
            try:
                stamp, values = decode(data)
            except Exception:                    # a foreign publisher's junk: drop, count
                node.n_invalid_msgs += 1
                return
            if not check(stamp):                 # backwards or a jump: rejected, counted
                return
            entry = pending.get(stamp)
            if entry is None:
                last = node.last_stamp
                if last is not None and stamp <= last:
                    node.n_dropped += 1         # a straggler of a sample given up on
                    return
                entry = pending[stamp] = [[0.0] * N_READINGS, 0, monotonic_ns()]
            row = entry[0]
            if span is not None:
                row[span] = values
            else:
                for i, v in zip(index, values):
                    row[i] = v
            entry[1] |= bit
            if entry[1] == full:
                del pending[stamp]
                if pending:                       # older incomplete samples: lost
                    for s in [s for s in pending if s < stamp]:
                        del pending[s]
                        node.n_dropped += 1
                node._process(stamp, row, None, entry[2])
        except Exception:                        # the lifecycle guard's part (module doc)
            node._unhandled(key, traceback.format_exc())
    return cb


def truth_callback(node: Any) -> Callable[[bytes], None]:
    """The raw-message callback of the ground truth topic (`ideal_sensing`)."""
    decode = node.truth_codec.decode
    check = stamp_gate(node, "truth").check
    monotonic_ns = time.monotonic_ns

    def cb(data: bytes) -> None:
        try:
            stamp, values = decode(data)
        except Exception:
            node.n_invalid_msgs += 1
            return
        if not check(stamp):                     # backwards or a jump: counted
            return
        node._process(stamp, None, values, monotonic_ns())
    return cb
