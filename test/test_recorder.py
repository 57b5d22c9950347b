"""The recorder's bags: every contract topic with the expected counts for a known run length,
readable with rosbags, raw bytes with header stamps, run parameters stored; refuses to overwrite;
complete after SIGINT / SIGTERM of a recorder process."""
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import RecorderProgress, console, start_process
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import codec, endpoints
from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.nodes.recorder_node import RecorderError, RecorderNode
from mr_halfcar_ros.nodes.recorder_node import main as recorder_main
from mr_halfcar_ros.offline.evaluation import transmissibility

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _read(bag):
    out = {}
    with AnyReader([Path(bag)], default_typestore=TYPESTORE) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, raw, conn))
        return out, reader


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bag_holds_every_contract_topic_with_expected_counts(tmp_path, storage):
    bag = tmp_path / "run"
    dwell, ev, freqs = 0.5, 0.25, [2.0, 4.8]
    out = run_graph.run(run_graph.build_parser().parse_args([
        "--quiet", "--controllers", "skyhook", "--phases", "in", "--freqs", "2.0:4.8:2.8",
        "--dwell", str(dwell), "--eval-window", str(ev), "--bag", str(bag), "--storage", storage]))
    n = int(len(freqs) * dwell * 1000)
    con = load_contract()
    msgs, _ = _read(bag)
    # not recorded: /clock, and the recorder's own progress report
    expected = {k: t.name for k, t in con.topics.items()
                if k != "clock" and t.publisher != "recorder"}
    assert set(msgs) == set(expected.values())
    counts = {k: len(msgs[name]) for k, name in expected.items()}
    for k in SENSOR_TOPICS + ("truth",):
        assert counts[k] == n, k
    assert counts["current_cmd"] == n // 2
    # (an acknowledgement not followed by its segment's first sample within 0.1 s is repeated)
    acks = {raw for _, raw, _ in msgs[expected["segment_ack"]]}
    assert counts["segment"] == len(acks) == len(freqs)
    assert counts["run_params"] >= 2 and counts["diagnostics"] >= 2
    # raw CDR, bag time = header stamp = sample time; deserialisable by rosbags
    tc = codec.codec("truth")
    rows = []
    for t, raw, _conn in msgs[con["truth"].name]:
        stamp, values = tc.decode(raw)
        assert t == stamp
        rows.append(values)
    assert [t for t, _, _ in msgs[con["truth"].name]] == [k * 1_000_000 for k in range(n)]
    one = TYPESTORE.deserialize_cdr(msgs[con["imu_body_front"].name][7][1], "sensor_msgs/msg/Imu")
    assert codec.stamp_ns(one) == 7_000_000 and one.header.frame_id == "body_front"
    # the bag reproduces the run's transmissibilities (eq. 20-23 over the evaluation window)
    truth = np.array(rows).reshape(len(freqs), int(dwell * 1000), -1)
    names = con["truth"].names
    w = slice(int((dwell - ev) * 1000), None)
    for j, seg in enumerate(out["segments"]):
        T_vs = transmissibility(truth[j, w, names.index("v_s")], truth[j, w, names.index("v_rf")])
        assert T_vs == pytest.approx(seg["T_vs"], rel=1e-12)
    # both nodes' parameters, in the bag (latched topic) and its metadata
    params = [yaml.safe_load(TYPESTORE.deserialize_cdr(raw, "std_msgs/msg/String").data)
              for _, raw, _ in msgs[con["run_params"].name]]
    assert {"/plant", "/controller"} <= {k for p in params for k in p}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = meta["custom_data"]
    stored = yaml.safe_load(custom["mr_halfcar.run_params"])
    assert stored["/controller"]["ros__parameters"]["algorithm"] == "skyhook"
    assert stored["/plant"]["ros__parameters"]["mode"] == "lockstep"
    assert len(yaml.safe_load(custom["mr_halfcar.plan"])) == len(freqs)
    assert meta["storage_identifier"] == storage


def test_run_graph_records_a_topic_subset(tmp_path):
    bag = tmp_path / "subset"
    run_graph.run(run_graph.build_parser().parse_args([
        "--quiet", "--controllers", "passive_0A", "--phases", "anti", "--freqs", "3:3:1",
        "--dwell", "0.2", "--eval-window", "0.1", "--bag", str(bag),
        "--record-topics", "truth,segment"]))
    msgs, _ = _read(bag)
    con = load_contract()
    assert {k: len(v) for k, v in msgs.items()} == {con["truth"].name: 200, con["segment"].name: 1}


def test_recorder_refuses_to_overwrite(tmp_path, ros_context):
    (tmp_path / "bag").mkdir()
    with pytest.raises(RecorderError, match="refusing to overwrite"):
        RecorderNode(context=ros_context,
                     parameter_overrides=[Parameter("bag", value=str(tmp_path / "bag"))])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_process_leaves_a_complete_bag_on_signal(tmp_path, ros_context, graph, sig):
    bag = tmp_path / "sig"
    proc = start_process(console("mr-halfcar-recorder", "mr_halfcar_ros.nodes.recorder_node")
                         + ["--ros-args", "-p", f"bag:={bag}"], cwd=tmp_path)
    try:
        con = load_contract()
        node = graph(Node("feeder", context=ros_context))
        pub = endpoints.publisher(node, "truth", min_depth=1000)
        ex = graph(EventsExecutor(context=ros_context))
        ex.add_node(node)
        progress = RecorderProgress(ros_context, graph)
        end = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0:
            assert proc.poll() is None, proc.communicate()[0]
            assert time.monotonic() < end, "recorder never subscribed"
            ex.spin_once(timeout_sec=0.05)
        tc = codec.codec("truth")
        for k in range(300):
            pub.publish(tc.encode(k * 1_000_000, np.full(tc.n, float(k))))
            if k % 50 == 0:
                ex.spin_once(timeout_sec=0.001)
        progress.wait_for(300, procs=[proc])     # the recorder has written them all
        proc.send_signal(sig)
        output = proc.communicate(timeout=20)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output
    assert (bag / "metadata.yaml").is_file()
    msgs, _ = _read(bag)
    got = [tc.decode(raw) for _, raw, _ in msgs[con["truth"].name]]
    assert [s for s, _ in got] == [k * 1_000_000 for k in range(300)]
    assert got[-1][1][0] == 299.0


def test_recorder_main_reports_existing_bag(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    assert recorder_main(["recorder", "--ros-args", "-p", f"bag:={tmp_path / 'x'}"]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
