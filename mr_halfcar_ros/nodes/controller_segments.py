"""The controller node's segment handling (nodes/controller_node.py): announcements on the
segment topic (classified by nodes/segments.py: arm, join, late, new program), their
acknowledgements on /halfcar/segment_ack once the inputs are matched (the lockstep plant waits
for them; repeated every ACK_REPEAT_NS until the segment's first sample comes; the node's 10 ms
ack timer runs only while one of these is pending: an announcement starts it), and the start
of a new program when the plant restarted (taken once the present program's samples have
stopped). Functions of the node, as nodes/controller_status.py, so that controller_node.py stays
about control."""
from __future__ import annotations

import time
from typing import Any

from mr_halfcar_ros.nodes import segments

ACK_REPEAT_NS = 100_000_000      # a segment acknowledgement is repeated every 0.1 s until used


def on_segment(node: Any, data: bytes) -> None:
    """An announcement (nodes/segments.py): junk is dropped and counted, never raised."""
    try:
        a = segments.parse(*node.seg_codec.decode(data))
    except Exception as exc:                    # a foreign publisher's junk: drop, count
        node.n_invalid_msgs += 1
        node.invalid_input.count("segment", exc)
        return
    stamp, index = a.stamp, a.index
    meaning = segments.classify(a, last_stamp=node.last_stamp, seg_start=node.seg_start,
                                seg_index=node.seg_index,
                                armed=(stamp, index) in node.seg_starts)
    M = segments.Meaning
    if node._ack_timer.is_canceled():
        node._ack_timer.reset()
    if meaning is M.NEW_PROGRAM:
        # the plant restarted, or a foreign publisher's stray announcement: taken as a new
        # program only once the samples of the present one have stopped (ack_pending)
        node._new_program = a
        return
    node.seg_dwell_ns[stamp] = a.dwell_ns
    if meaning is M.ARM:
        # armed also without reset_on_segment: the segment start fixes the control instants
        node.seg_starts.append((stamp, index))
        node.seg_starts.sort()
    elif meaning in (M.JOIN, M.LATE):           # in progress: adopt its start and end
        if meaning is M.LATE and node.reset_on_segment:
            node.n_late_segments += 1
            node.get_logger().warning(
                f"segment {index} announced after its start (t = {stamp * 1e-9:.3f} s) was "
                f"already processed: not reset")
        elif meaning is M.JOIN:
            node.get_logger().info(f"joined segment {index} in progress (started at "
                                   f"t = {stamp * 1e-9:.3f} s)")
        node.seg_start, node.seg_index = stamp, index
        node.seg_end = stamp + a.dwell_ns
    if (stamp, index) not in node.acked:        # a latched repeat is acknowledged once
        node.acked.add((stamp, index))
        node.unacked.append((stamp, index))
    ack_pending(node)


def start_new_program(node: Any, a: segments.Announcement) -> None:
    node.get_logger().warning(
        f"segment {a.index} starts at t = {a.stamp * 1e-9:.3f} s, before the segment in "
        f"progress, and the samples stopped: a new program (the plant restarted); "
        f"starting over")
    node.last_stamp = None                      # what counted as "older" is forgotten
    for gate in node.stamp_gates.values():      # and each topic's clock (stamp_checks.py)
        gate.forget_clock()
    if node.stream_in is not None:
        for g in node.stream_in.stage.gates:
            g.forget_clock()
    node.pending.clear()
    node.seg_starts.clear()
    node.seg_start, node.seg_index, node.seg_end = None, -1, None
    node.acked.clear()
    node.unacked.clear()
    node.n_new_programs += 1
    node.seg_dwell_ns[a.stamp] = a.dwell_ns
    node.seg_starts.append((a.stamp, a.index))  # the runtime resets at its first sample
    node.acked.add((a.stamp, a.index))
    node.unacked.append((a.stamp, a.index))


def ack_pending(node: Any) -> None:
    # a new program is taken once the present one's samples have stopped (the dead plant's
    # last samples may still be queued); while they go on it waits (a stray announcement
    # changes nothing in the running program)
    if (node._new_program is not None
            and time.monotonic_ns() - node.watch.last_wall > node.watch.sensor_timeout_ns):
        a, node._new_program = node._new_program, None
        start_new_program(node, a)
    if node.unacked and node._inputs_matched():
        for stamp, index in node.unacked:
            node.pub_ack.publish(node.ack_codec.encode(stamp, [float(index)]))
        node.unacked.clear()
        node._last_ack_wall = time.monotonic_ns()
    elif (node.seg_starts and node.seg_starts[0] in node.acked
          and time.monotonic_ns() - node._last_ack_wall > ACK_REPEAT_NS):
        # the next segment's first sample has not come: its acknowledgement again (a lost
        # or late-repaired one kept a lockstep plant waiting for its whole timeout)
        stamp, index = node.seg_starts[0]
        node.pub_ack.publish(node.ack_codec.encode(stamp, [float(index)]))
        node._last_ack_wall = time.monotonic_ns()
    if not (node.unacked or node.seg_starts or node._new_program is not None):
        node._ack_timer.cancel()                # nothing to acknowledge until the next one


def enter_segments(node: Any, stamp: int, reset) -> bool:
    """The armed segments starting at or before `stamp` begin (each calls `reset` when
    reset_on_segment); without a program the first sample is the origin. True if a segment
    reset (both input paths: _process and nodes/stream_input.py)."""
    did = False
    starts = node.seg_starts
    while starts and starts[0][0] <= stamp:
        node.seg_start, node.seg_index = starts.pop(0)
        node.seg_end = node.seg_start + node.seg_dwell_ns.get(node.seg_start, 0)
        if node.reset_on_segment:
            reset()
            did = True
    if node.seg_start is None:
        node.seg_start = stamp
    return did
