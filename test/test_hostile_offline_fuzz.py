"""Property-based tests (hypothesis; issue 16, "done when"): arbitrary bytes and arbitrary field
values fed to every message decoder (nodes/codec.py) and to every bag reader path
(offline/bagio: message records and indexes, chunk records and their data, the bulk CDR
decoder, rosbags' deserializer, metadata.yaml, the recovery scan of cut-off files, whole bags
with bytes changed) never raise anything but the documented error: BagError for the bag
reader; for the codec ValueError or RuntimeError (rclpy's RMWError is one), which the nodes
count and drop. Example counts are moderate and there is no deadline: the suite runs on slow,
loaded machines."""
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from fixtures.synthetic_bag import SyntheticSegment, write_synthetic_run
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec
from mr_halfcar_ros.offline.bagio import Bag, BagError, JointStateLayout
from mr_halfcar_ros.offline.bagio.chunk_data import payload, read_chunk
from mr_halfcar_ros.offline.bagio.deserialize import deserialize_joint_state
from mr_halfcar_ros.offline.bagio.locate import MCAP_MAGIC, read_metadata
from mr_halfcar_ros.offline.bagio.records import (
    message_index_body,
    message_index_record,
    message_records,
)
from mr_halfcar_ros.offline.bagio.vectors import VectorAccumulator

FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
CODEC_ERRORS = (ValueError, RuntimeError)
KEYS = [k for k, t in load_contract().topics.items()
        if t.type in ("sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu")]
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
stamps = st.integers(min_value=0, max_value=2**31 * 1_000_000_000 - 1)


# --- message decoders (nodes/codec.py) -----------------------------------------------------

@FUZZ
@given(key=st.sampled_from(KEYS), data=st.binary(max_size=600))
def test_codec_decode_of_arbitrary_bytes_raises_only_its_errors(key, data):
    c = codec.codec(key)
    try:
        stamp, values = c.decode(data)
    except CODEC_ERRORS:
        return
    assert isinstance(stamp, int) and len(values) == c.n


@FUZZ
@given(key=st.sampled_from(KEYS), data=st.data())
def test_codec_decode_of_mutated_messages_raises_only_its_errors(key, data):
    """A valid message with some bytes changed (the realistic junk: right size, wrong layout)."""
    c = codec.codec(key)
    raw = bytearray(c.encode(123, [0.5] * c.n))
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    raw = raw[:data.draw(st.integers(0, len(raw)))]
    try:
        stamp, values = c.decode(bytes(raw))
    except CODEC_ERRORS:
        return
    assert isinstance(stamp, int) and len(values) == c.n


@FUZZ
@given(key=st.sampled_from(KEYS), stamp=stamps, data=st.data())
def test_codec_round_trips_arbitrary_field_values(key, stamp, data):
    """Any stamp and any doubles (NaN, inf, subnormal) come back bit for bit."""
    c = codec.codec(key)
    values = data.draw(st.lists(floats, min_size=c.n, max_size=c.n))
    got_stamp, got = c.decode(c.encode(stamp, values))
    assert got_stamp == stamp
    assert np.array_equal(np.array(got), np.array(values), equal_nan=True)
    assert struct.pack(f"<{c.n}d", *got) == struct.pack(f"<{c.n}d", *values)


@FUZZ
@given(data=st.binary(max_size=40))
def test_stamp_from_cdr_raises_only_value_error(data):
    try:
        assert isinstance(codec.stamp_from_cdr(data), int)
    except ValueError:
        pass


# --- bag reader paths (offline/bagio) --------------------------------------------------------

def _bag_error_only(fn, *args):
    try:
        return fn(*args)
    except BagError:
        return None


@FUZZ
@given(buf=st.binary(max_size=400), offs=st.lists(st.integers(-50, 500), max_size=6),
       cids=st.sets(st.integers(0, 5), max_size=3))
def test_message_records_of_arbitrary_bytes(buf, offs, cids):
    arr = np.frombuffer(buf, dtype=np.uint8)
    got = _bag_error_only(message_records, arr, np.array(offs, dtype=np.int64), "x", cids)
    if got is not None:
        log_time, off, ln = got
        assert np.all(ln >= 0) and np.all(off + ln <= arr.shape[0])


@FUZZ
@given(buf=st.binary(max_size=300), pos=st.integers(-20, 320))
def test_message_index_records_of_arbitrary_bytes(buf, pos):
    arr = np.frombuffer(buf, dtype=np.uint8)
    _bag_error_only(message_index_record, arr, pos, "x")
    _bag_error_only(message_index_body, arr, max(pos, 0), len(buf), "x")


@FUZZ
@given(body=st.binary(max_size=300))
def test_chunk_records_and_their_data_of_arbitrary_bytes(body):
    mv = memoryview(body)
    got = _bag_error_only(read_chunk, mv, 0, len(body), "x")
    if got is not None:
        _bag_error_only(payload, got[0], "x")


@FUZZ
@given(data=st.binary(max_size=600))
def test_cdr_layout_and_deserializer_of_arbitrary_bytes(data):
    layout = JointStateLayout.parse(data)           # None: not the bulk decoder's layout
    if layout is not None:
        stamp, values, ok = layout.decode(np.frombuffer(data, np.uint8), np.array([0]))
        assert ok.shape == (1,)
    _bag_error_only(deserialize_joint_state, data)
    acc = VectorAccumulator("/t", None)
    arr = np.frombuffer(data, np.uint8)
    one = np.array([0], dtype=np.int64)
    _bag_error_only(acc.add, arr, one, one, np.array([len(data)], dtype=np.int64))


@FUZZ
@given(data=st.data())
def test_cdr_decoders_of_mutated_joint_states(data):
    """A real truth message with bytes changed, through the bulk decoder and the fallback."""
    c = codec.codec("truth")
    raw = bytearray(c.encode(7, list(range(c.n))))
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    raw = bytes(raw[:data.draw(st.integers(0, len(raw)))])
    acc = VectorAccumulator("/t", c.names)
    arr = np.frombuffer(raw + raw, np.uint8)                 # two messages of one layout
    offs = np.array([0, len(raw)], dtype=np.int64)
    try:
        acc.add(arr, np.array([1, 2], dtype=np.int64), offs,
                np.array([len(raw)] * 2, dtype=np.int64))
        res = acc.result()
        assert res.values.shape == (2, c.n)
    except BagError:
        pass


_meta_values = st.recursive(
    st.none() | st.booleans() | st.integers() | floats | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                 max_size=3),
    max_leaves=8)


@FUZZ
@given(fields=st.dictionaries(st.sampled_from(["storage_identifier", "relative_file_paths",
                                               "compression_mode", "custom_data", "version",
                                               "files", "message_count"]),
                              _meta_values, max_size=5),
       raw=st.binary(max_size=200), binary=st.booleans())
def test_metadata_with_arbitrary_field_values_or_bytes(tmp_path, fields, raw, binary):
    d = Path(tempfile.mkdtemp(dir=tmp_path))
    meta = d / "metadata.yaml"
    if binary:
        meta.write_bytes(raw)
    else:
        meta.write_text(yaml.safe_dump({"rosbag2_bagfile_information": fields}))
    info = _bag_error_only(read_metadata, meta)
    if info is not None:
        assert isinstance(info["storage_identifier"], str)
        assert all(isinstance(r, str) for r in info["relative_file_paths"])
    _bag_error_only(Bag, d)


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    """A small real bag (truth, segment, commands, run_params: several chunks' worth of
    records in one chunk) to damage."""
    d = tmp_path_factory.mktemp("fuzz_bag")
    return write_synthetic_run(d / "bag", [SyntheticSegment(2.0)], dwell=0.2, eval_s=0.1)


def _read_everything(path: Path, recover: bool) -> None:
    try:
        with Bag(path, recover=recover) as bag:
            for topic, info in bag.topics.items():
                if info.msgtype == "sensor_msgs/msg/JointState":
                    bag.read_vectors(topic)
                else:
                    bag.raw_messages(topic)
    except BagError:
        pass


@FUZZ
@given(data=st.data())
def test_whole_bags_with_bytes_changed_or_cut(small_bag, tmp_path, data):
    """Complete and cut-off MCAP files with arbitrary bytes changed: opened, every topic read,
    with and without --recover: a BagError (a TruncatedBagError is one) or arrays."""
    mcap = next(small_bag.glob("*.mcap"))
    raw = bytearray(mcap.read_bytes())
    for _ in range(data.draw(st.integers(0, 3))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        raw = raw[:data.draw(st.integers(0, len(raw)))]
    d = Path(tempfile.mkdtemp(dir=tmp_path)) / "bag"
    shutil.copytree(small_bag, d)
    next(d.glob("*.mcap")).write_bytes(bytes(raw))
    if data.draw(st.booleans()):
        (d / "metadata.yaml").unlink()                 # as a killed recorder leaves it
    for recover in (False, True):
        _read_everything(d, recover)


@FUZZ
@given(tail=st.binary(max_size=400))
def test_recovery_scan_of_arbitrary_mcap_bytes(tmp_path, tail):
    f = Path(tempfile.mkdtemp(dir=tmp_path)) / "x.mcap"
    f.write_bytes(MCAP_MAGIC + tail)
    for recover in (False, True):
        _read_everything(f, recover)
    assert f.read_bytes() == MCAP_MAGIC + tail          # reading never changes the file
