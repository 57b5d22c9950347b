"""Message codecs: the ONE place that maps message fields to the signals of
`mr_halfcar_ros.signals`.

A `TopicCodec` encodes a stamped vector of floats into the topic's serialized CDR message and
decodes it back, from raw bytes (a raw subscription or a bag's raw data) or from a message object
(rclpy or rosbags). The mapping comes from the contract (msg_configs/topics.yaml): an Imu topic's
`fields` name the signal each message field carries (`signal:`), a JointState vector's `names` are
the signal names. Encoding patches a pre-serialized template (no Python message objects on the hot
path); decoding reads fixed offsets after checking that the message has the template's layout, and
falls back to a full deserialization otherwise (e.g. another frame_id). Serialization is XCDR1
(OMG DDS-XTypes 1.3, 7.4.3: each primitive aligned to its size after the 4-byte encapsulation
header). Stamps: builtin_interfaces/Time <-> integer nanoseconds.
"""
from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from functools import cache
from operator import attrgetter, itemgetter
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from mr_halfcar_ros.contract import SENSOR_TOPICS, Contract, Topic, load_contract
from mr_halfcar_ros.nodes.endpoints import msg_class
from mr_halfcar_ros.signals import GroundTruth, SensorReadings


def ns_to_time(ns: int):
    from builtin_interfaces.msg import Time
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


def time_to_ns(t: Any) -> int:
    """builtin_interfaces/Time (rclpy or rosbags) -> ns."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def stamp_ns(msg: Any) -> int:
    return time_to_ns(msg.header.stamp)


def has_leading_stamp(type_name: str) -> bool:
    """True if the serialized message starts with a builtin_interfaces/Time (a std_msgs/Header
    or rosgraph_msgs/Clock), so that `stamp_from_cdr` applies."""
    fields = msg_class(type_name).get_fields_and_field_types()
    first = next(iter(fields.values()), "")
    return first in ("std_msgs/Header", "builtin_interfaces/Time")


def stamp_from_cdr(data: bytes) -> int:
    """The leading stamp (header.stamp or Clock.clock) of a serialized message, ns (ValueError
    when `data` is too short to hold one)."""
    if len(data) < 12:
        raise ValueError(f"a serialized message of {len(data)} bytes holds no stamp")
    if data[1] == 1:                                   # CDR little endian
        sec, nsec = struct.unpack_from("<iI", data, 4)
    else:
        sec, nsec = struct.unpack_from(">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def clock_cdr(ns: int) -> bytes:
    """Serialized rosgraph_msgs/Clock for `ns`."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return _CLOCK_HEAD + struct.pack("<iI", sec, nsec)


_CLOCK_HEAD = b"\x00\x01\x00\x00"


def field_map(contract: Contract | None = None) -> dict[str, tuple[tuple[str, str], ...]]:
    """topic key -> ((field path, signal name), ...) for every sensor topic. Vector topics use
    'position[j]' paths with the contract's names."""
    contract = contract or load_contract()
    out = {}
    for key in SENSOR_TOPICS:
        t = contract[key]
        if t.names:
            out[key] = tuple((f"position[{j}]", n) for j, n in enumerate(t.names))
        else:
            out[key] = t.signals
    signals = [s for pairs in out.values() for _, s in pairs]
    if sorted(signals) != sorted(SensorReadings.names()):
        raise ValueError(f"topics.yaml sensor fields {signals} do not cover SensorReadings "
                         f"{SensorReadings.names()} exactly once")
    return out


_SENTINEL0 = 1.234567890123e299


def _set_path(msg: Any, path: str, value: float) -> None:
    obj_path, attr = path.rsplit(".", 1)
    setattr(attrgetter(obj_path)(msg), attr, value)


def _cdr_data_spans(msg: Any) -> list[tuple[int, int]]:
    """(offset, size) of every data byte run of `msg` serialized as XCDR1 (after the 4-byte
    encapsulation header; alignment relative to its end). The rest of the buffer is padding,
    which rclpy's serializer leaves uninitialised."""
    spans: list[tuple[int, int]] = []
    pos = 4

    def align(n: int) -> None:
        nonlocal pos
        pos = 4 + ((pos - 4 + n - 1) // n) * n

    def prim(n: int, count: int = 1) -> None:
        nonlocal pos
        align(n)
        spans.append((pos, n * count))
        pos += n * count

    def string(value: str) -> None:
        nonlocal pos
        prim(4)
        n = len(value.encode()) + 1
        spans.append((pos, n))
        pos += n

    sizes = {"double": 8, "int64": 8, "uint64": 8, "float": 4, "int32": 4, "uint32": 4,
             "int16": 2, "uint16": 2, "int8": 1, "uint8": 1, "octet": 1, "boolean": 1, "char": 1}

    def walk(obj: Any) -> None:
        for name, typ in obj.get_fields_and_field_types().items():
            value = getattr(obj, name)
            if typ in sizes:
                prim(sizes[typ])
            elif typ == "string":
                string(value)
            elif typ.startswith("sequence<") and typ.endswith(">"):
                inner = typ[9:-1]
                prim(4)
                if inner in sizes:
                    if len(value):
                        prim(sizes[inner], len(value))
                elif inner == "string":
                    for v in value:
                        string(v)
                else:
                    for v in value:
                        walk(v)
            elif "[" in typ and typ.endswith("]") and typ.split("[")[0] in sizes:
                prim(sizes[typ.split("[")[0]], int(typ.split("[")[1][:-1]))
            else:
                walk(value)

    walk(msg)
    return spans


def _zero_padding(msg: Any, data: bytes) -> bytes:
    """`data` (= serialize_message(msg)) with its padding bytes set to zero, so that encoded
    messages are deterministic byte for byte (and templates compare equal across processes), and
    cut at the end of the data: serialize_message() may append slack that a normal publish does
    not send (and that rosbags' deserializer rejects)."""
    spans = _cdr_data_spans(msg)
    end = max(o + n for o, n in spans) if spans else 4
    if end > len(data):
        raise RuntimeError(f"CDR layout walk ended at {end}, message has {len(data)} bytes")
    data = data[:end]
    mask = bytearray(len(data))
    mask[:4] = b"\xff" * 4
    for o, n in spans:
        mask[o:o + n] = b"\xff" * n
    return bytes(b & m for b, m in zip(data, mask))


def locate_fields(probe: bytes, sentinels: Sequence[float], key: str) -> list[int]:
    """The offsets of the `sentinels` (packed little-endian doubles) in `probe`, a serialized
    message holding them whose padding and trailing slack are zeroed (`_zero_padding`): only the
    message's own data is searched. rclpy's serializer leaves padding and slack uninitialised,
    and a buffer it reuses may still hold an earlier probe's sentinels: searching the raw buffer
    found a sentinel twice in about one start in 180 ("cannot locate the field offsets")."""
    offsets = []
    for s in sentinels:
        packed = struct.pack("<d", s)
        off = probe.find(packed)
        if off < 0 or probe.find(packed, off + 1) >= 0:
            raise RuntimeError(f"{key}: cannot locate the field offsets in the CDR template")
        offsets.append(off)
    return offsets


class TopicCodec:
    """Stamped float vector <-> serialized message of one contract topic (Imu or JointState).

    `paths` are the message fields carried, in order; `names` the signal names. For a
    JointState vector the paths are position[0..n-1] and the message's `name` is `names`."""

    def __init__(self, topic: Topic, signals: Sequence[tuple[str, str]] | None = None) -> None:
        self.topic = topic
        self.cls = msg_class(topic.type)
        self.vector = topic.type == "sensor_msgs/msg/JointState"
        if self.vector:
            if not topic.names:
                raise ValueError(f"{topic.key}: a JointState topic needs `names` in the contract")
            self.names = tuple(topic.names)
            self.paths = tuple(f"position[{j}]" for j in range(len(self.names)))
        else:
            pairs = tuple(signals) if signals is not None else topic.signals
            self.paths = tuple(p for p, _ in pairs)
            self.names = tuple(s for _, s in pairs)
        self.n = len(self.names)
        self._getters = [attrgetter(p) for p in self.paths] if not self.vector else None
        tmpl = self._template_msg()
        sentinels = [_SENTINEL0 * (1.0 + 1e-3 * j) for j in range(self.n)]
        self._fill(tmpl, sentinels)
        raw = serialize_message(tmpl)
        if raw[:1] != b"\x00" or raw[1] != 1:
            raise RuntimeError("expected little-endian CDR from this rmw")
        offsets = locate_fields(_zero_padding(tmpl, raw), sentinels, topic.key)
        self._fill(tmpl, [0.0] * self.n)
        self.template = _zero_padding(tmpl, serialize_message(tmpl))
        self.offsets = tuple(offsets)
        self.contiguous = all(b - a == 8 for a, b in zip(offsets, offsets[1:]))
        # bytes [12, check_end) fix the layout: frame_id (and for JointState names + sizes)
        frame_len = struct.unpack_from("<I", self.template, 12)[0]
        self.check_end = offsets[0] if self.vector else 16 + frame_len
        self._check = self.template[12:self.check_end]
        self.size = len(self.template)
        # The whole message is ONE struct of (header, stamp, template bytes, value, template
        # bytes, value, ..., template bytes), values in offset order: encoding packs it in one
        # call (half the time of patching a copy), decoding reads the stamp, the bytes that fix
        # the layout and the values in one call (pad bytes for the rest of the template).
        order = sorted(range(self.n), key=offsets.__getitem__)
        pos, enc, dec = 12, ["<4siI"], ["<4xiI", f"{self.check_end - 12}s"]
        self._pieces: list[bytes | None] = []
        for j in order:
            o = offsets[j]
            if o < max(pos, self.check_end):
                raise RuntimeError(f"{topic.key}: overlapping fields in the CDR template")
            self._pieces.append(self.template[pos:o] or None)     # None: nothing between
            enc.append(f"{o - pos}sd" if o > pos else "d")
            dec.append(f"{o - max(pos, self.check_end)}xd")
            pos = o + 8
        self._head, self._tail = self.template[:4], self.template[pos:]
        self._order = tuple(order)
        self._pack = struct.Struct("".join(enc) + f"{self.size - pos}s").pack
        self._unpack = struct.Struct("".join(dec)).unpack_from
        self._in_order = order == list(range(self.n))
        # decode's values from the unpacked tuple (fields 0-2: sec, nanosec, layout bytes)
        self._values = (None if self._in_order else                 # n >= 2: a tuple
                        itemgetter(*(3 + order.index(j) for j in range(self.n))))

    def _template_msg(self) -> Any:
        msg = self.cls()
        msg.header.frame_id = self.topic.frame_id
        if self.vector:
            msg.name = list(self.names)
        else:
            msg.orientation_covariance[0] = -1.0             # no orientation (REP-145)
            if not any(p.startswith("angular_velocity") for p in self.paths):
                msg.angular_velocity_covariance[0] = -1.0     # accelerometer only
        return msg

    def _fill(self, msg: Any, values: Sequence[float]) -> None:
        if self.vector:
            msg.position = [float(v) for v in values]
        else:
            for p, v in zip(self.paths, values):
                _set_path(msg, p, float(v))

    # -- encoding
    def encode(self, stamp: int, values: Sequence[float] | np.ndarray) -> bytes:
        """Serialized message with header.stamp = `stamp` (ns) carrying `values`."""
        sec, nsec = divmod(stamp, 1_000_000_000)
        if isinstance(values, np.ndarray):
            values = values.tolist()
        if self.contiguous and self._in_order and self._pieces[0] is not None:
            return self._pack(self._head, sec, nsec, self._pieces[0], *values, self._tail)
        args = [self._head, sec, nsec]
        for piece, j in zip(self._pieces, self._order):
            if piece is not None:
                args.append(piece)
            args.append(values[j])
        args.append(self._tail)
        return self._pack(*args)

    def row_encoder(self, index: Sequence[int]) -> Callable[[int, int, Sequence[float]], bytes]:
        """`encode` of the message whose values are row[index[0]], row[index[1]], ... of a
        longer row, called as f(sec, nanosec, row) with the stamp split once: the plant's five
        sensor messages of one readings row share one divmod, and a message of the usual
        layouts is one pack, without a list per message. One or two values (every sensor
        topic of the contract) are spelled out: ~0.1 us a message, against ~0.17 us through an
        itemgetter and ~0.5 us through `encode`."""
        pack, head, pieces, tail = self._pack, self._head, tuple(self._pieces), self._tail
        rows = tuple(index[j] for j in self._order)          # the row's values in offset order
        if len(rows) == 1 and pieces[0] is not None:
            (p0,), (i0,) = pieces, rows
            return lambda sec, nsec, row: pack(head, sec, nsec, p0, row[i0], tail)
        if len(rows) == 2 and pieces[0] is not None:
            (p0, p1), (i0, i1) = pieces, rows
            if p1 is None:                                   # adjacent (a JointState's)
                return lambda sec, nsec, row: pack(head, sec, nsec, p0, row[i0], row[i1], tail)
            # template bytes before each (an Imu's gyro and accelerometer axes)
            return lambda sec, nsec, row: pack(head, sec, nsec, p0, row[i0], p1, row[i1], tail)
        pick = itemgetter(*index) if len(index) > 1 else (lambda row: (row[index[0]],))
        if self.contiguous and self._in_order and pieces[0] is not None:
            piece = pieces[0]
            return lambda sec, nsec, row: pack(head, sec, nsec, piece, *pick(row), tail)
        return lambda sec, nsec, row: self.encode(sec * 1_000_000_000 + nsec, list(pick(row)))

    def to_msg(self, stamp: int, values: Sequence[float]) -> Any:
        """The same as a message object (convenience, not on the hot path)."""
        return deserialize_message(self.encode(stamp, values), self.cls)

    # -- decoding
    def fast(self, data: bytes) -> bool:
        """True if `data` has the template's layout, so fixed offsets apply."""
        return (len(data) == self.size and data[1] == 1
                and data[12:self.check_end] == self._check)

    def decode(self, data: bytes) -> tuple[int, tuple[float, ...]]:
        """(stamp ns, values) of a serialized message (fixed offsets when `fast`)."""
        if len(data) == self.size and data[1] == 1:
            r = self._unpack(data)
            if r[2] == self._check:
                return (r[0] * 1_000_000_000 + r[1],
                        r[3:] if self._values is None else self._values(r))
        return self.decode_msg(deserialize_message(bytes(data), self.cls))

    def decode_msg(self, msg: Any) -> tuple[int, tuple[float, ...]]:
        """(stamp ns, values) of a message object (rclpy or rosbags). JointState entries are
        matched by name; a missing name is an error."""
        stamp = stamp_ns(msg)
        if self.vector:
            names = list(msg.name)
            pos = list(msg.position)
            if names == list(self.names) and len(pos) == self.n:
                return stamp, tuple(float(v) for v in pos)
            index = {n: j for j, n in enumerate(names)}
            missing = [n for n in self.names if n not in index]
            if missing or len(pos) != len(names):
                raise ValueError(f"{self.topic.name}: message lacks {missing or 'positions'}; "
                                 f"expected names {list(self.names)}")
            return stamp, tuple(float(pos[index[n]]) for n in self.names)
        return stamp, tuple(float(g(msg)) for g in self._getters)


class SensorCodec:
    """The five sensor topics <-> one SensorReadings row (field order of SensorReadings)."""

    def __init__(self, contract: Contract | None = None) -> None:
        contract = contract or load_contract()
        check_contract(contract)
        fmap = field_map(contract)
        self.keys = tuple(SENSOR_TOPICS)
        self.codecs = {k: TopicCodec(contract[k], fmap[k]) for k in self.keys}
        order = SensorReadings.names()
        self.index = {k: tuple(order.index(s) for _, s in fmap[k]) for k in self.keys}

    def encode(self, stamp: int, row: Sequence[float]) -> dict[str, bytes]:
        """SensorReadings row -> serialized message per topic key."""
        return {k: self.codecs[k].encode(stamp, [row[i] for i in self.index[k]])
                for k in self.keys}

    def decode_into(self, key: str, data: bytes, row: np.ndarray) -> int:
        """Decode topic `key`'s message into `row` (a SensorReadings row); returns the stamp."""
        stamp, values = self.codecs[key].decode(data)
        for i, v in zip(self.index[key], values):
            row[i] = v
        return stamp


@cache
def codec(key: str) -> TopicCodec:
    """The codec of a JointState vector topic of the contract (truth, current_cmd, ...), or of a
    sensor topic."""
    contract = load_contract()
    check_contract(contract)
    if key in SENSOR_TOPICS:
        return TopicCodec(contract[key], field_map(contract)[key])
    return TopicCodec(contract[key])


def check_contract(contract: Contract | None = None) -> None:
    """The sensor topics carry each `SensorReadings` field once (ValueError otherwise; the truth
    names are checked against `signals.GroundTruth` by load_contract). Every codec is built
    after this check."""
    field_map(contract or load_contract())


def truth_from_row(row: Sequence[float]) -> GroundTruth:
    return GroundTruth.from_matrix(np.asarray(row, dtype=float)[None, :])
