"""The recorder's bag writer: rosbags' rosbag2 ``Writer`` (directory, metadata.yaml, connections,
QoS profiles, custom data) with its MCAP storage replaced by one built on the `mcap` library's
writer, which computes what rosbags' own MCAP writer leaves at zero:

- every Chunk record carries the CRC-32 of its uncompressed records (MCAP specification,
  "Chunk": ``uncompressed_crc``), and the Footer the CRC of the summary section, so that
  ``mr-halfcar-analyze`` reports a flipped bit (offline/bagio) instead of a changed number;
- Schema and Channel records are written into the data section as soon as a connection is added,
  ahead of the first chunk (the specification allows them outside chunks; the library repeats
  them in the first chunk and in the summary): a file cut off before its first chunk was
  complete still names its topics, and ``--recover`` finds them;
- bytes go to the file with ``os.write`` as each record is finished (no user-space buffer), so
  a complete chunk is in the OS when ``write`` returns, and a failed write leaves at most one
  partial record at the end of the file (:meth:`McapStorage.cut_to_complete` removes it).

The file is ``<bag>/<bag>.mcap`` as rosbags names it; rosbags' reader, the mcap library's
reader and offline/bagio read it.
"""
from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path

from mcap.records import Channel, Schema
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter
from rosbags.rosbag2 import StoragePlugin, WriterError
from rosbags.rosbag2 import Writer as _Rosbag2Writer
from rosbags.rosbag2.enums import CompressionMode

CHUNK_SIZE = 1 << 20          # bytes of records per chunk (rosbags' own writer: 1 MiB too)


class FileSink:
    """A write-only file for the mcap writer: ``write`` hands every byte to the OS (looping over
    short writes) and raises OSError (e.g. ENOSPC) when the OS refuses; ``tell`` counts what was
    handed over. ``os_write`` is the one call that touches the file (a test replaces it to fill
    the disk in-process)."""

    def __init__(self, path: Path):
        # O_EXCL: never into an existing file; mode 0666 minus the umask, as open() does
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        self.pos = 0
        self.os_write = os.write

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        done = 0
        while done < len(view):
            n = self.os_write(self.fd, view[done:])
            self.pos += n
            done += n
        return done

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:            # nothing is buffered here
        return None

    def close(self) -> None:
        if self.fd >= 0:
            fd, self.fd = self.fd, -1
            os.close(fd)


class McapStorage:
    """rosbags' storage-writer protocol (``rosbags.rosbag2.writer.StorageWriter``) on the mcap
    library's writer (see the module docstring)."""

    def __init__(self, path: Path, compression) -> None:
        self.path = path / f"{path.name}.mcap"
        self.bio = FileSink(self.path)
        self.writer = _McapWriter(self.bio, chunk_size=CHUNK_SIZE,
                                  compression=CompressionType.NONE, enable_crcs=True)
        from mcap import __version__ as mcap_version
        self.writer.start(profile="ros2", library=f"mr_halfcar_ros (mcap {mcap_version})")
        self.schemas: dict[str, int] = {}
        self.channels: dict[int, int] = {}     # rosbags connection id -> MCAP channel id
        self.closed = False

    def _out_of_chunk(self, record) -> None:
        from mcap.data_stream import RecordBuilder
        rb = RecordBuilder()
        record.write(rb)
        self.bio.write(rb.end())

    def add_msgtype(self, connection) -> None:
        from rosbags.interfaces import MessageDefinitionFormat
        enc = "ros2msg" if connection.msgdef.format == MessageDefinitionFormat.MSG else "ros2idl"
        data = connection.msgdef.data.encode()
        sid = self.writer.register_schema(connection.msgtype, enc, data)
        self.schemas[connection.msgtype] = sid
        self._out_of_chunk(Schema(id=sid, name=connection.msgtype, encoding=enc, data=data))

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        meta = {"offered_qos_profiles": offered_qos_profiles}
        sid = self.schemas[connection.msgtype]
        enc = connection.ext.serialization_format
        cid = self.writer.register_channel(connection.topic, enc, sid, meta)
        self.channels[connection.id] = cid
        self._out_of_chunk(Channel(id=cid, topic=connection.topic, message_encoding=enc,
                                   schema_id=sid, metadata=meta))

    def write(self, connection, timestamp: int, data) -> None:
        self.writer.add_message(self.channels[connection.id], log_time=timestamp,
                                data=bytes(data), publish_time=timestamp)

    def close(self, version: int, metadata: str) -> None:
        """Finish the file: the open chunk, the rosbag2 metadata record, summary and footer."""
        self.writer.add_metadata("rosbag2", {"serialized_metadata": metadata})
        self.writer.finish()
        self.closed = True
        self.bio.close()

    def abort(self) -> None:
        """Close without writing anything more (after a write error)."""
        self.closed = True
        self.bio.close()

    def cut_to_complete(self) -> int:
        """After :meth:`abort`: cut the file after its last complete record (a failed write can
        leave part of one); the bytes kept."""
        from mr_halfcar_ros.offline.bagio.recover import ScannedMcap
        sc = ScannedMcap(self.path)            # BagError: not even a header to keep
        try:
            keep = sc.complete_bytes
        finally:
            sc.close()
        if keep < self.path.stat().st_size:
            os.truncate(self.path, keep)
        return keep


class BagWriter(_Rosbag2Writer):
    """rosbags' rosbag2 writer with :class:`McapStorage` for MCAP (sqlite3 unchanged)."""

    STORAGE_PLUGINS = {**_Rosbag2Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: McapStorage}

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._books: dict[int, list[int]] = {}    # connection id -> [count, first, last stamp]

    def message_writer(self, connection) -> Callable[[int, bytes], None]:
        """``write(timestamp, data)`` for one of this bag's connections: ``self.write(connection,
        timestamp, data)`` with what it looks up per message looked up once. rosbags' ``write``
        checks the connection against its list, counts through a dict and takes min() and
        max() of the stamps; on MCAP this one hands the bytes to the connection's mcap channel
        and keeps the connection's count and stamp range in a list that :meth:`close` adds to
        rosbags' books for metadata.yaml. A recorder writes 7-8 messages per 1 ms step."""
        if connection not in self.connections:
            raise WriterError(f"Tried to write to unknown connection {connection!r}.")
        storage = self.storage
        if not isinstance(storage, McapStorage) or self.compression_mode != CompressionMode.NONE:
            return functools.partial(self.write, connection)
        add = storage.writer.add_message
        channel = storage.channels[connection.id]
        books = self._books.setdefault(connection.id, [0, 2**63 - 1, 0])

        def write(timestamp: int, data: bytes) -> None:
            add(channel, timestamp, data, timestamp)
            books[0] += 1
            if timestamp < books[1]:
                books[1] = timestamp
            if timestamp > books[2]:
                books[2] = timestamp
        return write

    def _settle_books(self) -> None:
        for cid, (n, first, last) in self._books.items():
            if n:
                self.counts[cid] += n
                self.min_timestamp = min(self.min_timestamp, first)
                self.max_timestamp = max(self.max_timestamp, last)
        self._books.clear()

    def close(self) -> None:
        """rosbags' close (the open chunk, summary, footer, metadata.yaml) with the counts of
        the :meth:`message_writer` writers in metadata.yaml."""
        self._settle_books()
        super().close()
