"""A recorded bag: its topics, and their messages as raw CDR, as rosbags messages, or (the
JointState topics) as arrays, by the fast bulk decoder or the slow message-by-message one.

MCAP storage (what the recorder writes) is read here chunk by chunk: through the mcap library's
summary for a complete file (:mod:`.mcap_index`), by this package's own record scan for a
cut-off one (:mod:`.recover`). Other storage (sqlite3, whole-file compression) comes through
rosbags' ``AnyReader``. Messages come in bag (log-time) order, ties in file order, as
``AnyReader`` yields them.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .deserialize import JOINT_STATE, deserialize_cdr, deserialize_joint_state, typestore
from .errors import BagError, Recoverable, TruncatedBagError
from .locate import locate
from .mcap_index import McapIndex, has_closing_magic
from .recover import ScannedMcap
from .source import Batch, McapSource
from .vectors import VectorAccumulator, VectorSeries, order_columns

Progress = Callable[[int, int], None]     # (bytes done, bytes total)


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int


class Bag:
    """A recorded bag (rosbag2 directory, or a bare .mcap / .db3 storage file).

    A cut-off MCAP file raises :class:`TruncatedBagError` unless `recover`, which reads its
    complete chunks. `scan` reads complete MCAP files by the recovery scan too, instead of the
    mcap library: a cross-check of the two."""

    def __init__(self, path: str | os.PathLike, *, recover: bool = False, scan: bool = False):
        self.path = Path(path)
        self.layout = locate(self.path)
        self.recover = recover
        self._mcap: list[McapSource] = []
        self.truncated: Recoverable | None = None
        self._any = None
        try:
            if self.layout.plain_mcap:
                for f in self.layout.files:
                    self._mcap.append(self._open_mcap(f, scan))
            self.topics = self._topics()
        except BaseException:
            self.close()
            raise

    def _open_mcap(self, f: Path, scan: bool) -> McapSource:
        if not scan and has_closing_magic(f):
            idx = McapIndex(f)
            if idx.indexed:
                return idx
            idx.close()
        sc = ScannedMcap(f)
        if not sc.complete:
            rec = sc.recoverable()
            if not self.recover:
                sc.close()
                raise TruncatedBagError(
                    f"{f}: truncated MCAP file (cut off at byte {sc.complete_bytes} of "
                    f"{sc.size}, no footer): {rec.describe()}; rerun with --recover to "
                    f"analyse them", rec)
            self.truncated = rec
        sc.discover_channels()
        return sc

    @property
    def _reader(self):
        """rosbags' AnyReader, opened on first use (None for a truncated bag, which it cannot
        open: that is read by the MCAP scan alone)."""
        if self._any is None and self.truncated is None:
            from rosbags.highlevel import AnyReader
            try:
                reader = AnyReader([self.layout.reader_path], default_typestore=typestore())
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
        for src in self._mcap:
            counts = src.counts()
            for cid, chan in src.channels.items():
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
        for src in self._mcap:
            src.close()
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

    # --- raw bytes -------------------------------------------------------------------------
    def _iter_mcap(self, topic: str, progress: Progress | None) -> Iterable[Batch]:
        """Per chunk holding messages of `topic`: those messages."""
        total = sum(src.size for src in self._mcap)
        done = 0
        for src in self._mcap:
            cids = set()
            for c in src.channels.values():
                if c.topic == topic:
                    if c.encoding != "cdr":
                        raise BagError(f"{src.path}: topic {topic} is encoded {c.encoding!r}, "
                                       f"not cdr")
                    cids.add(c.id)
            try:
                for nbytes, batch in src.batches(cids):
                    done += nbytes
                    if batch is not None:
                        yield batch
                    if progress is not None and nbytes:
                        progress(done, total)
            except BagError as exc:        # a damaged chunk: which topic was being read
                raise BagError(f"{exc}; reading topic {topic}") from None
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
                                      else typestore(), raw, msgtype)
            except Exception as exc:  # noqa: BLE001
                raise BagError(f"{self.path}: undecodable {msgtype} message on {topic}: "
                               f"{exc}") from None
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
        acc = VectorAccumulator(topic, names)
        try:
            if self._mcap:
                for batch in self._iter_mcap(topic, progress):
                    acc.add(*batch)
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

    def _slow_source(self, topic: str):
        """(messages to expect, iterator of (log time, raw CDR), rosbags type store or None)."""
        if self.truncated is None:
            reader = self._reader
            conns = [c for c in reader.connections if c.topic == topic]
            return (sum(c.msgcount for c in conns),
                    ((t, raw) for _, t, raw in reader.messages(connections=conns)),
                    reader.typestore)
        raw_list = self.raw_messages(topic)
        return len(raw_list), iter(raw_list), None

    def _read_vectors_slow(self, topic: str, names: Sequence[str] | None,
                           progress: Progress | None) -> VectorSeries:
        log_t, stamps, rows = [], [], []
        got_names: tuple[str, ...] | None = tuple(names) if names is not None else None
        expect, source, store = self._slow_source(topic)
        total = expect or 1
        n = 0
        for t, raw in source:
            st, got, pos = deserialize_joint_state(raw, store)
            if len(pos) != len(got):
                raise BagError(f"{self.path}: topic {topic}: a message has {len(got)} names but "
                               f"{len(pos)} positions")
            if got_names is None:
                got_names = got
            perm = order_columns(topic, got, got_names)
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
