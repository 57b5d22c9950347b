"""The recorder's progress report on /halfcar/recorder_progress, on which a lockstep plant paces
itself (its `recorder_lead`; nodes/lockstep_scheduler.py, WAIT_REC).

A recorder in its own process can fall behind a lockstep plant, which runs as fast as its
controller answers; a reliable writer keeps only the last 1000 samples of each topic for a
reader that has not acknowledged them, so a recorder starved of CPU for longer loses the
oldest. The report says "every message of the per-sample topics up to the sample at this stamp
is taken": the plant then publishes no control instant more than `recorder_lead` samples past
it. The per-sample topics: the ground truth, and the sensor topics as the lockstep plant's
`sensor_sync` counts them (the messages published on each for the sample at its stamp,
whatever the streams' rates and losses). A sample is taken once its truth is, and each
recorded sensor topic has as many messages taken as the syncs up to it count: the topics are
counted apart, since only each topic's own messages arrive in order (a recorder that was
stopped gets its messages back by retransmission, a sample's sync before its sensor
messages: an earlier version took the sync for them, and a stopped recorder lost 9 of 1200
damper strokes). Here: when the recorder reports (`ProgressReport`) and the message both ends
read and write (`encode_report`, `decode_report`). Each report names its recorder
(header.frame_id): with two recorders the plant paces on the slower.
"""
from __future__ import annotations

import struct
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import replace
from operator import lt

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes.codec import TopicCodec, codec
from mr_halfcar_ros.nodes.guard import InvalidMessage, finite
from mr_halfcar_ros.params.streams import STREAM_NAMES as STREAM_ORDER  # sync's names

PACED = ("sensor_sync", "truth")     # the per-sample topics that drive the reports, when recorded
REPORT_EVERY = 100                   # per-sample messages taken between two reports
MAX_DUE = 10_000                     # samples synced, not yet complete, a recorder keeps
MAX_COUNT = 1000                     # messages a sync may count on one topic for one sample
_ONES = (1.0,) * len(STREAM_ORDER)   # the sync of an ideal stream's sample (stream_output)
# the flush timer's period: a remainder of fewer than REPORT_EVERY is reported within two of
# them once the messages pause. A lockstep program ends when the recorder has its last samples
# (a 0.1 s flush cost a 10 s program at 8,000 steps/s 5 % of its wall)
FLUSH_S = 0.005


class ProgressReport:
    """Counts the per-sample messages taken and calls `publish(stamp, written)` for the first
    one and then every REPORT_EVERY (and at `flush` for a remainder): `stamp` the latest
    sample taken whole (the older of the truth's latest stamp and the latest sync whose sensor
    messages are all taken, of those recorded), `written()` the bag's messages so far. The
    recorder calls `taken(key, stamp, data)` for every message of `keys`, and `tick` every
    FLUSH_S."""

    def __init__(self, keys: Iterable[str], publish: Callable[[int, int], None],
                 written: Callable[[], int]) -> None:
        keys = set(keys)
        self.paced = tuple(k for k in PACED if k in keys)
        self.sensors = (tuple(k for k in SENSOR_TOPICS if k in keys)
                        if "sensor_sync" in keys else ())
        self.keys = self.paced + self.sensors
        self.latest: dict[str, int] = {}       # paced key -> its latest sample taken whole
        self._slot = {k: j for j, k in enumerate(self.sensors)}
        self._got = [0] * len(self.sensors)         # sensor messages taken, per topic
        self._expected = [0] * len(self.sensors)    # ... counted by the syncs taken
        self._index = [STREAM_ORDER.index(k) for k in self.sensors]
        self._due: deque[tuple[int, tuple[int, ...]]] = deque()   # sync stamp, expected
        self._short = 0              # topics short of the oldest due sample's counts
        self._sync = codec("sensor_sync")
        self.publish, self.written = publish, written
        self.since = REPORT_EVERY              # the first message is reported at once
        self.reports = 0
        self._mark = (0, 0)                    # (reports, since) at the last tick

    def taken(self, key: str, stamp: int, data: bytes = b"") -> None:
        if key == "sensor_sync":
            self._synced(stamp, data)
        elif key != "truth":                   # a sensor message
            j = self._slot[key]
            got = self._got[j] = self._got[j] + 1
            # O(1) a message: only the topic that reaches the oldest due sample's count can
            # complete it (the counts only grow, so each topic reaches it once)
            if not (self._due and got == self._due[0][1][j] and self._reached()):
                return                         # (it completes no sample synced before it)
        else:
            self.latest[key] = stamp
        self.since += 1
        if self.since >= REPORT_EVERY:
            self._report()

    def _synced(self, stamp: int, data: bytes) -> None:
        """A sync: its sample is taken whole once the sensor messages it counts are."""
        if self.sensors:
            counts = self._sync.decode(data)[1]
            exp = self._expected
            if counts == _ONES:                # ideal streams: one message on every topic
                for j in range(len(exp)):
                    exp[j] += 1
            else:
                if len(counts) != len(STREAM_ORDER) or not all(
                        0 <= c <= MAX_COUNT and c == int(c) for c in counts):
                    raise InvalidMessage(f"sensor_sync: counts {counts!r}")
                for j, i in enumerate(self._index):
                    exp[j] += int(counts[i])
            # a sync past MAX_DUE waiting ones is not kept (messages most likely gone for good:
            # the report stays behind), but its counts are: a later sync's sample, once its
            # messages are in, has this one's too
            if len(self._due) >= MAX_DUE:
                return
            self._due.append((stamp, tuple(exp)))
            if len(self._due) == 1:
                self._head()
        else:
            self.latest["sensor_sync"] = stamp

    def _reached(self) -> bool:
        """A topic reached the oldest due sample's count: True if that completed it."""
        self._short -= 1
        return self._short == 0 and self._head()

    def _head(self) -> bool:
        """Take the due samples whose sensor messages are all in, and count the topics short
        of the next one's; True if one was taken."""
        got, due, done = self._got, self._due, None
        while due:
            short = sum(map(lt, got, due[0][1]))
            if short:
                self._short = short
                break
            done = due.popleft()[0]
        if done is None:
            return False
        self.latest["sensor_sync"] = done
        return True

    def tick(self) -> None:
        """The flush timer: `flush` once nothing was taken for a whole tick. The end of a
        program, or a plant waiting for this report, leaves fewer than REPORT_EVERY
        unreported; while the messages flow (a real-time run) the reports every REPORT_EVERY
        are all a reader needs, and a remainder each tick would be ~100 reports a second that
        the plant decodes for nothing."""
        mark = (self.reports, self.since)
        if mark == self._mark:
            self.flush()
        self._mark = mark

    def flush(self) -> None:
        """Report now what was taken since the last report, if anything."""
        if (self.latest or self._due) and 0 < self.since < REPORT_EVERY:
            self._report()

    def _report(self) -> None:
        whole = list(self.latest.values())
        if self._due:                        # a sync whose sensor messages are not all in
            whole.append(self._due[0][0] - 1)
        if not whole:
            return
        self.since = 0
        self.reports += 1
        self.publish(min(whole), self.written())


MAX_RECORDERS = 16      # recorders a plant paces on at once; reports of more are refused
MAX_NAME = 256          # characters of a recorder's name in a report; longer is refused


_NAMED: dict[str, TopicCodec] = {}     # name -> the report's codec with that frame_id


def _named(who: str) -> TopicCodec | None:
    """The report's codec with header.frame_id = `who` (a template of its own: encoding and
    decoding then take the fixed-offset path, ~1 us instead of ~30 for a full (de)serialize),
    made for at most 4 * MAX_RECORDERS names."""
    c = _NAMED.get(who)
    if c is None and len(_NAMED) < 4 * MAX_RECORDERS:
        c = _NAMED[who] = TopicCodec(replace(load_contract()["recorder_progress"],
                                             frame_id=who))
    return c


def encode_report(stamp: int, written: int, who: str = "") -> bytes:
    """The report's message: stamped with the sample taken up to, `messages` = written,
    header.frame_id = `who`, the recorder's name: its fully qualified node name and a token,
    "/recorder#3fa2c1d9" (which recorder reports: a plant paces on the slowest of several)."""
    c = _named(who) if who else codec("recorder_progress")
    if c is None:
        msg = deserialize_message(codec("recorder_progress").encode(stamp, [float(written)]),
                                  JointState)
        msg.header.frame_id = who
        return serialize_message(msg)
    return c.encode(stamp, [float(written)])


def _frame_id(data: bytes) -> str | None:
    """header.frame_id of a serialized JointState (None if it cannot be one)."""
    if len(data) < 16:
        return None
    n = struct.unpack_from("<I", data, 12)[0]
    if not 1 <= n <= MAX_NAME + 1 or len(data) < 16 + n:
        return None
    try:
        return bytes(data[16:15 + n]).decode()
    except UnicodeDecodeError:
        return None


def decode_report(data: bytes, published_up_to: int) -> tuple[int, str]:
    """(stamp, who) of a report: the sample it has taken up to and the recorder's name;
    InvalidMessage for one that is not a report, or that reports a sample after
    `published_up_to` (the stamp of the plant's latest sample)."""
    who = _frame_id(data)
    c = (codec("recorder_progress") if not who else _named(who)) if who is not None else None
    if c is not None and c.fast(data):
        stamp, values = c.decode(data)
    else:                                 # another layout: read in full
        msg = deserialize_message(bytes(data), JointState)
        who, (stamp, values) = (str(msg.header.frame_id),
                                codec("recorder_progress").decode_msg(msg))
        if len(who) > MAX_NAME:
            raise InvalidMessage(f"recorder_progress: a name of {len(who)} characters")
    finite(values, "recorder_progress")
    if len(values) != 1:
        raise InvalidMessage(f"recorder_progress: {len(values)} values, expected 1")
    if stamp > published_up_to:
        raise InvalidMessage(f"recorder_progress: stamp {stamp} ns is past the samples "
                             f"published")
    return stamp, who
