"""The recorder's bag writer (nodes/bagwriter.py: rosbags' rosbag2 Writer on the mcap library's
MCAP writer): the bag is read identically by rosbags, by the mcap library and by offline/bagio;
every chunk carries its CRC, so any flipped bit in any chunk's records is reported (a property
over the bit); the topics are named ahead of the first chunk, so a file cut anywhere after
them still lists its topics; files get the umask's mode."""
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.rosbag2 import StoragePlugin
from rosbags.typesys import Stores, get_typestore

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec
from mr_halfcar_ros.nodes.bagwriter import BagWriter
from mr_halfcar_ros.offline.bagio import Bag, BagError

N = 6000                                 # ~3.3 MB of truth: three full 1 MiB chunks and a rest


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    path = tmp_path_factory.mktemp("bagwriter") / "bag"
    t = load_contract()["truth"]
    tc = codec.codec("truth")
    w = BagWriter(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conn = w.add_connection(t.name, t.type, typestore=get_typestore(Stores.ROS2_JAZZY))
    rng = np.random.default_rng(1)
    values = rng.standard_normal((N, tc.n))
    for k in range(N):
        w.write(conn, k * 1_000_000, tc.encode(k * 1_000_000, values[k]))
    w.close()
    return path, t.name, values


def test_rosbags_mcap_and_bagio_read_the_same_messages(written):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    path, topic, values = written
    with Bag(path) as bag:
        got = bag.read_vectors(topic)
    assert np.array_equal(got.values, values) and np.array_equal(got.stamp,
                                                                 np.arange(N) * 1_000_000)
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        raw = [bytes(d) for _, _, d in r.messages()]
    mcap = next(path.glob("*.mcap"))
    with mcap.open("rb") as fh:
        reader = make_reader(fh)
        lib = [bytes(m.data) for _, _, m in reader.iter_messages()]
        summary = reader.get_summary()
    assert raw == lib and len(raw) == N
    assert len(summary.chunk_indexes) >= 3


def _chunk_regions(mcap):
    """(start, end) of every chunk's records in the file."""
    from mcap.reader import make_reader
    with mcap.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    out = []
    for ci in summary.chunk_indexes:
        start = ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + len(ci.compression) + 8
        out.append((start, start + ci.uncompressed_size))
    return out


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_flipped_bit_in_any_chunk_is_reported(written, tmp_path, data):
    path, topic, _ = written
    mcap = next(path.glob("*.mcap"))
    regions = _chunk_regions(mcap)
    a, b = data.draw(st.sampled_from(regions))
    pos = data.draw(st.integers(a, b - 1))
    bit = data.draw(st.integers(0, 7))
    raw = bytearray(mcap.read_bytes())
    raw[pos] ^= 1 << bit
    bad = tmp_path / f"b{pos}_{bit}"
    bad.mkdir()
    (bad / mcap.name).write_bytes(bytes(raw))
    (bad / "metadata.yaml").write_bytes((path / "metadata.yaml").read_bytes())
    with Bag(bad) as bag, pytest.raises(BagError, match="CRC mismatch") as info:
        bag.read_vectors(topic)
    assert topic in str(info.value) and " s to " in str(info.value)


def test_a_file_cut_before_its_first_chunk_still_names_its_topics(written, tmp_path):
    path, topic, _ = written
    mcap = next(path.glob("*.mcap"))
    first = _chunk_regions(mcap)[0][0]
    for cut in (first - 40, first + 1000):
        d = tmp_path / f"cut{cut}"
        d.mkdir()
        (d / mcap.name).write_bytes(mcap.read_bytes()[:cut])
        with Bag(d, recover=True) as bag:
            assert bag.topics[topic].count == 0
            assert len(bag.read_vectors(topic)) == 0


def test_bag_files_get_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        w = BagWriter(tmp_path / "b", version=9, storage_plugin=StoragePlugin.MCAP)
        w.open()
        w.close()
    finally:
        os.umask(old)
    mcap = next((tmp_path / "b").glob("*.mcap"))
    assert mcap.stat().st_mode & 0o777 == 0o640


def _two_topic_bag(path, storage, fast):
    """Ground truth and commands, stamps out of order now and then, written through
    BagWriter.write or through the writers of BagWriter.message_writer."""
    con, ts = load_contract(), get_typestore(Stores.ROS2_JAZZY)
    w = BagWriter(path, version=9, storage_plugin=storage)
    w.open()
    conns = [w.add_connection(con[k].name, con[k].type, typestore=ts)
             for k in ("truth", "current_cmd")]
    writers = [w.message_writer(c) if fast else
               (lambda t, d, c=c: w.write(c, t, d)) for c in conns]
    codecs = [codec.codec("truth"), codec.codec("current_cmd")]
    rng = np.random.default_rng(7)
    for k in range(4000):
        stamp = 5_000_000_000 + k * 1_000_000 - (3_000_000 if k % 97 == 0 else 0)
        for j in (0, 1) if k % 2 == 0 else (0,):
            writers[j](stamp, codecs[j].encode(stamp, rng.standard_normal(codecs[j].n)))
    w.close()
    return w


def test_the_message_writers_write_the_bag_write_writes(tmp_path):
    slow = _two_topic_bag(tmp_path / "slow" / "bag", StoragePlugin.MCAP, fast=False)
    fast = _two_topic_bag(tmp_path / "fast" / "bag", StoragePlugin.MCAP, fast=True)
    for name in ("bag.mcap", "metadata.yaml"):
        assert (tmp_path / "fast" / "bag" / name).read_bytes() == \
            (tmp_path / "slow" / "bag" / name).read_bytes()
    assert fast.counts == slow.counts == {1: 4000, 2: 2000}
    assert fast.min_timestamp == slow.min_timestamp == 4_997_000_000   # the first, 3 ms early
    assert fast.max_timestamp == slow.max_timestamp == 5_000_000_000 + 3999 * 1_000_000
    bag = Bag(tmp_path / "fast" / "bag")
    assert bag.topics[load_contract()["current_cmd"].name].count == 2000


def test_the_message_writer_of_a_sqlite3_bag_is_its_write(tmp_path):
    w = _two_topic_bag(tmp_path / "s", StoragePlugin.SQLITE3, fast=True)
    assert w.counts == {1: 4000, 2: 2000}


def test_a_message_writer_refuses_a_connection_of_another_bag(tmp_path):
    from rosbags.rosbag2 import WriterError
    con, ts = load_contract(), get_typestore(Stores.ROS2_JAZZY)
    a = BagWriter(tmp_path / "a", version=9, storage_plugin=StoragePlugin.MCAP)
    b = BagWriter(tmp_path / "b", version=9, storage_plugin=StoragePlugin.MCAP)
    a.open(), b.open()
    conn = b.add_connection(con["truth"].name, con["truth"].type, typestore=ts)
    with pytest.raises(WriterError, match="unknown connection"):
        a.message_writer(conn)
    a.close(), b.close()


def test_abort_closes_the_file_and_writes_no_metadata(tmp_path):
    # what the recorder does after a write error (rosbags' Writer.abort -> McapStorage.abort)
    w = BagWriter(tmp_path / "b", version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    fd = w.storage.bio.fd
    w.abort()
    with pytest.raises(OSError):
        os.fstat(fd)                        # closed (no other file took the number meanwhile)
    assert not (tmp_path / "b" / "metadata.yaml").exists()
