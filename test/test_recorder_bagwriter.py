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
