"""An MCAP file read by this package's own pass over its records: what a recording that was cut
off (recorder killed, disk full) still holds. The `mcap` library cannot read such a file: it
starts from the footer and the summary, which a cut-off file lacks.

The pass walks the top-level records from the start (MCAP specification: magic, then records
of opcode u8, length u64, body) and stops at the first one that runs past the end of the file.
Every Chunk record up to there is complete and usable, with the Message Index records that
follow it (the chunk last written before the cut may have none: its records are then found by
walking the chunk). Channels live inside the chunks (rosbags writes each Schema and Channel
record into the chunk where it is first used), so they are collected from there too.

The same pass reads a complete file on request (``Bag(..., scan=True)``): an independent
check of the mcap-library path (:mod:`.mcap_index`), which must give identical arrays.
"""
from __future__ import annotations

import mmap
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Schema

from .chunk_data import BufferView, payload, read_chunk
from .errors import BagError, Recoverable
from .locate import MCAP_MAGIC
from .records import message_index_body, message_records, record_offsets
from .source import Batch, ChannelInfo

_REC = struct.Struct("<BQ")               # record head: opcode, length
_U16 = struct.Struct("<H")


@dataclass
class _ScannedChunk:
    chunk: Chunk                  # mcap's record; its data a view into the file's mapping
    data_offset: int              # where the (compressed) records start in the file
    index: dict[int, np.ndarray] | None = None     # channel -> (k, 2) uint64 (log time, offset)
    walk: dict[int, list[int]] | None = None        # channel -> record offsets (no index)


class ScannedMcap:
    """The records of one MCAP file, located by one pass over its top-level records (chunks are
    skipped, not read). ``complete``: the footer and the closing magic were found."""

    def __init__(self, path: Path):
        self.path = path
        self._fh = path.open("rb")
        self.size = os.fstat(self._fh.fileno()).st_size
        if self.size < len(MCAP_MAGIC) + 9:
            self._fh.close()
            raise BagError(f"{path}: not an MCAP file (only {self.size} bytes)")
        self.mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        self.buf = np.frombuffer(self.mm, dtype=np.uint8)
        self.channels: dict[int, ChannelInfo] = {}
        self._schemas: dict[int, str] = {}
        self._chunks: list[_ScannedChunk] = []
        self._loose: list[int] = []       # message records outside chunks (file offsets)
        self.complete = False
        self.complete_bytes = 0
        self._scan()

    def close(self) -> None:
        self._chunks = []
        self.buf = None  # type: ignore[assignment]
        try:
            self.mm.close()
        except BufferError:     # a view is still alive somewhere; the GC will unmap it
            pass
        self._fh.close()

    def _scan(self) -> None:
        mm, mv, size = self.mm, memoryview(self.mm), self.size
        if mm[:8] != MCAP_MAGIC:
            raise BagError(f"{self.path}: not an MCAP file (bad magic)")
        pos = 8
        while pos + 9 <= size:
            op, length = _REC.unpack_from(mm, pos)
            body, end = pos + 9, pos + 9 + length
            if end > size:
                break
            if op == Opcode.CHUNK:
                chunk, data_offset = read_chunk(mv, body, end, str(self.path))
                self._chunks.append(_ScannedChunk(chunk, data_offset))
            elif op == Opcode.MESSAGE_INDEX and self._chunks:
                cid, entries = message_index_body(self.buf, body, end, str(self.path))
                ch = self._chunks[-1]
                ch.index = {} if ch.index is None else ch.index
                ch.index[cid] = entries
            elif op == Opcode.MESSAGE:
                self._loose.append(pos)
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
                self._meta_record(op, mv, body, end)
            elif op == Opcode.FOOTER:
                self.complete = end + 8 <= size and mm[end:end + 8] == MCAP_MAGIC
                self.complete_bytes = end + 8 if self.complete else pos
                return
            pos = end
            self.complete_bytes = pos

    def _meta_record(self, op: int, mv: memoryview, body: int, end: int) -> None:
        """A Schema or Channel record (mcap's parsers); the first definition of an id holds."""
        stream = ReadDataStream(BufferView(mv, body, end))   # type: ignore[arg-type]
        try:
            if op == Opcode.SCHEMA:
                schema = Schema.read(stream)
                self._schemas.setdefault(schema.id, schema.name)
            else:
                c = Channel.read(stream)
                self.channels.setdefault(c.id, ChannelInfo(c.id, c.topic, self._schemas.get(
                    c.schema_id, ""), c.message_encoding))
        except (EOFError, McapError, struct.error, UnicodeDecodeError):
            raise BagError(f"{self.path}: corrupt MCAP record at byte {body - 9}") from None

    def _where(self, ch: _ScannedChunk) -> str:
        return f"{self.path}: chunk at byte {ch.data_offset}"

    def _walk(self, ch: _ScannedChunk, data: np.ndarray | None = None) -> dict[int, list[int]]:
        """Message record offsets per channel by walking the chunk's records (a chunk without a
        message index, e.g. the last of a cut-off file); also finds the channels in it."""
        if ch.walk is None:
            data = payload(ch.chunk, self._where(ch)) if data is None else data
            mv = memoryview(data)
            out: dict[int, list[int]] = {}
            pos, size = 0, data.shape[0]
            while pos + 9 <= size:
                op, length = _REC.unpack_from(mv, pos)
                if pos + 9 + length > size:
                    raise BagError(f"{self._where(ch)}: corrupt record inside chunk")
                if op == Opcode.MESSAGE:
                    out.setdefault(_U16.unpack_from(mv, pos + 9)[0], []).append(pos)
                elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
                    self._meta_record(op, mv, pos + 9, pos + 9 + length)
                pos += 9 + length
            ch.walk = out
        return ch.walk

    def discover_channels(self) -> None:
        """Channels that are only inside chunks (a cut-off file has no summary to repeat them):
        walk chunks until every indexed channel is known."""
        indexed = {cid for ch in self._chunks if ch.index for cid in ch.index}
        for ch in self._chunks:
            if indexed and indexed <= set(self.channels):
                return
            self._walk(ch)

    def _chunk_counts(self) -> dict[int, int]:
        out: dict[int, int] = {}
        for ch in self._chunks:
            src = ch.index if ch.index is not None else self._walk(ch)
            for cid, v in src.items():
                out[cid] = out.get(cid, 0) + len(v)
        return out

    def counts(self) -> dict[int, int]:
        out = self._chunk_counts()
        for pos in self._loose:
            cid = _U16.unpack_from(self.mm, pos + 9)[0]
            out[cid] = out.get(cid, 0) + 1
        return out

    def recoverable(self) -> Recoverable:
        """What the complete chunks hold (loose messages outside chunks are not counted)."""
        chunks = [c.chunk for c in self._chunks]
        return Recoverable(str(self.path), self.size, self.complete_bytes, len(chunks),
                           sum(self._chunk_counts().values()),
                           min((c.message_start_time for c in chunks), default=0),
                           max((c.message_end_time for c in chunks), default=0))

    def batches(self, cids: set[int]) -> Iterator[tuple[int, Batch | None]]:
        for ch in self._chunks:
            batch = None
            has = any(c in ch.index for c in cids) if ch.index is not None else True
            if cids and has:
                data = payload(ch.chunk, self._where(ch))
                if ch.index is not None:
                    off = record_offsets(ch.index, cids)
                else:
                    walk = self._walk(ch, data)
                    parts = [np.asarray(walk[c], dtype=np.int64) for c in cids if c in walk]
                    off = (np.sort(np.concatenate(parts), kind="stable") if parts
                           else np.empty(0, dtype=np.int64))
                if off.size:
                    batch = Batch(data, *message_records(data, off, self._where(ch), cids))
            yield len(ch.chunk.data), batch
        rec = np.array([p for p in self._loose if _U16.unpack_from(self.mm, p + 9)[0] in cids],
                       dtype=np.int64)
        if rec.size:
            yield 0, Batch(self.buf, *message_records(self.buf, rec, str(self.path), cids))
