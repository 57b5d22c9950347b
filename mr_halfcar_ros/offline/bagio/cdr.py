"""Bulk decoding of little-endian CDR ``sensor_msgs/msg/JointState`` messages with numpy.

A topic's messages all share one byte layout, because its names are fixed: the layout (where
the stamp and the ``position`` doubles sit) is parsed from one template message following
XCDR1's alignment rules (OMG DDS-XTypes 1.3, 7.4.3: each primitive aligned to its size,
*relative to the payload after the 4-byte encapsulation header*: the float64 array starts at
``4 + align8(offset - 4)``). Every message is then checked byte for byte against the template
where the layout is fixed, and the stamps and positions are read with one strided view per
batch of messages.
"""
from __future__ import annotations

import functools
import struct
from dataclasses import dataclass, field

import numpy as np

CDR_LE = b"\x00\x01"          # encapsulation kind: plain CDR, little endian
_U32 = struct.Struct("<I")


def _align(p: int, n: int) -> int:
    """Align payload offset `p` (counted from the start of the message, header included) to `n`
    relative to the payload, which starts after the 4-byte encapsulation header."""
    return 4 + (p - 4 + n - 1) // n * n


class _Ranges:
    """Byte ranges [a, b) that fix a layout, adjacent ones merged."""

    def __init__(self) -> None:
        self.ranges: list[list[int]] = [[0, 2]]          # encapsulation kind (options: padding)

    def mark(self, a: int, b: int) -> None:
        if self.ranges[-1][1] == a:
            self.ranges[-1][1] = b
        else:
            self.ranges.append([a, b])


def _u32(data: bytes, at: int, fixed: _Ranges) -> int:
    if at + 4 > len(data):
        raise IndexError
    fixed.mark(at, at + 4)
    return _U32.unpack_from(data, at)[0]


def _string(data: bytes, at: int, fixed: _Ranges) -> tuple[str, int]:
    """A CDR string (u32 length including the NUL, characters, NUL) at aligned `at`."""
    at = _align(at, 4)
    n = _u32(data, at, fixed)
    if n == 0 or at + 4 + n > len(data) or data[at + 3 + n] != 0:
        raise ValueError
    fixed.mark(at + 4, at + 4 + n)
    return data[at + 4:at + 3 + n].decode(), at + 4 + n


@dataclass(frozen=True, eq=False)
class JointStateLayout:
    """Byte layout of one little-endian CDR JointState (parsed from a template message).

    `static` are the byte ranges that fix the layout (encapsulation kind, string lengths and
    characters, sequence lengths): every message of this layout has them identical to the
    template. Not compared: the stamp and the position doubles (the data), alignment padding
    and bytes after the end of the message (rmw_fastrtps leaves uninitialised bytes there, e.g.
    8 trailing bytes and the padding after frame_id: they differ between serializations)."""
    length: int
    frame_id: str
    names: tuple[str, ...]
    pos_start: int
    pos_count: int
    static: tuple[tuple[int, int], ...]
    template: bytes = field(repr=False)

    @property
    def pos_end(self) -> int:
        return self.pos_start + 8 * self.pos_count

    @functools.cached_property
    def _masks(self) -> tuple[bool, np.ndarray, np.ndarray]:
        """(usable, mask, masked template) as little-endian 32-bit words (length % 4 == 0)."""
        if self.length % 4:
            return False, np.empty(0, "<u4"), np.empty(0, "<u4")
        m = np.zeros(self.length, dtype=np.uint8)
        for a, b in self.static:
            m[a:b] = 0xFF
        mask = m.view("<u4")
        return True, mask, np.frombuffer(self.template, dtype="<u4") & mask

    @classmethod
    def parse(cls, data: bytes) -> JointStateLayout | None:
        """None if `data` is not a little-endian CDR JointState this decoder understands.
        Fields: header (stamp: sec i32, nanosec u32; frame_id string), name string[],
        position, velocity, effort float64[] (sensor_msgs/msg/JointState)."""
        fixed = _Ranges()
        try:
            if data[:2] != CDR_LE:
                return None
            frame_id, p = _string(data, 12, fixed)     # after stamp.sec, stamp.nanosec
            p = _align(p, 4)
            count = _u32(data, p, fixed)
            p += 4
            names = []
            for _ in range(count):
                name, p = _string(data, p, fixed)
                names.append(name)
            p = _align(p, 4)
            n_pos = _u32(data, p, fixed)
            p += 4
            if n_pos:
                p = _align(p, 8)
            pos_start = p
            p += 8 * n_pos
            for _ in range(2):                      # velocity, effort: compared whole
                p = _align(p, 4)
                n = _u32(data, p, fixed)
                p += 4
                if n:
                    p = _align(p, 8)
                    fixed.mark(p, p + 8 * n)
                    p += 8 * n
            if p > len(data):
                return None
            return cls(len(data), frame_id, tuple(names), pos_start, n_pos,
                       tuple((a, b) for a, b in fixed.ranges), bytes(data))
        except (IndexError, ValueError, UnicodeDecodeError, struct.error):
            return None

    def decode(self, buf: np.ndarray, data_off: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bulk decode of the messages of length `self.length` at `data_off` in `buf`:
        (stamp ns int64, values (n, pos_count), matches-template mask)."""
        rows = np.lib.stride_tricks.sliding_window_view(buf, self.length)[data_off]   # (n, L) copy
        words, mask, want = self._masks
        if words:       # 4 bytes at a time: (row & mask) == (template & mask)
            ok = np.all((rows.view("<u4") & mask) == want, axis=1)
            sec = rows.view("<i4")[:, 1].astype(np.int64)
            nsec = rows.view("<u4")[:, 2].astype(np.int64)
        else:
            tmpl = np.frombuffer(self.template, dtype=np.uint8)
            ok = np.ones(data_off.shape[0], dtype=bool)
            for a, b in self.static:
                ok &= np.all(rows[:, a:b] == tmpl[a:b], axis=1)
            st = np.ascontiguousarray(rows[:, 4:12])
            sec = st[:, 0:4].copy().view("<i4")[:, 0].astype(np.int64)
            nsec = st[:, 4:8].copy().view("<u4")[:, 0].astype(np.int64)
        values = np.ascontiguousarray(rows[:, self.pos_start:self.pos_end]).view("<f8")
        return sec * 1_000_000_000 + nsec, values, ok
