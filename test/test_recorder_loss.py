"""Issue 14, findings 4 and 9 (bag side): the recorder knows what it lost - per topic received
against expected, on /diagnostics (WARN), in the bag's metadata, and in mr-halfcar-analyze - and
the bag's metadata.yaml names the ROS distribution (jazzy, not 'rosbags')."""
from types import SimpleNamespace

import yaml
from fixtures.synthetic_bag import SyntheticSegment, write_synthetic_run
from helpers import spin_until
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mr_halfcar_ros.nodes import codec, endpoints
from mr_halfcar_ros.nodes.diagnostics import diagnostic_array
from mr_halfcar_ros.nodes.recorder_node import RecorderNode
from mr_halfcar_ros.offline import analyze
from mr_halfcar_ros.offline.analyze.loss import recorder_loss_faults
from mr_halfcar_ros.offline.bagio import Bag


def test_recorder_reports_lost_samples_on_diagnostics_metadata_and_analysis(
        ros_context, graph, tmp_path):
    bag = tmp_path / "bag"
    rec = graph(RecorderNode(context=ros_context, parameter_overrides=[
        Parameter("bag", value=str(bag)), Parameter("topics", value=["truth", "diagnostics"])]))
    fake = graph(Node("plant", context=ros_context))
    truth = endpoints.publisher(fake, "truth", min_depth=1000)
    diag_pub = endpoints.publisher(fake, "diagnostics")
    seen = []

    def on_diag(msg):
        seen.extend((st.level[0], st.message) for st in msg.status if st.name.startswith("rec"))

    endpoints.subscription(fake, "diagnostics", on_diag, raw=False)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(rec)
    ex.add_node(fake)
    spin_until(ex, lambda: truth.get_subscription_count() > 0
               and diag_pub.get_subscription_count() > 1)
    tc = codec.codec("truth")
    for k in range(100):
        if not 40 <= k < 70:                       # 30 samples never reach the bag
            truth.publish(tc.encode(k * 1_000_000, [0.0] * 24))
    # the plant's own count says 100 were published
    diag_pub.publish(diagnostic_array(0, "plant: half-car plant", "mr_halfcar_plant", 0, "ok",
                                      {"node": "/plant", "published_samples": 100}))
    spin_until(ex, lambda: rec.counts["truth"] == 70 and rec.loss.reported.get("truth") == 100)
    spin_until(ex, lambda: (1, "lost: truth 30 of 100") in seen, what=str(seen[-3:]))
    rec.close()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy"
    info = yaml.safe_load(meta["custom_data"]["mr_halfcar.recorder"])
    assert info["loss"]["truth"] == {"received": 70, "expected": 100, "lost": 30}
    with Bag(bag) as b:
        faults = recorder_loss_faults(b, [SimpleNamespace(index=0)])
    assert [f.what for f in faults] == ["truth: 30 of 100 messages lost (30.0 %)"]


def test_messages_in_flight_at_a_status_are_not_lost_until_the_next_one():
    from mr_halfcar_ros.nodes.loss import LossAccount
    counts = {"imu_body_front": 0, "damper_stroke": 0, "truth": 0}
    acct = LossAccount(counts, "/")
    # a sample's accelerometer in, its stroke and truth still in flight: nothing lost yet
    counts.update(imu_body_front=500, damper_stroke=499, truth=499)
    assert acct.status()[:2] == (0, "ok")
    counts.update(imu_body_front=1500, damper_stroke=1499, truth=1500)   # they came
    level, msg, values = acct.status()
    assert (level, msg, values["lost_messages"]) == (0, "ok", 0)
    # expected at the last status (1500) and still not here a status later: lost, and the
    # bag, once closed, counts every message expected
    counts.update(imu_body_front=2500, damper_stroke=2499, truth=2499)
    assert acct.status()[:2] == (0, "ok")          # 1499 of the 1500 due: in flight, or...
    counts.update(imu_body_front=3500, damper_stroke=2499, truth=3500)
    level, msg, values = acct.status()              # ... 2500 due, 2499 come: 1 lost
    assert (level, msg) == (1, "lost: damper_stroke 1 of 3500")
    assert values["damper_stroke_lost"] == 1
    level, msg, _ = acct.status(settled=True)
    assert (level, msg) == (1, "lost: damper_stroke 1001 of 3500")
    assert acct.report()["damper_stroke"] == {"received": 2499, "expected": 3500, "lost": 1001}


def test_analysis_flags_a_segment_whose_window_lacks_commands(tmp_path, capsys):
    segs = [SyntheticSegment(2.0 + k) for k in range(3)]
    # segment 1 loses ten commands of its evaluation window (its last 0.5 s)
    bag = write_synthetic_run(tmp_path / "gappy", segs, dwell=1.0, eval_s=0.5,
                              current_cmd_fn=lambda k, j: None if k == 1 and 700 <= j < 720
                              else [0.5, 0.5])
    out = tmp_path / "out"
    assert analyze.main([str(bag), "--out", str(out)]) == 0
    summary = (out / "summary.md").read_text()
    line = [ln for ln in summary.splitlines() if "current commands of its evaluation" in ln]
    # the segment table's row and the faults list, both segment 1's only
    assert len(line) == 2 and all("10 of the 250" in ln for ln in line), summary
    assert line[0].startswith("| gappy | 1 |") and "segment 1 (" in line[1], line
