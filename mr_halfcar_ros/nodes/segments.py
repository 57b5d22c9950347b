"""What a segment announcement means to the controller (plain Python, no rclpy).

The plant announces each segment on the latched segment topic, stamped with its start. An
announcement is checked (`parse`: a finite index that is a whole number >= 0, a finite dwell > 0,
0 < eval_window <= dwell, a stamp >= 0; else InvalidMessage: dropped and counted) and then
classified against what the controller has processed (`classify`):

- ARM: it starts after the last processed sample: the runtime resets before that segment's first
  sample (the normal case, and a restarted real-time plant, whose stamps keep increasing).
- REPEAT: the segment in progress again (a latched repeat): nothing to do.
- JOIN: the controller has no program yet and its samples lie inside this segment: it joined a
  running program (a restarted controller, whose first samples may arrive before the latched
  announcement): it adopts the segment's start, so its control instants are the plant's.
- LATE: a newer segment announced after its first sample was processed: counted, not reset,
  but its start is adopted (control instants from the segment start).
- NEW_PROGRAM: it starts before the segment in progress: the plant was restarted (a lockstep
  plant starts again at t = 0). What counted as "older" is forgotten, every acknowledgement is
  due again, and the runtime resets before the new segment's first sample.
- STALE: an announcement of a segment that ended before the last processed sample (no program
  known): ignored.
"""
from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from mr_halfcar_ros.nodes.guard import InvalidMessage, finite

__all__ = ["Announcement", "InvalidMessage", "Meaning", "classify", "parse"]

MAX_INDEX = 1 << 31


class Announcement(NamedTuple):
    stamp: int
    index: int
    dwell_ns: int


class Meaning(Enum):
    ARM = "arm"
    REPEAT = "repeat"
    JOIN = "join"
    LATE = "late"
    NEW_PROGRAM = "new_program"
    STALE = "stale"


def parse(stamp: int, values) -> Announcement:
    """A decoded segment message (index, frequency, antiphase, amplitude, dwell, eval window)."""
    if len(values) < 6:
        raise InvalidMessage(f"segment: {len(values)} values, expected 6")
    finite(values, "segment")
    index, dwell, ev = values[0], values[4], values[5]
    if not (0 <= index < MAX_INDEX and index == math.floor(index)):
        raise InvalidMessage(f"segment: index {index!r} is not a whole number >= 0")
    if not 0 < dwell < 1e9 or not 0 < ev <= dwell:
        raise InvalidMessage(f"segment: need 0 < eval_window <= dwell, got {ev!r}, {dwell!r}")
    if stamp < 0:
        raise InvalidMessage(f"segment: negative stamp {stamp}")
    return Announcement(int(stamp), int(index), int(round(dwell * 1e9)))


def classify(a: Announcement, *, last_stamp: int | None, seg_start: int | None,
             seg_index: int, armed: bool) -> Meaning:
    """The meaning of announcement `a` given the last processed sample's stamp, the segment in
    progress (start, index; index -1: none announced, counting from the first sample) and whether
    `a` is armed already."""
    if last_stamp is None or a.stamp > last_stamp:
        return Meaning.REPEAT if armed else Meaning.ARM
    if seg_index >= 0 and a.stamp == seg_start and a.index == seg_index:
        return Meaning.REPEAT
    if seg_index >= 0 and seg_start is not None and a.stamp < seg_start:
        return Meaning.NEW_PROGRAM
    if a.stamp + a.dwell_ns <= last_stamp:
        return Meaning.STALE
    return Meaning.JOIN if seg_index < 0 else Meaning.LATE
