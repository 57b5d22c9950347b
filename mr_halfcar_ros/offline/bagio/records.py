"""MCAP records read in bulk with numpy: the fast part of locating a topic's messages.

mcap's own parsers read these one field at a time in Python, which is what a million-message
topic cannot afford; their layouts (MCAP specification, little endian, record = opcode u8,
length u64, body):

* Message (op 0x05): channel_id u16, sequence u32, log_time u64, publish_time u64, data (the
  rest of the record): a 31-byte head before the data.
* Message Index (op 0x07): channel_id u16, then a u32-length-prefixed array of
  (log_time u64, offset u64) pairs, each offset that of a Message record inside the
  uncompressed chunk.
"""
from __future__ import annotations

import numpy as np
from mcap.opcode import Opcode

from .errors import BagError

MESSAGE_HEAD = 31         # opcode, length, channel, sequence, log time, publish time
_MESSAGE = int(Opcode.MESSAGE)              # plain ints: numpy compares them fastest
_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)


def message_records(buf: np.ndarray, rec_off: np.ndarray, where: str,
                    cids: set[int] | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(log_time, data offset, data length), int64, of the Message records at `rec_off`; with
    `cids`, each must be on one of those channels (a damaged index pointing at another
    channel's message is an error, not another topic's data)."""
    if rec_off.size == 0:
        e = np.empty(0, dtype=np.int64)
        return e, e, e
    if rec_off.min() < 0 or rec_off.max() + MESSAGE_HEAD > buf.shape[0]:
        raise BagError(f"{where}: message index points outside its chunk")
    head = np.lib.stride_tricks.sliding_window_view(buf, MESSAGE_HEAD)[rec_off]
    if not np.all(head[:, 0] == _MESSAGE):
        raise BagError(f"{where}: message index does not point at message records")
    if cids is not None:
        chan = np.ascontiguousarray(head[:, 9:11]).view("<u2")[:, 0]
        if not np.all(np.isin(chan, np.fromiter(cids, dtype=np.int64, count=len(cids)))):
            raise BagError(f"{where}: message index points at another channel's message")
    length = np.ascontiguousarray(head[:, 1:9]).view("<u8")[:, 0].astype(np.int64)
    log_time = np.ascontiguousarray(head[:, 15:23]).view("<u8")[:, 0].astype(np.int64)
    data_len = length - (MESSAGE_HEAD - 9)
    if np.any(data_len < 0) or np.any(rec_off + MESSAGE_HEAD + data_len > buf.shape[0]):
        raise BagError(f"{where}: message record runs past its chunk")
    return log_time, rec_off + MESSAGE_HEAD, data_len


def message_index_body(buf: np.ndarray, body: int, end: int, where: str
                       ) -> tuple[int, np.ndarray]:
    """(channel id, (k, 2) uint64 [log time, record offset]) of the Message Index record whose
    body is `buf[body:end]` (a copy: it outlives the file's mapping)."""
    if end - body < 6 or end > buf.shape[0]:
        raise BagError(f"{where}: corrupt MCAP message index at byte {body - 9}")
    cid = int(buf[body:body + 2].view("<u2")[0])
    nbytes = int(buf[body + 2:body + 6].view("<u4")[0])
    if nbytes % 16 or body + 6 + nbytes > end:
        raise BagError(f"{where}: corrupt MCAP message index at byte {body - 9}")
    entries = buf[body + 6:body + 6 + nbytes].view("<u8").reshape(-1, 2).copy()
    return cid, entries


def message_index_record(buf: np.ndarray, pos: int, where: str) -> tuple[int, np.ndarray]:
    """The Message Index record at `pos` (as :func:`message_index_body`)."""
    if pos < 0 or pos + 9 > buf.shape[0] or buf[pos] != _MESSAGE_INDEX:
        raise BagError(f"{where}: no MCAP message index at byte {pos}")
    length = int(buf[pos + 1:pos + 9].view("<u8")[0])
    return message_index_body(buf, pos + 9, pos + 9 + length, where)


def record_offsets(index: dict[int, np.ndarray], cids: set[int]) -> np.ndarray:
    """Record offsets (file order) of the messages on channels `cids`, from a chunk's message
    indexes {channel: (k, 2) entries}."""
    parts = [index[c][:, 1] for c in cids if c in index]
    if not parts:
        return np.empty(0, dtype=np.int64)
    off = np.concatenate(parts).astype(np.int64)
    off.sort(kind="stable")
    return off
