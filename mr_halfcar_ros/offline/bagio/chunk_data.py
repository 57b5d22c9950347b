"""The messages' bytes of one MCAP chunk: the chunk record parsed, decompressed and its CRC checked
by the `mcap` library, without copying an uncompressed chunk out of the memory-mapped file.

A Chunk record body is (MCAP specification, "Chunk", op 0x06): message_start_time u64,
message_end_time u64, uncompressed_size u64, uncompressed_crc u32 (CRC-32 of the uncompressed
records; 0 = not computed, which is what rosbags' own writer writes; the recorder's writer,
nodes/bagwriter.py, computes it), checked here whenever it is not 0,
compression string ("", "lz4" or "zstd"), records (u64-length-prefixed bytes).
"""
from __future__ import annotations

import struct

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, get_chunk_data_stream

from .errors import BagError

COMPRESSIONS = ("", "lz4", "zstd")


class BufferView:
    """A file-like reader over `buf[start:end]` (a memoryview, e.g. of an mmap) whose ``read``
    returns memoryview slices, so that mcap's record parsers read a record in place. Reading past
    `end` raises EOFError: a record's fields must fit inside the record."""

    def __init__(self, buf: memoryview, start: int, end: int):
        self._buf = buf
        self.pos = start
        self._end = end

    def read(self, n: int) -> memoryview:
        if self.pos + n > self._end:
            raise EOFError(f"record field runs past byte {self._end}")
        out = self._buf[self.pos:self.pos + n]
        self.pos += n
        return out


def read_chunk(buf: memoryview, body: int, end: int, where: str) -> tuple[Chunk, int]:
    """The Chunk record whose body is `buf[body:end]` (mcap's parser; its data a view into `buf`)
    and the offset in `buf` where its records start."""
    view = BufferView(buf, body, end)
    try:
        chunk = Chunk.read(ReadDataStream(view))      # type: ignore[arg-type]
    except (EOFError, McapError, struct.error, UnicodeDecodeError):
        raise BagError(f"{where}: corrupt MCAP chunk record at byte {body - 9}") from None
    if chunk.compression not in COMPRESSIONS:
        raise BagError(f"{where}: unsupported MCAP chunk compression {chunk.compression!r}")
    return chunk, view.pos - len(chunk.data)


def payload(chunk: Chunk, where: str) -> np.ndarray:
    """The chunk's records (uncompressed) as uint8: decompressed and CRC-checked by mcap; an
    uncompressed chunk without a CRC is the view itself (no copy)."""
    if chunk.compression == "" and chunk.uncompressed_crc == 0:
        data = np.frombuffer(chunk.data, dtype=np.uint8)
    else:
        try:
            stream, size = get_chunk_data_stream(chunk, validate_crc=True)
            data = np.frombuffer(stream.read(size), dtype=np.uint8)
        except CRCValidationError:
            raise BagError(f"{where} (messages logged {_span(chunk)}): CRC mismatch: the chunk's "
                           f"data is corrupt") from None
        except Exception as exc:  # noqa: BLE001 - lz4 and zstandard raise their own kinds
            raise BagError(f"{where}: cannot decompress ({chunk.compression}: {exc})") from None
    if data.shape[0] != chunk.uncompressed_size:
        raise BagError(f"{where} (messages logged {_span(chunk)}): size mismatch")
    return data


def _span(chunk: Chunk) -> str:
    """The chunk's log-time span, e.g. '12.345 s to 13.346 s' (bag time: sample time for the
    recorder's header stamps)."""
    return f"{chunk.message_start_time / 1e9:.3f} s to {chunk.message_end_time / 1e9:.3f} s"
