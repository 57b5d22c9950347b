"""mr_halfcar_ros.offline.bagio: the bulk CDR decoder against rosbags' deserializer, and the mcap
library's path against the recovery scan, on real bags."""
import numpy as np
import pytest
from fixtures.synthetic_bag import SyntheticSegment, truth_matrix, write_synthetic_run

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.offline.bagio import Bag, BagError, JointStateLayout, TruncatedBagError
from mr_halfcar_ros.signals import GroundTruth

TRUTH = load_contract()["truth"].name
NAMES = GroundTruth.names()
JS = "sensor_msgs/msg/JointState"


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _js_bytes(ts, ns, frame, names, positions, velocity=()):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
    msg = T[JS](header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame),
        name=list(names), position=np.ascontiguousarray(positions, float),
        velocity=np.asarray(velocity, float), effort=np.array([], float))
    return bytes(ts.serialize_cdr(msg, JS))


def _write_js_bag(path, messages, topic=TRUTH):
    """messages: (log time ns, serialized JointState)"""
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = _typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection(topic, JS, typestore=ts)
        for t, raw in messages:
            w.write(c, t, raw)
    return path


def _same(a, b):
    return (a.names == b.names and np.array_equal(a.values, b.values)
            and np.array_equal(a.stamp, b.stamp) and np.array_equal(a.log_time, b.log_time))


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    """Three segments, truth interleaved with a 1 kHz Imu topic and 500 Hz commands."""
    path = tmp_path_factory.mktemp("bags") / "run"
    segs = [SyntheticSegment(2.0), SyntheticSegment(4.8, True), SyntheticSegment(7.3)]
    write_synthetic_run(path, segs, dwell=1.0, eval_s=0.5, extra_topics=["imu_body_front"])
    return path, segs


def test_fast_equals_slow_and_the_signals(run_bag):
    path, segs = run_bag
    with Bag(path) as bag:
        fast = bag.read_vectors(TRUTH, NAMES)
        slow = bag.read_vectors(TRUTH, NAMES, slow=True)
    assert fast.path == "fast" and slow.path == "slow" and fast.n_fallback == 0
    assert len(fast) == 3000 and _same(fast, slow)
    expected = np.concatenate([truth_matrix(s, 1000, 1000.0, 0.3) for s in segs])
    assert np.array_equal(fast.values, expected)
    assert np.array_equal(np.diff(fast.stamp), np.full(2999, 1_000_000))


@pytest.mark.parametrize("storage,compression", [("mcap", "storage"), ("mcap", "message"),
                                                 ("mcap", "file"),
                                                 ("sqlite3", None)])
def test_fast_equals_slow_other_storage(tmp_path, storage, compression):
    path = write_synthetic_run(tmp_path / "bag",
                               [SyntheticSegment(3.0), SyntheticSegment(5.0, True)],
                               dwell=0.5, eval_s=0.25, storage=storage, compression=compression)
    with Bag(path) as bag:
        fast = bag.read_vectors(TRUTH, NAMES)
        slow = bag.read_vectors(TRUTH, NAMES, slow=True)
        seg_f = bag.read_vectors(load_contract()["segment"].name)
        seg_s = bag.read_vectors(load_contract()["segment"].name, slow=True)
    assert len(fast) == 1000 and fast.n_fallback == 0 and _same(fast, slow)
    assert _same(seg_f, seg_s) and seg_f.values[:, 1].tolist() == [3.0, 5.0]


@pytest.mark.parametrize("frame_len", range(0, 9))
@pytest.mark.parametrize("names", [("a",), ("ab", "c"), ("abc", "defg", "h"), tuple(NAMES)])
def test_layout_follows_cdr_alignment(frame_len, names):
    """The doubles are 8-aligned relative to the payload after the 4-byte encapsulation header,
    whatever the frame_id and names before them; the decoder agrees with rosbags' deserializer."""
    ts = _typestore()
    pos = np.arange(1.0, len(names) + 1) * np.pi
    raw = _js_bytes(ts, 12_345_678_901, "f" * frame_len, names, pos, velocity=[7.0])
    lay = JointStateLayout.parse(raw)
    assert lay is not None and lay.names == names and lay.pos_count == len(names)
    assert (lay.pos_start - 4) % 8 == 0
    stamp, vals, ok = lay.decode(np.frombuffer(raw, np.uint8), np.array([0]))
    msg = ts.deserialize_cdr(raw, JS)
    assert ok[0] and stamp[0] == 12_345_678_901 and np.array_equal(vals[0], msg.position)


def test_messages_with_another_layout_fall_back_one_by_one(tmp_path):
    ts = _typestore()
    rng = np.random.default_rng(1)
    msgs, want = [], []
    perm = list(reversed(NAMES))
    for k in range(400):
        v = rng.normal(size=len(NAMES))
        if k % 50 == 7:
            raw = _js_bytes(ts, k * 10**6, "other_frame", NAMES, v)          # other length
        elif k % 50 == 9:
            raw = _js_bytes(ts, k * 10**6, "", perm, v[::-1])                # reordered names
        elif k % 50 == 11:
            raw = _js_bytes(ts, k * 10**6, "", NAMES, v, velocity=[1.0])     # longer tail
        else:
            raw = _js_bytes(ts, k * 10**6, "", NAMES, v)
        msgs.append((k * 10**6 + 5, raw))
        want.append(v)
    path = _write_js_bag(tmp_path / "mixed", msgs)
    with Bag(path) as bag:
        fast = bag.read_vectors(TRUTH, NAMES)
        slow = bag.read_vectors(TRUTH, NAMES, slow=True)
    assert fast.n_fallback == 24 and _same(fast, slow)
    assert np.array_equal(fast.values, np.array(want))


def test_names_that_do_not_match_the_contract_are_an_error(tmp_path):
    ts = _typestore()
    names = list(NAMES[:-1]) + ["something_else"]
    raw = _js_bytes(ts, 1, "", names, np.zeros(len(names)))
    path = _write_js_bag(tmp_path / "bad", [(1, raw)])
    with Bag(path) as bag:
        for slow in (False, True):
            with pytest.raises(BagError, match="do not match the contract"):
                bag.read_vectors(TRUTH, NAMES, slow=slow)


def _cut(src_dir, dst_dir, fraction):
    import shutil
    shutil.copytree(src_dir, dst_dir)
    mcap = next(dst_dir.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * fraction)])
    return dst_dir


def test_truncated_mcap_says_what_is_recoverable_and_recovers_it(run_bag, tmp_path):
    path, _ = run_bag
    with Bag(path) as bag:
        full = bag.read_vectors(TRUTH, NAMES)
    cut = _cut(path, tmp_path / "cut", 0.5)
    with pytest.raises(TruncatedBagError,
                       match=r"truncated MCAP file .* recoverable.*--recover") as ei:
        Bag(cut)
    rec = ei.value.recoverable
    assert rec.chunks >= 1 and 0 < rec.messages
    with Bag(cut, recover=True) as bag:
        assert bag.truncated is not None
        fast = bag.read_vectors(TRUTH, NAMES)
        slow = bag.read_vectors(TRUTH, NAMES, slow=True)
    assert _same(fast, slow) and 0 < len(fast) < len(full)
    assert np.array_equal(fast.values, full.values[:len(fast)])      # a clean prefix
    assert np.array_equal(fast.stamp, full.stamp[:len(fast)])


def test_truncated_before_the_first_chunk_ends(run_bag, tmp_path):
    cut = _cut(run_bag[0], tmp_path / "cut", 0.05)
    with pytest.raises(TruncatedBagError, match="nothing is recoverable"):
        Bag(cut)


def test_not_a_bag(tmp_path):
    cases = {"missing": tmp_path / "nope"}
    (tmp_path / "empty.mcap").write_bytes(b"")
    cases["empty file"] = tmp_path / "empty.mcap"
    (tmp_path / "notes.txt").write_text("hello\n")
    cases["text file"] = tmp_path / "notes.txt"
    (tmp_path / "junk.mcap").write_bytes(b"\x00" * 4096)
    cases["junk .mcap"] = tmp_path / "junk.mcap"
    (tmp_path / "emptydir").mkdir()
    cases["empty directory"] = tmp_path / "emptydir"
    (tmp_path / "badmeta").mkdir()
    (tmp_path / "badmeta" / "metadata.yaml").write_text("just: text\n")
    cases["bad metadata"] = tmp_path / "badmeta"
    for what, p in cases.items():
        with pytest.raises(BagError) as ei:
            Bag(p)
        assert str(p) in str(ei.value) and "\n" not in str(ei.value), what


def test_missing_topic(run_bag):
    with Bag(run_bag[0]) as bag:
        with pytest.raises(BagError, match="no topic /nope .* it has: .*/halfcar/ground_truth"):
            bag.require("/nope", JS)
        with pytest.raises(BagError, match="is sensor_msgs/msg/Imu, expected"):
            bag.read_vectors(load_contract()["imu_body_front"].name)


def test_rmw_fastrtps_bytes_uninitialised_padding_and_trailing_bytes(tmp_path):
    """rclpy's serialize_message (rmw_fastrtps, Jazzy) leaves garbage in alignment padding and 8
    bytes after the message; rosbags' Typestore.deserialize_cdr rejects such a message. Both
    decoders read it; padding is no part of the layout, so it costs no fallback."""
    from rosbags.serde import SerdeError
    ts = _typestore()
    rng = np.random.default_rng(7)
    msgs, want = [], []
    for k in range(300):
        v = rng.normal(size=len(NAMES))
        raw = bytearray(_js_bytes(ts, k * 10**6, "", NAMES, v))
        raw[17:20] = rng.bytes(3)                 # padding after frame_id "" (4 + 4 + 4 + 4 + 1)
        raw += rng.bytes(8)
        msgs.append((k * 10**6, bytes(raw)))
        want.append(v)
    with pytest.raises(SerdeError, match="size mismatch"):
        ts.deserialize_cdr(msgs[0][1], JS)
    path = _write_js_bag(tmp_path / "rmw", msgs)
    with Bag(path) as bag:
        fast = bag.read_vectors(TRUTH, NAMES)
        slow = bag.read_vectors(TRUTH, NAMES, slow=True)
    assert fast.n_fallback == 0 and _same(fast, slow)
    assert np.array_equal(fast.values, np.array(want))


# --- the two MCAP paths: the mcap library's summary, and the recovery scan ------------------

def _write_mcap(path, messages, *, compression="none", index="all", chunked=True,
                statistics=True, repeat=True):
    """A bare .mcap written by the mcap library's own writer (chunk CRCs on, unlike rosbags'),
    `messages` (log time ns, serialized JointState) on the truth topic, 16 KiB chunks.
    `index`: "all", "chunk" (chunk indexes, no message indexes) or "none"."""
    from mcap.writer import CompressionType, IndexType, Writer
    kinds = {"all": IndexType.ALL, "chunk": IndexType.CHUNK, "none": IndexType.NONE}
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=16 * 1024, compression=CompressionType[compression.upper()],
                   index_types=kinds[index], use_chunking=chunked, use_statistics=statistics,
                   repeat_channels=repeat, repeat_schemas=repeat, enable_crcs=True)
        w.start(profile="ros2", library="test_bagio")
        schema = w.register_schema(JS, "ros2msg", _typestore().generate_msgdef(JS)[0].encode())
        channel = w.register_channel(TRUTH, "cdr", schema)
        for t, raw in messages:
            w.add_message(channel, log_time=t, data=raw, publish_time=t)
        w.finish()
    return path


def _truth_messages(n=2000, seed=3):
    """(messages, their positions): log times not in file order every 7th message (the read
    must sort them, ties kept), stamps k ms."""
    ts = _typestore()
    want = np.random.default_rng(seed).normal(size=(n, len(NAMES)))
    times = [k * 10**6 - (3 * 10**6 if k % 7 == 0 and k else 0) for k in range(n)]
    return [(t, _js_bytes(ts, k * 10**6, "", NAMES, want[k])) for k, t in enumerate(times)], want


def _read(path, scan):
    from mr_halfcar_ros.offline.bagio.mcap_index import McapIndex
    from mr_halfcar_ros.offline.bagio.recover import ScannedMcap
    with Bag(path, scan=scan) as bag:
        kind = {McapIndex: "mcap", ScannedMcap: "scan"}[type(bag._mcap[0])]
        return kind, bag.topics, bag.read_vectors(TRUTH, NAMES), bag.raw_messages(TRUTH)


def _both_paths(path):
    """(topics, arrays, raw messages) read through the mcap library and through the recovery
    scan, which must agree."""
    kind_a, topics_a, a, raw_a = _read(path, scan=False)
    kind_b, topics_b, b, raw_b = _read(path, scan=True)
    assert (kind_a, kind_b) == ("mcap", "scan")
    assert topics_a == topics_b and _same(a, b) and raw_a == raw_b
    return topics_a, a


def test_mcap_library_and_recovery_scan_agree_on_a_recorded_bag(run_bag, tmp_path):
    zstd = write_synthetic_run(tmp_path / "zstd", [SyntheticSegment(3.0), SyntheticSegment(5.0)],
                               dwell=0.5, eval_s=0.25, compression="storage",
                               extra_topics=["imu_body_front"])
    for path in (run_bag[0], zstd):
        topics, fast = _both_paths(path)
        assert topics[TRUTH].count == len(fast) > 0 and fast.n_fallback == 0
        with Bag(path) as bag:
            assert _same(fast, bag.read_vectors(TRUTH, NAMES, slow=True))


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
@pytest.mark.parametrize("index", ["all", "chunk"])
@pytest.mark.parametrize("statistics", [True, False])
def test_mcap_written_by_the_mcap_library(tmp_path, compression, index, statistics):
    """Chunk CRCs, lz4 and zstd chunks, chunks without message indexes, no Statistics record
    (counts from the indexes): both paths agree, and give the messages in log-time order."""
    msgs, want = _truth_messages()
    path = _write_mcap(tmp_path / "lib.mcap", msgs, compression=compression, index=index,
                       statistics=statistics)
    topics, fast = _both_paths(path)
    order = sorted(range(len(msgs)), key=lambda k: msgs[k][0])
    assert topics[TRUTH].count == 2000 and fast.n_fallback == 0
    assert np.array_equal(fast.log_time, [msgs[k][0] for k in order])
    assert np.array_equal(fast.stamp, np.array(order) * 10**6)
    assert np.array_equal(fast.values, want[order])
    if index == "all":          # rosbags reads no chunk without message indexes
        with Bag(path) as bag:
            assert _same(fast, bag.read_vectors(TRUTH, NAMES, slow=True))


@pytest.mark.parametrize("index,chunked,repeat", [("none", True, True), ("none", False, True),
                                                  ("all", True, False)])
def test_complete_mcap_the_summary_cannot_serve_is_read_by_the_scan(tmp_path, index, chunked,
                                                                     repeat):
    """No chunk index in the summary (message records in chunks, or outside them), or no Channel
    records in it: nothing for the mcap-library path to go by, so the scan reads the file."""
    msgs, want = _truth_messages(300)
    path = _write_mcap(tmp_path / "plain.mcap", msgs, index=index, chunked=chunked,
                       repeat=repeat)
    kind, topics, fast, _ = _read(path, scan=False)
    order = sorted(range(len(msgs)), key=lambda k: msgs[k][0])
    assert kind == "scan" and topics[TRUTH].count == 300
    assert np.array_equal(fast.values, want[order])


@pytest.mark.parametrize("scan", [False, True])
def test_a_flipped_bit_in_a_chunk_fails_its_crc(tmp_path, scan):
    """One bit of one position double flipped: the chunk's CRC-32 (checked by mcap) catches it."""
    msgs, _ = _truth_messages(500)
    path = _write_mcap(tmp_path / "crc.mcap", msgs)
    data = bytearray(path.read_bytes())
    at = data.find(msgs[250][1])
    assert at > 0
    data[at + len(msgs[250][1]) - 9] ^= 0x10          # inside the last position double
    path.write_bytes(bytes(data))
    with Bag(path, scan=scan) as bag:
        with pytest.raises(BagError, match="chunk at byte .*: CRC mismatch"):
            bag.read_vectors(TRUTH, NAMES)
