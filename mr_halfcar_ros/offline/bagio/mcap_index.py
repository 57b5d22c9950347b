"""A complete MCAP file read through the `mcap` library's summary (MCAP specification, "Summary
section"): its Schema and Channel records, the Statistics record's message counts and one
Chunk Index record per chunk (where the chunk is, its compression, where its Message Index
records are). Only the chunks holding the wanted channels are read; their records come out of
the memory-mapped file in place (:mod:`.chunk_data`), the message indexes as numpy arrays
(:mod:`.records`).

A file without the closing magic has no footer, hence no summary, and mcap cannot read it:
:mod:`.recover` does. So does a complete file without chunk indexes (a summary-less writer).
Message records outside chunks are not indexed by a summary and are not read here, as mcap's
own reader does not.
"""
from __future__ import annotations

import io
import mmap
import os
import struct
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Chunk, ChunkIndex, Message
from mcap.stream_reader import breakup_chunk
from mcap.summary import Summary

from .chunk_data import payload, read_chunk
from .errors import BagError
from .locate import MCAP_MAGIC
from .records import message_index_record, message_records, record_offsets
from .source import Batch, ChannelInfo

_CHUNK = int(Opcode.CHUNK)
FOOTER_RECORD = 9 + 20            # Footer (op 0x02): summary_start, summary_offset_start, crc


def has_closing_magic(path: Path) -> bool:
    """Whether the file ends in the MCAP magic after room for a header and a footer: a writer
    that was not cut off put it there."""
    with path.open("rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size < 2 * len(MCAP_MAGIC) + FOOTER_RECORD:
            return False
        fh.seek(-len(MCAP_MAGIC), io.SEEK_END)
        return fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC


class McapIndex:
    """One complete MCAP file (see the module docstring). ``indexed`` is False when the summary
    has no chunk index to go by, or lacks channels that the chunks hold: then read the file
    with :class:`.recover.ScannedMcap`."""

    def __init__(self, path: Path):
        self.path = path
        self._fh = path.open("rb")
        self.size = os.fstat(self._fh.fileno()).st_size
        try:
            summary = SeekingReader(self._fh, validate_crcs=True).get_summary()
        except (McapError, struct.error, ValueError, UnicodeDecodeError) as exc:
            self._fh.close()
            raise BagError(f"{path}: corrupt MCAP summary ({type(exc).__name__}: {exc})") from None
        self.mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        self.buf = np.frombuffer(self.mm, dtype=np.uint8)
        self.indexed = summary is not None and _indexed(summary)
        self.channels: dict[int, ChannelInfo] = {}
        self._chunks: list[ChunkIndex] = []
        self._stats: dict[int, int] | None = None
        if summary is not None:
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                self.channels[cid] = ChannelInfo(cid, ch.topic, schema.name if schema else "",
                                                 ch.message_encoding)
            self._chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            if summary.statistics is not None:
                self._stats = dict(summary.statistics.channel_message_counts)

    def close(self) -> None:
        self.buf = None  # type: ignore[assignment]
        try:
            self.mm.close()
        except BufferError:     # a view is still alive somewhere; the GC will unmap it
            pass
        self._fh.close()

    def _chunk(self, ci: ChunkIndex, where: str) -> Chunk:
        start = ci.chunk_start_offset
        if start + 9 > self.size or self.buf[start] != _CHUNK:
            raise BagError(f"{self.path}: chunk index points at no chunk (byte {start})")
        chunk, _ = read_chunk(memoryview(self.mm), start + 9, start + ci.chunk_length, where)
        return chunk

    def _where(self, ci: ChunkIndex) -> str:
        data_offset = ci.chunk_start_offset + 9 + 40 + len(ci.compression.encode())
        return f"{self.path}: chunk at byte {data_offset}"

    def _index(self, ci: ChunkIndex, cids: set[int] | None, where: str
               ) -> dict[int, np.ndarray]:
        out = {}
        for cid, pos in ci.message_index_offsets.items():
            if cids is None or cid in cids:
                got, entries = message_index_record(self.buf, pos, where)
                if got != cid:
                    raise BagError(f"{where}: message index of channel {got}, expected {cid}")
                out[cid] = entries
        return out

    def counts(self) -> dict[int, int]:
        if self._stats is not None:
            return dict(self._stats)
        out: dict[int, int] = {}
        for ci in self._chunks:
            if ci.message_index_offsets:
                src = {c: len(v) for c, v in self._index(ci, None, self._where(ci)).items()}
            else:
                src = {}
                for rec in self._unindexed(ci):
                    src[rec.channel_id] = src.get(rec.channel_id, 0) + 1
            for cid, n in src.items():
                out[cid] = out.get(cid, 0) + n
        return out

    def _unindexed(self, ci: ChunkIndex) -> list[Message]:
        """The Message records of a chunk that has no message index (mcap's chunk parser)."""
        where = self._where(ci)
        chunk = self._chunk(ci, where)
        payload(chunk, where)                       # the size and CRC checks
        try:
            return [r for r in breakup_chunk(chunk, validate_crc=False) if isinstance(r, Message)]
        except (McapError, struct.error, UnicodeDecodeError) as exc:
            raise BagError(f"{where}: corrupt record inside chunk ({exc})") from None

    def batches(self, cids: set[int]) -> Iterator[tuple[int, Batch | None]]:
        for ci in self._chunks:
            batch = None
            has = any(c in ci.message_index_offsets for c in cids)
            if cids and (has or not ci.message_index_offsets):
                where = self._where(ci)
                if ci.message_index_offsets:
                    data = payload(self._chunk(ci, where), where)
                    off = record_offsets(self._index(ci, cids, where), cids)
                    batch = Batch(data, *message_records(data, off, where, cids))
                else:
                    batch = _joined([m for m in self._unindexed(ci) if m.channel_id in cids])
                if not batch.data_off.size:
                    batch = None
            yield ci.compressed_size, batch


def _indexed(summary: Summary) -> bool:
    """Whether the summary has chunk indexes and every channel they index (the MCAP
    specification lets a writer leave the summary's Channel records out)."""
    indexed = {cid for ci in summary.chunk_indexes for cid in ci.message_index_offsets}
    return bool(summary.chunk_indexes and summary.channels) and indexed <= set(summary.channels)


def _joined(messages: list[Message]) -> Batch:
    """One buffer holding the messages' data back to back."""
    lens = np.array([len(m.data) for m in messages], dtype=np.int64)
    offs = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64) if lens.size else lens
    buf = np.frombuffer(b"".join(bytes(m.data) for m in messages), dtype=np.uint8)
    return Batch(buf, np.array([m.log_time for m in messages], dtype=np.int64), offs, lens)
