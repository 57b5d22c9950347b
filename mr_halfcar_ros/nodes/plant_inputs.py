"""The plant node's message callbacks (nodes/plant_node.py): the current commands (the held
currents, the sample-to-command latency, the scheduler's command event), the controller's
segment acknowledgements and, in lockstep, the recorders' progress reports. Each decodes and
checks its message first: a foreign publisher's junk is ignored and counted (nodes/guard.py),
it moves nothing. Functions of the node, as nodes/plant_segments.py; plant_endpoints.py binds
them to the node (`node._on_cmd` etc.) and subscribes them."""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from mr_halfcar_ros.nodes.guard import InvalidMessage, finite
from mr_halfcar_ros.nodes.recorder_progress import decode_report

wall_ns = time.monotonic_ns          # the node's wall clock (nodes/plant_node.py)


def on_cmd(node: Any, data: bytes) -> None:
    """A current command: held from now on (ZOH; NaN/inf are held as they come and counted as
    clipped by the plant), its latency since its sample went out, the scheduler's event."""
    try:
        stamp, values = node.cmd_codec.decode(data)
        if len(values) != 2:
            raise InvalidMessage(f"current_cmd: {len(values)} currents, expected 2")
    except Exception as exc:          # a foreign publisher's junk: ignored, counted
        node.n_invalid_cmds += 1
        node.invalid_input.count("current_cmd", exc)
        return
    now = wall_ns()
    node.n_cmds += 1
    sent = node.control_pub_wall.pop(stamp, None)
    if sent is not None:
        node.cmd_latency.add(now - sent)
        node.cmd_latency_run.add(now - sent)
    node.currents = np.array([values], dtype=float)
    node._do(node.sched.command(stamp) if node.lockstep else node.sched.command())


def on_ack(node: Any, data: bytes) -> None:
    """The controller's acknowledgement of a segment announcement (its index, stamped with the
    announcement's stamp)."""
    try:
        stamp, values = node.ack_codec.decode(data)
        finite(values, "segment_ack")
        if len(values) != 1 or values[0] != int(values[0]):
            raise InvalidMessage(f"segment_ack: index {values!r} is not one whole number")
    except Exception as exc:          # a foreign publisher's junk: ignored, counted
        node.invalid_input.count("segment_ack", exc)
        return
    node._do(node.sched.ack(stamp, int(values[0])))


def on_progress(node: Any, data: bytes) -> None:
    """A recorder's report of the last sample it has taken (lockstep pacing)."""
    sched = node.sched
    try:
        stamp, who = decode_report(data, sched.seg_start_ns + sched.k * node.dt_ns)
    except Exception as exc:          # a foreign publisher's junk: ignored, counted
        node.invalid_input.count("recorder_progress", exc)
        return
    node._do(sched.recorded(stamp, who))
