"""Reading recorded bags for the offline analysis (pure Python + numpy; no rclpy).

Two decoders of the stamped-named-vector topics (``sensor_msgs/msg/JointState``, see
msg_configs/topics.yaml), which must give identical arrays (a test checks it):

* **fast** (default): the raw CDR bytes of every message of a topic are decoded in bulk with numpy.
  A topic's messages all share one byte layout, because its names are fixed: the layout (where
  the stamp and the ``position`` doubles sit) is parsed from the first message, following XCDR1's
  alignment rules (each primitive aligned to its size, *relative to the payload after the 4-byte
  encapsulation header*: the float64 array starts at ``4 + align8(offset - 4)``). Every message is
  then checked byte for byte against that template (same length, same encapsulation header,
  frame_id, names, array lengths, trailing bytes), and the stamps and positions are read with one
  strided ``np.frombuffer`` view per chunk. A message whose layout differs is decoded on its own by
  rosbags' deserializer (counted in ``VectorSeries.n_fallback``). The template itself is checked
  once against rosbags' deserializer.
  For MCAP storage (what the recorder writes) the bytes come straight from the file's chunks via
  their message indexes (``mmap``; chunks decompressed if lz4/zstd), skipping every other topic
  without touching it; other storage (sqlite3, per-message compression) feeds the same bulk
  decoder from ``AnyReader``'s raw messages.
* **slow** (``slow=True``): ``rosbags.highlevel.AnyReader`` and its deserializer, message by message.

Ordering: messages come in bag (log-time) order, ties in file order, as ``AnyReader`` yields them.

Damaged input raises :class:`BagError` (one line, meant for the user). A truncated MCAP file
(recording cut off: no footer/summary, a record running past the end of the file) raises
:class:`TruncatedBagError`, which says what is recoverable: every chunk that is complete up to the
cut. ``Bag(path, recover=True)`` reads those chunks (and nothing of the incomplete one).
"""
from __future__ import annotations

import functools
import mmap
import os
import struct
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
JOINT_STATE = "sensor_msgs/msg/JointState"
CDR_LE = b"\x00\x01"          # encapsulation kind: plain CDR, little endian

Progress = Callable[[int, int], None]     # (bytes done, bytes total)

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")               # MCAP record: opcode, length
_MSG = struct.Struct("<HIQQ")             # message record body: channel, sequence, log, publish
_CHUNK = struct.Struct("<QQQI")           # chunk body: start, end, uncompressed size, crc


class BagError(Exception):
    """The input is not a readable bag, or lacks what is asked of it. One line, for the user."""


class TruncatedBagError(BagError):
    """An MCAP file that was cut off. `recoverable` describes what `recover=True` would read."""

    def __init__(self, message: str, recoverable: Recoverable):
        super().__init__(message)
        self.recoverable = recoverable


@dataclass(frozen=True)
class Recoverable:
    file: str
    size: int                 # bytes in the file
    complete_bytes: int       # bytes up to the end of the last complete record
    chunks: int               # complete chunks
    messages: int             # messages in them
    start_ns: int
    end_ns: int

    def what(self) -> str:
        """What the complete chunks hold, e.g. '3 complete chunk(s) with 5000 messages (...)'."""
        span = (self.end_ns - self.start_ns) / 1e9 if self.chunks else 0.0
        return (f"{self.chunks} complete chunk(s) with {self.messages} messages "
                f"({span:.3f} s of recording)")

    def describe(self) -> str:
        if not self.chunks:
            return "nothing is recoverable (no complete chunk)"
        return f"{self.what()} are recoverable"


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int


@dataclass
class VectorSeries:
    """One stamped-named-vector topic: ``values[k, j]`` is ``position[j]`` of message k,
    labelled ``names[j]``."""
    topic: str
    names: tuple[str, ...]
    log_time: np.ndarray          # int64 ns, the bag's receive time
    stamp: np.ndarray             # int64 ns, header.stamp
    values: np.ndarray            # float64 (n, len(names))
    n_fallback: int = 0           # messages the fast path handed to rosbags' deserializer
    path: str = "fast"            # "fast" (bulk numpy) or "slow" (rosbags, message by message)

    def __len__(self) -> int:
        return int(self.stamp.shape[0])

    def column(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"{self.topic}: no field {name!r}; has {', '.join(self.names)}") from None


# --- locating the storage files ------------------------------------------------------------

@dataclass(frozen=True)
class _Layout:
    path: Path                            # what the user named
    kind: str                             # "mcap" | "sqlite3"
    files: tuple[Path, ...]
    metadata: dict | None                 # metadata.yaml's rosbag2_bagfile_information
    reader_path: Path                     # what AnyReader opens


def _sniff(path: Path) -> bytes:
    try:
        with path.open("rb") as fh:
            return fh.read(16)
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None


def _locate(path: Path) -> _Layout:
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_file():
        head = _sniff(path)
        if head.startswith(MCAP_MAGIC):
            if path.suffix != ".mcap":
                raise BagError(f"{path}: an MCAP file must be named *.mcap")
            return _Layout(path, "mcap", (path,), None, path)
        if head.startswith(SQLITE_MAGIC) and path.suffix == ".db3":
            return _Layout(path, "sqlite3", (path,), None, path)
        if not head:
            raise BagError(f"{path}: not a ROS 2 bag (empty file)")
        raise BagError(f"{path}: not a ROS 2 bag (neither a rosbag2 directory nor an MCAP/sqlite3 file)")
    meta_file = path / "metadata.yaml"
    if not meta_file.is_file():
        # a recorder that was killed leaves its storage file without metadata.yaml
        mcaps = sorted(path.glob("*.mcap"))
        if len(mcaps) == 1 and _sniff(mcaps[0]).startswith(MCAP_MAGIC):
            return _Layout(path, "mcap", (mcaps[0],), None, mcaps[0])
        if mcaps:
            raise BagError(f"{path}: no metadata.yaml and {len(mcaps)} .mcap files: which "
                           f"order? (analyse them one by one)")
        raise BagError(f"{path}: not a ROS 2 bag (no metadata.yaml, no .mcap file)")
    try:
        data = yaml.load(meta_file.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        info = data["rosbag2_bagfile_information"]
        storage = info["storage_identifier"]
        rel = info["relative_file_paths"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{meta_file}: not a rosbag2 metadata file "
                       f"({type(exc).__name__}: {exc})") from None
    if storage not in ("mcap", "sqlite3"):
        raise BagError(f"{path}: storage {storage!r} is not supported (mcap or sqlite3)")
    files = tuple(path / Path(r).name for r in rel)
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise BagError(f"{path}: storage file(s) missing: {', '.join(missing)}")
    if str(info.get("compression_mode") or "").lower() != "file":   # else zstd-compressed files
        for f in files:
            head = _sniff(f)
            magic = MCAP_MAGIC if storage == "mcap" else SQLITE_MAGIC
            if not head.startswith(magic):
                raise BagError(f"{f}: not an {storage} file (bad magic)")
    return _Layout(path, storage, files, info, path)


# --- MCAP, read directly -------------------------------------------------------------------

@dataclass
class _Chunk:
    data_offset: int              # where the (compressed) records start in the file
    compressed_size: int
    uncompressed_size: int
    compression: str
    crc: int
    start_ns: int
    end_ns: int
    index: dict[int, np.ndarray] | None = None     # channel -> (k, 2) uint64 (log time, offset)
    _walk: dict[int, list[int]] | None = None       # channel -> record offsets (no index)


@dataclass
class _Channel:
    id: int
    topic: str
    schema: str
    encoding: str


def _decompress(data, compression: str, size: int) -> bytes:
    if compression == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[no-redef]
        return zstd.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress as lz4_decompress
        return lz4_decompress(data)
    raise BagError(f"unsupported MCAP chunk compression {compression!r}")


class _McapFile:
    """The records of one MCAP file, located by one pass over its top-level records (chunks are
    skipped, not read). Works on cut-off files too: it stops at the first incomplete record."""

    def __init__(self, path: Path):
        self.path = path
        self._fh = path.open("rb")
        self.size = os.fstat(self._fh.fileno()).st_size
        if self.size < len(MCAP_MAGIC) + 9:
            self._fh.close()
            raise BagError(f"{path}: not an MCAP file (only {self.size} bytes)")
        self.mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        self.buf = np.frombuffer(self.mm, dtype=np.uint8)
        self.channels: dict[int, _Channel] = {}
        self.schemas: dict[int, tuple[str, str, str]] = {}
        self.chunks: list[_Chunk] = []
        self.loose: list[int] = []        # message records outside chunks (file offsets)
        self.complete = False             # footer and closing magic found
        self.complete_bytes = 0
        self._scan()

    def close(self) -> None:
        self.buf = None  # type: ignore[assignment]
        try:
            self.mm.close()
        except BufferError:     # a view is still alive somewhere; the GC will unmap it
            pass
        self._fh.close()

    # records
    def _scan(self) -> None:
        mm, size = self.mm, self.size
        if mm[:8] != MCAP_MAGIC:
            raise BagError(f"{self.path}: not an MCAP file (bad magic)")
        pos = 8
        while True:
            if pos + 9 > size:
                break
            op, length = _REC.unpack_from(mm, pos)
            body = pos + 9
            end = body + length
            if end > size:
                break
            if op == 0x06:
                if length < 40:
                    raise BagError(f"{self.path}: corrupt MCAP chunk record at byte {pos}")
                start_ns, end_ns, usize, crc = _CHUNK.unpack_from(mm, body)
                (clen,) = _U32.unpack_from(mm, body + 28)
                comp = bytes(mm[body + 32: body + 32 + clen]).decode()
                (csize,) = _U64.unpack_from(mm, body + 32 + clen)
                data_offset = body + 40 + clen
                if data_offset + csize > end:
                    raise BagError(f"{self.path}: corrupt MCAP chunk record at byte {pos}")
                self.chunks.append(_Chunk(data_offset, csize, usize, comp, crc, start_ns, end_ns))
            elif op == 0x07:
                if self.chunks:
                    (cid,) = _U16.unpack_from(mm, body)
                    (nbytes,) = _U32.unpack_from(mm, body + 2)
                    arr = np.frombuffer(mm, dtype="<u8", count=nbytes // 8, offset=body + 6)
                    ch = self.chunks[-1]
                    if ch.index is None:
                        ch.index = {}
                    ch.index[cid] = arr.reshape(-1, 2).copy()
            elif op == 0x05:
                self.loose.append(pos)
            elif op in (0x03, 0x04):
                self._meta_record(op, mm, body)
            elif op == 0x02:          # footer
                self.complete = end + 8 <= size and mm[end:end + 8] == MCAP_MAGIC
                self.complete_bytes = end + 8 if self.complete else pos
                return
            pos = end
            self.complete_bytes = pos

    def _meta_record(self, op: int, mm, body: int) -> None:
        def string(p: int) -> tuple[str, int]:
            (n,) = _U32.unpack_from(mm, p)
            return bytes(mm[p + 4:p + 4 + n]).decode(errors="replace"), p + 4 + n
        if op == 0x03:
            (sid,) = _U16.unpack_from(mm, body)
            name, p = string(body + 2)
            enc, p = string(p)
            (n,) = _U32.unpack_from(mm, p)
            self.schemas[sid] = (name, enc, bytes(mm[p + 4:p + 4 + n]).decode(errors="replace"))
        else:
            cid, sid = struct.unpack_from("<HH", mm, body)
            topic, p = string(body + 4)
            enc, p = string(p)
            schema = self.schemas.get(sid, ("", "", ""))[0]
            self.channels.setdefault(cid, _Channel(cid, topic, schema, enc))

    def recoverable(self) -> Recoverable:
        msgs = 0
        for ch in self.chunks:
            if ch.index is not None:
                msgs += sum(len(v) for v in ch.index.values())
            else:
                msgs += sum(len(v) for v in self._walk_chunk(ch).values())
        return Recoverable(str(self.path), self.size, self.complete_bytes, len(self.chunks), msgs,
                           min((c.start_ns for c in self.chunks), default=0),
                           max((c.end_ns for c in self.chunks), default=0))

    # chunk contents
    def chunk_bytes(self, ch: _Chunk) -> np.ndarray:
        raw = self.buf[ch.data_offset: ch.data_offset + ch.compressed_size]
        if ch.compression == "":
            data = raw
        else:
            data = np.frombuffer(_decompress(raw, ch.compression, ch.uncompressed_size), np.uint8)
        if data.shape[0] != ch.uncompressed_size:
            raise BagError(f"{self.path}: chunk at byte {ch.data_offset}: size mismatch")
        if ch.crc and zlib.crc32(data) != ch.crc:
            raise BagError(f"{self.path}: chunk at byte {ch.data_offset}: CRC mismatch")
        return data

    def _walk_chunk(self, ch: _Chunk, data: np.ndarray | None = None) -> dict[int, list[int]]:
        """Message record offsets per channel by walking the chunk's records (used when a chunk
        has no message index, e.g. the last chunk of a cut-off file; also finds the channels)."""
        if ch._walk is None:
            data = self.chunk_bytes(ch) if data is None else data
            mv = memoryview(data)
            out: dict[int, list[int]] = {}
            pos, size = 0, data.shape[0]
            while pos + 9 <= size:
                op, length = _REC.unpack_from(mv, pos)
                if pos + 9 + length > size:
                    raise BagError(f"{self.path}: corrupt record inside chunk at byte {ch.data_offset}")
                if op == 0x05:
                    (cid,) = _U16.unpack_from(mv, pos + 9)
                    out.setdefault(cid, []).append(pos)
                elif op in (0x03, 0x04):
                    self._meta_record(op, mv, pos + 9)
                pos += 9 + length
            ch._walk = out
        return ch._walk

    def discover_channels(self) -> None:
        """Channels of a cut-off file live inside its chunks (the summary is missing)."""
        indexed = {cid for ch in self.chunks if ch.index for cid in ch.index}
        for ch in self.chunks:
            if indexed and indexed <= set(self.channels):
                return
            self._walk_chunk(ch)

    def offsets(self, ch: _Chunk, cids: set[int], data: np.ndarray) -> np.ndarray:
        """Record offsets (file order) of the chunk's messages on channels `cids`."""
        if ch.index is not None:
            parts = [ch.index[c][:, 1] for c in cids if c in ch.index]
        else:
            walk = self._walk_chunk(ch, data)
            parts = [np.asarray(walk[c], dtype=np.uint64) for c in cids if c in walk]
        if not parts:
            return np.empty(0, dtype=np.int64)
        off = np.concatenate(parts).astype(np.int64)
        off.sort(kind="stable")
        return off


def _records(buf: np.ndarray, rec_off: np.ndarray, where: str
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(log_time, data offset, data length) of the message records at `rec_off` in `buf`."""
    if rec_off.size == 0:
        e = np.empty(0, dtype=np.int64)
        return e, e, e
    if rec_off.min() < 0 or rec_off.max() + 31 > buf.shape[0]:
        raise BagError(f"{where}: message index points outside its chunk")
    head = np.lib.stride_tricks.sliding_window_view(buf, 31)[rec_off]
    if not np.all(head[:, 0] == 0x05):
        raise BagError(f"{where}: message index does not point at message records")
    length = np.ascontiguousarray(head[:, 1:9]).view("<u8")[:, 0].astype(np.int64)
    log_time = np.ascontiguousarray(head[:, 15:23]).view("<u8")[:, 0].astype(np.int64)
    data_len = length - 22
    if np.any(data_len < 0) or np.any(rec_off + 31 + data_len > buf.shape[0]):
        raise BagError(f"{where}: message record runs past its chunk")
    return log_time, rec_off + 31, data_len


# --- the bulk JointState decoder -----------------------------------------------------------

def _align(p: int, n: int) -> int:
    """Align payload offset `p` (counted from the start of the message, header included) to `n`
    relative to the payload, which starts after the 4-byte encapsulation header."""
    return 4 + (p - 4 + n - 1) // n * n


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
        """None if `data` is not a little-endian CDR JointState this decoder understands."""
        ranges: list[list[int]] = [[0, 2]]          # encapsulation kind (options: padding)

        def mark(a: int, b: int) -> None:
            if ranges[-1][1] == a:
                ranges[-1][1] = b
            else:
                ranges.append([a, b])

        try:
            if data[:2] != CDR_LE:
                return None
            p = 12                                  # after stamp.sec, stamp.nanosec

            def u32(at: int) -> int:
                if at + 4 > len(data):
                    raise IndexError
                mark(at, at + 4)
                return _U32.unpack_from(data, at)[0]

            def string(at: int) -> tuple[str, int]:
                at = _align(at, 4)
                n = u32(at)
                if n == 0 or at + 4 + n > len(data) or data[at + 3 + n] != 0:
                    raise ValueError
                mark(at + 4, at + 4 + n)
                return data[at + 4:at + 3 + n].decode(), at + 4 + n

            frame_id, p = string(p)
            p = _align(p, 4)
            count = u32(p)
            p += 4
            names = []
            for _ in range(count):
                name, p = string(p)
                names.append(name)
            p = _align(p, 4)
            n_pos = u32(p)
            p += 4
            if n_pos:
                p = _align(p, 8)
            pos_start = p
            p += 8 * n_pos
            for _ in range(2):                      # velocity, effort: compared whole
                p = _align(p, 4)
                n = u32(p)
                p += 4
                if n:
                    p = _align(p, 8)
                    mark(p, p + 8 * n)
                    p += 8 * n
            if p > len(data):
                return None
            return cls(len(data), frame_id, tuple(names), pos_start, n_pos,
                       tuple((a, b) for a, b in ranges), bytes(data))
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


def deserialize_cdr(typestore, raw: bytes, typename: str):
    """rosbags' CDR deserializer, tolerant of bytes after the end of the message.

    ``Typestore.deserialize_cdr`` rejects a message followed by more than 3 bytes; rclpy with
    rmw_fastrtps (Jazzy) produces messages with trailing bytes beyond that (e.g. JointState: 8),
    which rclpy itself reads fine. This runs the same generated deserializer and only requires
    that the message fits in `raw`."""
    from rosbags.serde import SerdeError
    if len(raw) < 4 or bytes(raw[:2]) not in (b"\x00\x00", b"\x00\x01"):
        raise SerdeError("Invalid or unsupported CDR encapsulation.")
    msgdef = typestore.get_msgdef(typename)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    try:
        message, pos = func(memoryview(raw)[4:], 0, msgdef.cls, typestore)
    except (struct.error, UnicodeDecodeError, ValueError, IndexError) as exc:
        raise SerdeError(f"Could not deserialize {typename!r}: {exc}") from exc
    if pos + 4 > len(raw):
        raise SerdeError(f"CDR message too short for {typename!r}.")
    return message


_TYPESTORE = None


def _typestore():
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def _deserialize_joint_state(raw: bytes, typestore=None) -> tuple[int, tuple[str, ...], np.ndarray]:
    try:
        msg = deserialize_cdr(typestore or _typestore(), raw, JOINT_STATE)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds on bad bytes
        raise BagError(f"undecodable JointState message ({type(exc).__name__}: {exc})") from None
    st = msg.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec), tuple(msg.name),
            np.asarray(msg.position, dtype=np.float64))


def _order_columns(topic: str, got: tuple[str, ...], want: Sequence[str] | None) -> np.ndarray | None:
    """Column permutation taking `got` to `want` (None: keep)."""
    if want is None or tuple(want) == got:
        return None
    if sorted(got) != sorted(want):
        raise BagError(f"topic {topic}: JointState names {list(got)} do not match the contract's "
                       f"{list(want)}")
    return np.array([got.index(n) for n in want])


class _VectorAccumulator:
    """Collects (log_time, stamp, values) of one topic from byte buffers, bulk where possible."""

    def __init__(self, topic: str, names: Sequence[str] | None):
        self.topic = topic
        self.want = tuple(names) if names is not None else None
        self.layout: JointStateLayout | None = None
        self.layout_checked = False
        self.parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.n_fallback = 0
        self.names: tuple[str, ...] | None = self.want

    def _single(self, raw: bytes) -> tuple[int, np.ndarray]:
        stamp, got, pos = _deserialize_joint_state(raw)
        if len(pos) != len(got):
            raise BagError(f"topic {self.topic}: a message has {len(got)} names but "
                           f"{len(pos)} positions")
        perm = _order_columns(self.topic, got, self.want)
        if self.names is None:
            self.names = got
        elif perm is None and got != self.names:
            perm = _order_columns(self.topic, got, self.names)
        return stamp, pos if perm is None else pos[perm]

    def add(self, buf: np.ndarray, log_time: np.ndarray, data_off: np.ndarray, data_len: np.ndarray
            ) -> None:
        n = data_off.shape[0]
        if n == 0:
            return
        if self.layout is None and not self.layout_checked:
            self.layout_checked = True
            first = bytes(buf[data_off[0]:data_off[0] + data_len[0]])
            layout = JointStateLayout.parse(first)
            if layout is not None:
                if len(layout.names) != layout.pos_count:
                    layout = None
                else:
                    _order_columns(self.topic, layout.names, self.want)     # fail early
                    stamp, vals = self._single(first)                       # the template, checked
                    s2, v2, ok = layout.decode(np.frombuffer(first, np.uint8), np.array([0]))
                    perm = _order_columns(self.topic, layout.names, self.names)
                    v2 = v2 if perm is None else v2[:, perm]
                    if not (ok[0] and s2[0] == stamp and np.array_equal(v2[0], vals, equal_nan=True)):
                        raise RuntimeError(f"bagio: bulk decoder disagrees with rosbags on {self.topic}")
            self.layout = layout
        lay = self.layout
        if lay is not None and np.all(data_len == lay.length):      # the usual case: one layout
            s, v, ok = lay.decode(buf, data_off)
            if ok.all():
                perm = _order_columns(self.topic, lay.names, self.names)
                self.parts.append((log_time, s, v if perm is None else v[:, perm]))
                return
        stamps = np.empty(n, dtype=np.int64)
        width = len(self.names) if self.names is not None else None
        values = None
        good = np.zeros(n, dtype=bool)
        if lay is not None:
            same = np.flatnonzero(data_len == lay.length)
            if same.size:
                s, v, ok = lay.decode(buf, data_off[same])
                perm = _order_columns(self.topic, lay.names, self.names)
                if perm is not None:
                    v = v[:, perm]
                idx = same[ok]
                stamps[idx] = s[ok]
                values = np.empty((n, v.shape[1]), dtype=np.float64)
                values[idx] = v[ok]
                good[idx] = True
        bad = np.flatnonzero(~good)
        for k in bad:
            raw = bytes(buf[data_off[k]:data_off[k] + data_len[k]])
            st, vals = self._single(raw)
            if values is None:
                width = len(vals)
                values = np.empty((n, width), dtype=np.float64)
            if vals.shape[0] != values.shape[1]:
                raise BagError(f"topic {self.topic}: messages carry different numbers of values")
            stamps[k], values[k] = st, vals
        self.n_fallback += int(bad.size)
        self.parts.append((log_time, stamps, values))

    def result(self) -> VectorSeries:
        if not self.parts:
            width = len(self.names) if self.names is not None else 0
            return VectorSeries(self.topic, self.names or (), np.empty(0, np.int64),
                                np.empty(0, np.int64), np.empty((0, width)), 0, "fast")
        log_time = np.concatenate([p[0] for p in self.parts])
        stamps = np.concatenate([p[1] for p in self.parts])
        values = np.concatenate([p[2] for p in self.parts])
        order = np.argsort(log_time, kind="stable")
        if np.any(order != np.arange(order.shape[0])):
            log_time, stamps, values = log_time[order], stamps[order], values[order]
        return VectorSeries(self.topic, tuple(self.names or ()), log_time, stamps, values,
                            self.n_fallback, "fast")


# --- the bag ------------------------------------------------------------------------------

class Bag:
    """A recorded bag (rosbag2 directory, or a bare .mcap / .db3 storage file)."""

    def __init__(self, path: str | os.PathLike, *, recover: bool = False):
        self.path = Path(path)
        self.layout = _locate(self.path)
        self.recover = recover
        self._mcap: list[_McapFile] = []
        self.truncated: Recoverable | None = None
        self._any = None
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    def _open(self) -> None:
        if self._fast_mcap():
            for f in self.layout.files:
                mf = _McapFile(f)
                self._mcap.append(mf)
                if not mf.complete:
                    rec = mf.recoverable()
                    if not self.recover:
                        raise TruncatedBagError(
                            f"{f}: truncated MCAP file (cut off at byte {mf.complete_bytes} of "
                            f"{mf.size}, no footer): {rec.describe()}; rerun with --recover to "
                            f"analyse them", rec)
                    self.truncated = rec
                    mf.discover_channels()
        self.topics = self._topics()

    @property
    def _reader(self):
        """rosbags' AnyReader, opened on first use (None for a truncated bag, which it cannot
        open: that is read by the MCAP walker alone)."""
        if self._any is None and self.truncated is None:
            from rosbags.highlevel import AnyReader
            from rosbags.typesys import Stores, get_typestore
            try:
                reader = AnyReader([self.layout.reader_path],
                                   default_typestore=get_typestore(Stores.ROS2_JAZZY))
                reader.open()
            except Exception as exc:  # noqa: BLE001 - rosbags' errors differ by storage
                msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise BagError(f"{self.path}: not a readable ROS 2 bag ({msg})") from None
            self._any = reader
        return self._any

    def _topics(self) -> dict[str, TopicInfo]:
        if not self._mcap:
            return {name: TopicInfo(name, info.msgtype or "", int(info.msgcount))
                    for name, info in self._reader.topics.items()}
        out: dict[str, TopicInfo] = {}
        for mf in self._mcap:
            counts: dict[int, int] = {}
            for ch in mf.chunks:
                src = ch.index if ch.index is not None else mf._walk_chunk(ch)
                for cid, v in src.items():
                    counts[cid] = counts.get(cid, 0) + len(v)
            for pos in mf.loose:
                cid = _U16.unpack_from(mf.mm, pos + 9)[0]
                counts[cid] = counts.get(cid, 0) + 1
            for cid, chan in mf.channels.items():
                prev = out.get(chan.topic)
                out[chan.topic] = TopicInfo(chan.topic, chan.schema,
                                            (prev.count if prev else 0) + counts.get(cid, 0))
        return out

    def close(self) -> None:
        if self._any is not None:
            try:
                self._any.close()
            except Exception:  # noqa: BLE001
                pass
            self._any = None
        for mf in self._mcap:
            mf.close()
        self._mcap = []

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def size_bytes(self) -> int:
        return sum(f.stat().st_size for f in self.layout.files)

    @property
    def custom_data(self) -> dict:
        if self.layout.metadata is not None:
            return dict(self.layout.metadata.get("custom_data") or {})
        return {}

    def require(self, topic: str, msgtype: str) -> TopicInfo:
        info = self.topics.get(topic)
        if info is None:
            have = ", ".join(sorted(self.topics)) or "none"
            raise BagError(f"{self.path}: no topic {topic} ({msgtype}) in the bag; it has: {have}")
        if info.msgtype and info.msgtype != msgtype:
            raise BagError(f"{self.path}: topic {topic} is {info.msgtype}, expected {msgtype}")
        return info

    def _fast_mcap(self) -> bool:
        if self.layout.kind != "mcap":
            return False
        mode = (self.layout.metadata or {}).get("compression_mode", "") or ""
        return mode.lower() in ("", "none")

    # --- raw bytes -------------------------------------------------------------------------
    def _mcap_cids(self, mf: _McapFile, topic: str) -> set[int]:
        cids = set()
        for c in mf.channels.values():
            if c.topic == topic:
                if c.encoding != "cdr":
                    raise BagError(f"{mf.path}: topic {topic} is encoded {c.encoding!r}, not cdr")
                cids.add(c.id)
        return cids

    def _iter_mcap(self, topic: str, progress: Progress | None
                   ) -> Iterable[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Per chunk: (buffer, log_time, data offset, data length) of the topic's messages."""
        total = sum(mf.size for mf in self._mcap)
        done = 0
        for mf in self._mcap:
            cids = self._mcap_cids(mf, topic)
            for ch in mf.chunks:
                done += ch.compressed_size
                has = (any(c in ch.index for c in cids) if ch.index is not None else True)
                if cids and has:
                    data = mf.chunk_bytes(ch)
                    rec = mf.offsets(ch, cids, data)
                    if rec.size:
                        lt, off, ln = _records(data, rec, f"{mf.path}: chunk at byte {ch.data_offset}")
                        yield data, lt, off, ln
                if progress is not None:
                    progress(done, total)
            if mf.loose and cids:
                rec = np.array([p for p in mf.loose
                                if _U16.unpack_from(mf.mm, p + 9)[0] in cids], dtype=np.int64)
                if rec.size:
                    lt, off, ln = _records(mf.buf, rec, str(mf.path))
                    yield mf.buf, lt, off, ln
        if progress is not None:
            progress(total, total)

    def raw_messages(self, topic: str, progress: Progress | None = None
                     ) -> list[tuple[int, bytes]]:
        """(log time ns, serialized CDR) of every message of `topic`, in bag order."""
        out: list[tuple[int, bytes]] = []
        if self._mcap:
            for data, lt, off, ln in self._iter_mcap(topic, progress):
                mv = memoryview(data)
                out += [(int(t), bytes(mv[o:o + n])) for t, o, n in zip(lt, off, ln)]
            out.sort(key=lambda x: x[0])
            return out
        conns = [c for c in self._reader.connections if c.topic == topic]
        if not conns:
            return out
        try:
            for _, t, raw in self._reader.messages(connections=conns):
                out.append((t, bytes(raw)))
        except Exception as exc:  # noqa: BLE001
            raise BagError(f"{self.path}: reading {topic}: {exc}") from None
        return out

    def read_messages(self, topic: str) -> list[tuple[int, object]]:
        """(log time, deserialized message) of `topic` (rosbags' deserializer; small topics)."""
        out = []
        for t, raw in self.raw_messages(topic):
            msgtype = self.topics[topic].msgtype if topic in self.topics else ""
            try:
                msg = deserialize_cdr(self._any.typestore if self._any is not None
                                      else _typestore(), raw, msgtype)
            except Exception as exc:  # noqa: BLE001
                raise BagError(f"{self.path}: undecodable {msgtype} message on {topic}: {exc}") from None
            out.append((t, msg))
        return out

    # --- vectors ---------------------------------------------------------------------------
    def read_vectors(self, topic: str, names: Sequence[str] | None = None, *, slow: bool = False,
                     progress: Progress | None = None) -> VectorSeries:
        """Every message of the JointState `topic` as arrays; columns in the order `names`
        (default: the bag's own). Fast bulk path unless `slow`."""
        self.require(topic, JOINT_STATE)
        if slow:
            return self._read_vectors_slow(topic, names, progress)
        acc = _VectorAccumulator(topic, names)
        try:
            if self._mcap:
                for data, lt, off, ln in self._iter_mcap(topic, progress):
                    acc.add(data, lt, off, ln)
            else:
                raw = self.raw_messages(topic)
                if raw:
                    lens = np.array([len(r) for _, r in raw], dtype=np.int64)
                    offs = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
                    buf = np.frombuffer(b"".join(r for _, r in raw), dtype=np.uint8)
                    acc.add(buf, np.array([t for t, _ in raw], dtype=np.int64), offs, lens)
                if progress is not None:
                    progress(1, 1)
        except BagError as exc:
            if str(self.path) in str(exc):
                raise
            raise BagError(f"{self.path}: {exc}") from None
        return acc.result()

    def _read_vectors_slow(self, topic: str, names: Sequence[str] | None,
                           progress: Progress | None) -> VectorSeries:
        log_t, stamps, rows = [], [], []
        got_names: tuple[str, ...] | None = tuple(names) if names is not None else None
        deser = None
        if self.truncated is None:
            reader = self._reader
            conns = [c for c in reader.connections if c.topic == topic]
            total = sum(c.msgcount for c in conns) or 1

            def source():
                for c, t, raw in reader.messages(connections=conns):
                    yield t, raw
            deser = reader.typestore
        else:
            raw_list = self.raw_messages(topic)
            total = len(raw_list) or 1

            def source():
                yield from raw_list
        n = 0
        for t, raw in source():
            st, got, pos = _deserialize_joint_state(raw, deser)
            if len(pos) != len(got):
                raise BagError(f"{self.path}: topic {topic}: a message has {len(got)} names but "
                               f"{len(pos)} positions")
            if got_names is None:
                got_names = got
            perm = _order_columns(topic, got, got_names)
            log_t.append(t)
            stamps.append(st)
            rows.append(pos if perm is None else pos[perm])
            n += 1
            if progress is not None and n % 20000 == 0:
                progress(n, total)
        if progress is not None:
            progress(total, total)
        width = len(got_names or ())
        values = np.array(rows, dtype=np.float64).reshape(len(rows), width)
        return VectorSeries(topic, tuple(got_names or ()), np.array(log_t, dtype=np.int64),
                            np.array(stamps, dtype=np.int64), values, 0, "slow")
