"""A lockstep plant paced on a recorder in another process (the plant's `recorder_lead`, the
recorder's report on /halfcar/recorder_progress, nodes/recorder_progress.py).

A stopped recorder (SIGSTOP: a process the machine gives no CPU at all) holds the plant at
exactly the lead, and once it runs again its bag holds every message of every sample. With
the pacing off, the same stop loses samples for good (the writers keep 1000), so the complete
bag is the pacing's doing. The controller (skyhook, on sim time) sees the long pause as a
paused simulation, not as the blind fault, so the paced run still equals the batch engine.
The report itself: at the first per-sample message, then every 100, the older of the paced
topics' latest stamps."""
import os
import signal
import sys
import time

import pytest
from helpers import RecorderProgress, spin_until, start_process
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program
from mr_halfcar_ros.nodes.recorder_progress import REPORT_EVERY, ProgressReport
from mr_halfcar_ros.nodes.scheduler import State
from mr_halfcar_ros.offline.bagio import Bag
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.params import load_controller_params, load_model_params

DT = 1_000_000


def test_progress_report_is_the_older_paced_stamp_first_at_once_then_every_100():
    sent = []
    r = ProgressReport(["segment", "truth", "sensor_sync", "imu_body_front"],
                       lambda stamp, written: sent.append((stamp, written)), lambda: 42)
    assert r.keys == ("sensor_sync", "truth")
    for k in range(150):             # the plant's order: the sample's sync, then its truth
        r.taken("sensor_sync", k * DT)
        r.taken("truth", k * DT)
    # message 1 (sync 0) at once, 101 (sync 50: truth only has 49) and 201 (sync 100)
    assert REPORT_EVERY == 100 and r.reports == 3
    assert sent == [(0, 42), (49 * DT, 42), (99 * DT, 42)]
    one = []
    r1 = ProgressReport(["truth"], lambda stamp, written: one.append(stamp), lambda: 0)
    for k in range(250):
        r1.taken("truth", k * DT)
    assert one == [0, 100 * DT, 200 * DT]
    r1.flush()                          # the 49 messages after the last report, at once
    r1.flush()                          # and nothing more: nothing new was taken
    assert one == [0, 100 * DT, 200 * DT, 249 * DT] and r1.reports == 4
    assert ProgressReport(["current_cmd", "segment"], print, lambda: 0).keys == ()


def _messages(bag):
    with Bag(bag) as b:                # the counts of the MCAP summary, per topic
        return {t: info.count for t, info in b.topics.items()}


@pytest.mark.parametrize("lead", [300, 0])
def test_a_stopped_recorder_holds_a_lockstep_plant_at_its_lead_and_then_has_every_sample(
        ros_context, graph, tmp_path, lead):
    n = 2000                                   # twice the writers' history
    bag = tmp_path / "bag"
    proc = start_process([sys.executable, "-m", "mr_halfcar_ros.nodes.recorder_node",
                          "--ros-args", "-p", f"bag:={bag}", "-p", "sensor_qos:=reliable"])
    stopped = False
    try:
        plant = graph(PlantNode(context=ros_context, parameter_overrides=[
            Parameter("mode", value="lockstep"), Parameter("recorder_lead", value=lead),
            Parameter("recorder_timeout", value=120.0),
            Parameter("command_timeout", value=120.0)]))
        ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
            Parameter("use_sim_time", value=True), Parameter("algorithm", value="skyhook"),
            Parameter("clock_timeout", value=0.2)]))
        ex = graph(EventsExecutor(context=ros_context))
        ex.add_node(plant)
        ex.add_node(ctrl)
        progress = RecorderProgress(ros_context, graph)
        spin_until(ex, lambda: plant.pub_truth.get_subscription_count() >= 1
                   and plant.pub_sync.get_subscription_count() >= 1
                   and all(p.get_subscription_count() >= 2 for _, p in plant.pub_sensors)
                   and plant.sub_progress.get_publisher_count() >= 1
                   and plant.pub_segment.get_subscription_count() >= 2,
                   40.0, "the recorder never subscribed", [proc])
        os.kill(proc.pid, signal.SIGSTOP)
        stopped = True
        amplitude = load_model_params().road.amplitude
        plant.begin(make_program([2.0], "in", n * 1e-3, 0.5, amplitude))
        if lead:
            # a recorder that has taken nothing: samples 0 .. lead-1 go out, the control
            # instant at `lead` waits; and it stays there while the recorder cannot run
            spin_until(ex, lambda: plant.state is State.WAIT_REC, 60.0,
                       lambda: f"the plant ran to sample {plant.k_global} without waiting")
            assert plant.k_global == lead and plant.published["truth"] == lead
            # longer than the controller's clock_timeout: a paused simulation, not blind
            spin_until(ex, lambda: ctrl.watch.paused(time.monotonic_ns()), 30.0,
                       "the controller never saw the simulation paused")
            assert not ctrl.blind and ctrl.n_sensor_timeouts == 0 and ctrl.n_failsafe_cmds == 0
            assert plant.k_global == lead and plant.state is State.WAIT_REC
        else:
            spin_until(ex, lambda: plant.done, 120.0, "the unpaced plant did not finish")
        os.kill(proc.pid, signal.SIGCONT)
        stopped = False
        spin_until(ex, lambda: plant.done, 120.0,
                   lambda: f"the plant did not finish: sample {plant.k_global}, "
                           f"{plant.state.value}", [proc])
        if lead:
            assert plant.sched.n_recorder_waits >= 1 and plant.sched.n_recorder_timeouts == 0
            progress.wait_for(n, procs=[proc])      # the recorder has written every truth
        proc.send_signal(signal.SIGINT)
        output = proc.communicate(timeout=30)[0]
    finally:
        if stopped:
            os.kill(proc.pid, signal.SIGCONT)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output
    # the run, paused or not, is the batch engine's (eq. 20-23 over the evaluation window)
    batch = run_batch([Scenario(load_controller_params(overrides={"algorithm": "skyhook"}),
                                "in", 2.0)], load_model_params(), dwell=n * 1e-3,
                      eval_window=0.5).T
    for name in ("T_vs", "T_ws", "T_as", "T_es"):
        assert plant.results[0][name] == pytest.approx(batch[name][0], rel=1e-9, abs=0), name
    assert ctrl.n_sensor_timeouts == 0
    con = load_contract()
    counts = _messages(bag)
    per_sample = [con[k].name for k in (*SENSOR_TOPICS, "sensor_sync", "truth")]
    if lead:
        assert {t: counts[t] for t in per_sample} == {t: n for t in per_sample}, output
        assert "nothing lost" in output
    else:                      # the writers kept the last 1000: the rest is gone for good
        assert counts[con["truth"].name] < n, counts
