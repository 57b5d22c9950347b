"""Recorder and analysis under failure: SIGKILL leaves a bag the analysis reads with --recover; an
unwritable path or a full disk gives a clear error, a non-zero exit and no bag that looks complete;
a bag of a run with faults (a broken stroke sensor) has them reported by the analysis."""
import errno
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import UDP_ONLY, RecorderProgress, spin_until, start_process
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec, endpoints
from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program
from mr_halfcar_ros.nodes.recorder_node import RecorderNode, RecorderWriteError
from mr_halfcar_ros.nodes.recorder_node import main as recorder_main
from mr_halfcar_ros.offline import analyze
from mr_halfcar_ros.offline.bagio import Bag, BagError


@pytest.fixture
def graph(ros_context):
    made = []

    def add(thing):
        made.append(thing)
        return thing

    yield add
    for thing in reversed(made):
        try:
            thing.destroy_node() if hasattr(thing, "destroy_node") else thing.shutdown()
        except RecorderWriteError:
            pass


def _recorder(bag, *extra, kill=False):
    """The recorder process; `kill`: it will be SIGKILLed, so it talks over UDP only
    (helpers.UDP_ONLY)."""
    return start_process([sys.executable, "-m", "mr_halfcar_ros.nodes.recorder_node", "--ros-args",
                          "-p", f"bag:={bag}", *extra], extra_env=UDP_ONLY if kill else None)


def _evaluable_on_disk(bag, index):
    """True once the bag as it is on disk now (no footer while the recorder runs: its complete
    MCAP chunks, read by the recovery reader) holds what evaluating segment `index` needs."""
    try:
        result = analyze.analyze_bag(bag, recover=True)
    except (BagError, analyze.AnalysisError, FileNotFoundError):
        return False                   # nothing yet, or not this segment's window yet
    return any(s.index == index for s in result.segments)


def _what_is_on_disk(bag):
    try:
        result = analyze.analyze_bag(bag, recover=True)
    except (BagError, analyze.AnalysisError, FileNotFoundError) as exc:
        return f"the bag on disk: {exc}"
    return f"the bag on disk evaluates segments {[s.index for s in result.segments]}"


def _stopped(proc):
    """Stop the recorder with SIGINT (it closes the bag and says what it lost); its last lines."""
    proc.send_signal(signal.SIGINT)
    try:
        out = proc.communicate(timeout=30)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        out = proc.communicate()[0]
    return "the recorder said: " + " | ".join(out.strip().splitlines()[-3:])


def test_sigkilled_recorder_leaves_a_bag_the_analysis_recovers(ros_context, graph, tmp_path):
    bag = tmp_path / "killed"
    proc = _recorder(bag, "-p", "sensor_qos:=reliable", kill=True)
    try:
        # a wait for the recorder (its pacing, below) is bounded by the recorder's timeout,
        # not the command's: the controller is in this executor and answers at once
        plant = graph(PlantNode(context=ros_context, parameter_overrides=[
            Parameter("mode", value="lockstep"), Parameter("command_timeout", value=5.0),
            Parameter("recorder_timeout", value=60.0)]))
        ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
            Parameter("use_sim_time", value=True), Parameter("algorithm", value="passive")]))
        ex = graph(EventsExecutor(context=ros_context))
        ex.add_node(plant)
        ex.add_node(ctrl)
        diag = RecorderProgress(ros_context, graph)
        # the recorder has matched every publisher it needs before the first sample: the
        # latched segment announcements (depth 1: matched late, segment 0's is lost once
        # segment 1 is announced) and run_params (matched late, stamped late)
        spin_until(ex, lambda: plant.pub_truth.get_subscription_count() >= 1
                   and all(p.get_subscription_count() >= 2 for _, p in plant.pub_sensors)
                   and plant.pub_segment.get_subscription_count() >= 2
                   and plant.pub_params.get_subscription_count() >= 1
                   and ctrl.pub_params.get_subscription_count() >= 1
                   and ctrl.pub_cmd.get_subscription_count() >= 2,
                   40.0, "the recorder never subscribed", [proc])
        # and it has both nodes' run_params (latched: delivered after the match, which under
        # load came after the whole program once, into the chunk the kill cuts off; the
        # analysis needs the controller's)
        diag.wait_for_params_of({"/plant", "/controller"}, procs=[proc])
        # ~2.3 kB per sample: 1.6 s of samples are ~3.5 MiB, three complete 1 MiB MCAP chunks,
        # which hold segment 0; segment 1's end stays in the open chunk that the kill cuts off
        plant.begin(make_program([2.0, 3.0], "in", 0.8, 0.4, 0.3))
        # A recorder in another process that fell more than the writers' 1000-sample history
        # behind lost samples for good, which a busy 2-core machine made happen here (a stress
        # run: ~400 of 1600 lost). The plant now paces itself on the recorder's reports
        # (recorder_lead, 500 samples): the recorder has all of segment 0 whatever its CPU.
        spin_until(ex, lambda: plant.done, 120.0, lambda: f"the plant did not finish: sample "
                   f"{plant.k_global}, {plant.state.value}", [proc])
        assert plant.sched.n_recorder_timeouts == 0
        # kill only once segment 0 is on disk (the recorder hands complete chunks to the OS at
        # least once a second); polled between executor turns, bounded
        end = time.monotonic() + 60.0
        while not _evaluable_on_disk(bag, 0):
            assert proc.poll() is None, proc.communicate()[0]
            if time.monotonic() > end:
                raise AssertionError(f"segment 0 never reached the bag on disk: "
                                     f"{_what_is_on_disk(bag)}; {_stopped(proc)}")
            for _ in range(10):
                ex.spin_once(timeout_sec=0.02)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (bag / "metadata.yaml").exists()      # it does not look complete
    out = tmp_path / "res"
    assert analyze.main([str(bag), "--out", str(out), "--quiet"]) == 2    # "rerun with --recover"
    assert analyze.main([str(bag), "--out", str(out), "--quiet", "--recover"]) == 0
    summary = (out / "summary.md").read_text()
    assert "**truncated**" in summary
    rows = (out / "transmissibility.csv").read_text().splitlines()
    assert len(rows) >= 2 and ",2.0," in rows[1], rows        # at least segment 0 recovered


def test_unwritable_bag_path_is_refused_and_nothing_is_created(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    import rclpy.utilities
    try:
        rc = recorder_main(["recorder", "--ros-args", "-p", f"bag:={blocker / 'bag'}"])
    finally:                      # main() used (and shut down) the default context: a fresh one
        rclpy.utilities.get_default_context(shutting_down=True)
    assert rc == 2
    err = capsys.readouterr().err
    assert "cannot create bag" in err and str(blocker / "bag") in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def _full_disk(sink, budget):
    """Make the recorder's file run out of space after `budget` bytes, like a full disk: the
    write that crosses it writes what fits, the next one fails with ENOSPC."""
    real = sink.os_write
    left = [budget]

    def write(fd, data):
        if left[0] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = real(fd, data[:left[0]])
        left[0] -= n
        return n
    sink.os_write = write


_N_WRITTEN = re.compile(r"the (\d+) messages of its complete chunks are in (\S+) ")


@pytest.mark.parametrize("budget", [10_000, 1_600_000])
def test_full_disk_sets_the_bag_aside_holding_what_the_error_says(ros_context, graph, tmp_path,
                                                                   budget):
    """In-process, with a write hook (portable; the tmpfs test below does it for real): the
    error names the messages the .incomplete bag holds, and --recover reads exactly those (the
    first ones published, none lost in between) and finds the topic even when no chunk was
    complete (10 kB)."""
    bag = tmp_path / "full"
    rec = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter("bag", value=str(bag)), Parameter("topics", value=["truth"])])
    _full_disk(rec.writer.storage.bio, budget)
    node = graph(Node("feeder", context=ros_context))
    pub = endpoints.publisher(node, "truth", min_depth=5000)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(node)
    ex.add_node(rec)
    spin_until(ex, lambda: pub.get_subscription_count() > 0, 20.0, "no match")
    tc = codec.codec("truth")
    n = 4000                           # ~2.6 MB of truth: past both budgets
    for k in range(n):
        pub.publish(tc.encode(k * 1_000_000, np.zeros(tc.n)))
        if k % 100 == 99:              # never more than the subscription's depth in flight
            spin_until(ex, lambda k=k: rec.failed is not None or rec.counts["truth"] == k + 1,
                       30.0, f"message {k} not received ({rec.counts['truth']})")
        if rec.failed is not None:
            break
    # until the write fails (or everything arrived: the close then fails)
    spin_until(ex, lambda: rec.failed is not None or rec.counts["truth"] == n, 30.0,
               f"neither a write failure nor all {n} messages ({rec.counts['truth']})")
    with pytest.raises(RecorderWriteError, match="No space left on device") as info:
        rec.close()
    msg = str(info.value)
    m = _N_WRITTEN.search(msg)
    assert m, msg
    kept = int(m.group(1))
    assert m.group(2) == str(tmp_path / "full.incomplete")
    assert not bag.exists()
    assert not (tmp_path / "full.incomplete" / "metadata.yaml").exists()
    with Bag(tmp_path / "full.incomplete", recover=True) as b:
        assert b.topics[load_contract()["truth"].name].count == kept
        got = b.read_vectors(load_contract()["truth"].name)
    assert len(got) == kept
    np.testing.assert_array_equal(got.stamp, np.arange(kept) * 1_000_000)
    if budget > 1_100_000:
        assert kept > 0                 # the first 1 MiB chunk was complete
    else:
        assert kept == 0
    with pytest.raises(RecorderWriteError):        # it keeps saying so
        rec.destroy_node()


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("mount") is None,
                    reason="needs root to mount a tmpfs")
def test_full_tmpfs_recorder_process_exits_3_and_sets_the_bag_aside(ros_context, graph, tmp_path):
    """A real full disk (1.2 MB tmpfs): exit 3, the bag set aside, and --recover reads exactly
    the messages the error says are in it (at least one complete 1 MiB chunk)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1200k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("mount failed")
    try:
        bag = mnt / "bag"
        proc = _recorder(bag, "-p", "topics:=[truth]")
        try:
            node = graph(Node("feeder", context=ros_context))
            t = load_contract()["truth"]
            pub = node.create_publisher(endpoints.msg_class(t.type), t.name,
                                        endpoints.qos_profile(t.qos, min_depth=1000))
            ex = graph(EventsExecutor(context=ros_context))
            ex.add_node(node)
            spin_until(ex, lambda: pub.get_subscription_count() > 0, 30.0, "no match", [proc])
            tc = codec.codec("truth")
            # publish until the recorder stops on the write error and exits by itself (bounded;
            # the exit status is checked below): a burst of a fixed count is not enough on a busy
            # machine, where a recorder behind the writer's 1000-message history got 1664 of
            # 12000 (< 1.2 MB) and never filled the disk. No SIGINT while it shuts down: one that
            # lands after its handlers are gone ends it by the signal (seen under load)
            end = time.monotonic() + 120.0
            k = 0
            while proc.poll() is None and time.monotonic() < end:
                for _ in range(50):
                    pub.publish(tc.encode(k * 1_000_000, np.zeros(tc.n)))
                    k += 1
                ex.spin_once(timeout_sec=0.001)
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            output = proc.communicate(timeout=30)[0]
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 3, output
        assert "No space left on device" in output and "bag.incomplete" in output
        assert not bag.exists() and (mnt / "bag.incomplete").is_dir()
        assert not (mnt / "bag.incomplete" / "metadata.yaml").exists()
        m = _N_WRITTEN.search(output)
        assert m, output
        with Bag(mnt / "bag.incomplete", recover=True) as b:
            assert b.topics[t.name].count == int(m.group(1)) > 0
            assert len(b.read_vectors(t.name)) == int(m.group(1))
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_analysis_reports_the_faults_of_a_run_with_a_broken_stroke_sensor(tmp_path):
    """A real faulty run: a front stroke sensor 0.2 m off (beyond the damper's 0.1 m travel), so
    the controller rejects every sample; the analysis flags the segment instead of staying
    silent."""
    model = tmp_path / "broken_sensor.yaml"
    model.write_text("sensors:\n  stroke_bias: 0.2\n")
    bag = tmp_path / "faulty"
    run_graph.run(run_graph.build_parser().parse_args([
        "--quiet", "--controllers", "skyhook", "--phases", "in", "--freqs", "2:2:1",
        "--dwell", "0.3", "--eval-window", "0.1", "--bag", str(bag),
        "--model-params", str(model)]))
    out = tmp_path / "res"
    assert analyze.main([str(bag), "--out", str(out), "--quiet"]) == 0
    summary = (out / "summary.md").read_text()
    assert "rejected_samples" in summary and "segments 0" in summary, summary
