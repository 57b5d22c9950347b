"""A lockstep plant paced on a recorder in another process (the plant's `recorder_lead`, the
recorder's report on /halfcar/recorder_progress, nodes/recorder_progress.py).

A stopped recorder (SIGSTOP: a process the machine gives no CPU at all) holds the plant at
exactly the lead, and once it runs again its bag holds every message of every sample. With
the pacing off, the same stop loses samples for good (the writers keep 1000), so the complete
bag is the pacing's doing. The controller (skyhook, on sim time) sees the long pause as a
paused simulation, not as the blind fault, so the paced run still equals the batch engine.
The report itself: at the first per-sample message, then every 100, the older of the paced
topics' latest stamps."""
import contextlib
import os
import signal
import sys
import time

import numpy as np
import pytest
from helpers import RecorderProgress, spin_until, start_process
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import endpoints, plant_endpoints
from mr_halfcar_ros.nodes.codec import codec, stamp_from_cdr
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.guard import InvalidMessage
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program
from mr_halfcar_ros.nodes.recorder_pacing import LOOKUP_NS, PENDING, UNNAMED, RecorderPacing
from mr_halfcar_ros.nodes.recorder_progress import (
    MAX_DUE,
    MAX_NAME,
    MAX_RECORDERS,
    REPORT_EVERY,
    ProgressReport,
    decode_report,
    encode_report,
)
from mr_halfcar_ros.nodes.scheduler import State
from mr_halfcar_ros.offline.bagio import Bag
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.params import STREAM_NAMES, load_controller_params, load_model_params

DT = 1_000_000

# The writers a recorder's readers must have matched, as the reader sees them, before a test
# stops it: the writer side can have matched a reader that has not yet matched it, and a
# volatile reader drops what comes before its own match (the controller's command writer, made
# last, was the one first seen missed; under load it was the plant's damper stroke writer, the
# last sensor writer made: 7 of 1200 strokes lost, and the pacing then held the plant's end)
PER_SAMPLE_WRITERS = {"current_cmd": 1, "truth": 1, "sensor_sync": 1,
                      **{k: 1 for k in SENSOR_TOPICS}}


def _sync(stamp, counts=(1, 1, 1, 1, 1)):
    return codec("sensor_sync").encode(stamp, [float(c) for c in counts])


def test_progress_report_is_the_latest_sample_taken_whole_first_at_once_then_every_100():
    sent = []
    r = ProgressReport(["segment", "truth", "sensor_sync", "imu_body_front", "damper_stroke"],
                       lambda stamp, written: sent.append((stamp, written)), lambda: 42)
    assert r.keys == ("sensor_sync", "truth", "imu_body_front", "damper_stroke")
    for k in range(150):             # the plant's order: sensor messages, the sync, the truth
        r.taken("imu_body_front", k * DT)
        r.taken("damper_stroke", k * DT)
        r.taken("sensor_sync", k * DT, _sync(k * DT))
        r.taken("truth", k * DT)
    # sync 0 at once (its sensor messages are in; no truth yet), then every 100 sync and
    # truth messages: after sync 50 (truth 49) and sync 100 (truth 99)
    assert REPORT_EVERY == 100 and r.reports == 3
    assert sent == [(0, 42), (49 * DT, 42), (99 * DT, 42)]
    # a stopped recorder gets its messages back by retransmission, a topic at a time: sample
    # 150's sync and truth before its damper stroke. It is not taken until the stroke is
    r.taken("imu_body_front", 150 * DT)
    r.taken("sensor_sync", 150 * DT, _sync(150 * DT))
    r.taken("truth", 150 * DT)
    r.flush()
    assert sent[-1] == (149 * DT, 42)                 # not sample 150: its stroke is due
    r.taken("damper_stroke", 150 * DT)
    r.flush()
    assert sent[-1] == (150 * DT, 42)
    # a sample whose stream published nothing on a topic (a count of 0) does not wait for it
    r.taken("imu_body_front", 151 * DT)
    r.taken("sensor_sync", 151 * DT, _sync(151 * DT, (1, 1, 1, 1, 0)))
    r.taken("truth", 151 * DT)
    r.flush()
    assert sent[-1] == (151 * DT, 42)
    with pytest.raises(InvalidMessage):                # a sync that counts nonsense
        r.taken("sensor_sync", 152 * DT, _sync(152 * DT, (1, 1, 1, 1, 1e9)))
    one = []
    r1 = ProgressReport(["truth"], lambda stamp, written: one.append(stamp), lambda: 0)
    for k in range(250):
        r1.taken("truth", k * DT)
    assert one == [0, 100 * DT, 200 * DT]
    r1.flush()                          # the 49 messages after the last report, at once
    r1.flush()                          # and nothing more: nothing new was taken
    assert one == [0, 100 * DT, 200 * DT, 249 * DT] and r1.reports == 4
    assert ProgressReport(["current_cmd", "segment"], print, lambda: 0).keys == ()
    # without the sync, the sensor topics are not counted (nothing says what to expect)
    assert ProgressReport(["truth", "imu_body_front"], print, lambda: 0).keys == ("truth",)



def test_the_flush_timer_reports_a_remainder_only_once_the_messages_pause():
    sent = []
    r = ProgressReport(["truth"], lambda stamp, written: sent.append(stamp), lambda: 0)
    k = 0
    for _ in range(30):                 # a real-time stream: 7 samples between two ticks
        for _ in range(7):
            r.taken("truth", k * DT)
            k += 1
        r.tick()
    # only the first message and every 100th: no remainder while the messages flow
    assert sent == [0, 100 * DT, 200 * DT] and k == 210
    r.tick()                            # the first tick with nothing new: the remainder
    assert sent[-1] == 209 * DT and r.reports == 4
    r.tick()
    r.tick()                            # and nothing more until something new is taken
    assert r.reports == 4
    r.taken("truth", k * DT)
    r.tick()                            # that tick saw a message: it waits for a quiet one
    assert r.reports == 4
    r.tick()
    assert sent[-1] == 210 * DT and r.reports == 5
    # a report between two ticks that leaves the same count since it is still new work
    r2 = ProgressReport(["truth"], lambda stamp, written: None, lambda: 0)
    for j in range(150):
        r2.taken("truth", j * DT)       # reports at 0 and 100; 49 since
    r2.tick()
    for j in range(150, 250):
        r2.taken("truth", j * DT)       # the report at 200 and again 49 since
    r2.tick()
    assert r2.reports == 3              # not taken for a pause: the reports moved on
    r2.tick()
    assert r2.reports == 4
def test_progress_report_takes_a_sample_whole_in_any_order_of_arrival():
    """Topics interleaved at random (each topic's own messages in order, as one reliable
    writer delivers them), counts of 0-2 messages per topic and sample: after every message
    the report's sample is the latest one whose sync is taken and whose topics each hold the
    messages of all syncs up to it, counted here directly from what was taken."""
    rng = np.random.default_rng(15)
    topics = ("imu_body_front", "damper_stroke")
    for trial in range(20):
        n = 40
        counts = rng.integers(0, 3, size=(n, 2))
        queues = {"sensor_sync": [(k, None) for k in range(n)]}
        for j, t in enumerate(topics):
            queues[t] = [(k, None) for k in range(n) for _ in range(counts[k, j])]
        r = ProgressReport(["sensor_sync", *topics], lambda stamp, written: None, lambda: 0)
        syncs, got = 0, [0, 0]
        while any(queues.values()):
            key = rng.choice([k for k, q in queues.items() if q])
            k, _ = queues[key].pop(0)
            if key == "sensor_sync":
                full = dict.fromkeys(STREAM_NAMES, 1) | dict(zip(topics, counts[k]))
                r.taken(key, k * DT, _sync(k * DT, [full[t] for t in STREAM_NAMES]))
                syncs += 1
            else:
                r.taken(key, k * DT)
                got[topics.index(key)] += 1
            need = np.cumsum(counts[:syncs], axis=0)
            whole = [k for k in range(syncs) if (need[k] <= got).all()]
            # complete samples are a prefix: counts only grow
            expect = whole[-1] * DT if whole else None
            assert r.latest.get("sensor_sync") == expect, (trial, key, k)


def test_a_sync_past_the_backlog_still_counts_for_the_samples_after_it():
    """MAX_DUE syncs wait for messages: the next sync is not kept, but its count is, so that
    the report never names a later sample before that sync's messages are in too."""
    r = ProgressReport(["sensor_sync", "imu_body_front"], lambda stamp, written: None, lambda: 0)
    for k in range(MAX_DUE + 1):             # sync MAX_DUE finds the backlog full
        r.taken("sensor_sync", k * DT, _sync(k * DT))
    for k in range(MAX_DUE):
        r.taken("imu_body_front", k * DT)
    assert r.latest["sensor_sync"] == (MAX_DUE - 1) * DT
    r.taken("sensor_sync", (MAX_DUE + 1) * DT, _sync((MAX_DUE + 1) * DT))
    r.taken("imu_body_front", MAX_DUE * DT)  # sample MAX_DUE's message: not yet MAX_DUE + 1's
    assert r.latest["sensor_sync"] == (MAX_DUE - 1) * DT
    r.taken("imu_body_front", (MAX_DUE + 1) * DT)
    assert r.latest["sensor_sync"] == (MAX_DUE + 1) * DT


def test_a_report_names_its_recorder_and_only_recorders_on_the_graph_pace():
    # the name travels in header.frame_id; a report without one decodes as nameless
    assert decode_report(encode_report(7 * DT, 12, "/car1/recorder#ab"), 7 * DT) == (
        7 * DT, "/car1/recorder#ab")
    assert decode_report(encode_report(7 * DT, 12), 9 * DT) == (7 * DT, "")
    with pytest.raises(InvalidMessage):
        decode_report(encode_report(7 * DT, 12, "/r#" + "x" * MAX_NAME), 9 * DT)
    on_graph, wall, asked = ["/a"], [0], []

    def recorders():
        asked.append(wall[0])
        return list(on_graph)
    p = RecorderPacing(3 * DT, 10 * LOOKUP_NS, recorders, lambda: wall[0])
    p.start(-DT)                         # one recorder present: it has taken nothing yet
    assert p.n_pending == 1 and p.slowest == -DT and p.behind(3 * DT) and not p.behind(2 * DT)
    # no name, or a node that is no recorder on the graph: refused, counted, never paced on
    assert p.report(0, "") == (False, False) and p.report(0, "/junk#1") == (False, False)
    assert p.taken == {} and p.n_pending == 1 and p.refused == 2
    assert p.report(4 * DT, "/a#1") == (True, False)
    assert p.taken == {"/a#1": 4 * DT} and p.n_pending == 0
    assert p.report(2 * DT, "/a#1") == (False, False) and p.taken["/a#1"] == 4 * DT
    # the graph is asked at most once per LOOKUP_NS, whatever arrives
    n = len(asked)
    for i in range(100):
        p.report(0, f"/junk#{i}")
    assert len(asked) == n and p.refused == 102
    # a late recorder, slower: it sets the pace from its first report; two recorders of one
    # node name stay apart
    on_graph += ["/b", "/b"]
    wall[0] += LOOKUP_NS
    assert p.report(3 * DT, "/b#2") == (False, False) and p.slowest == 3 * DT
    assert p.report(1 * DT, "/b#3") == (False, False) and p.slowest == DT
    # a stalled one that holds a wait up is dropped once it has not moved for the timeout,
    # counted from the later of its last move and the wait's start; a moving one is kept
    t0 = wall[0]                                      # the wait begins
    holds_up = lambda stamp: stamp < 6 * DT           # noqa: E731 (the end waits for 6 dt)
    wall[0] += 5 * LOOKUP_NS
    assert p.report(5 * DT, "/a#1") == (False, False)    # /b#3 is still the slowest
    wall[0] += 5 * LOOKUP_NS + 1
    assert p.drop(wall[0], holds_up) == []            # a wait that began just now
    assert sorted(w for w, _ in p.drop(t0, holds_up)) == ["/b#2", "/b#3"]
    assert p.taken == {"/a#1": 5 * DT} and p.lost == {"/b#2", "/b#3"}
    assert p.report(4 * DT, "/b#2") == (False, True)             # back
    # the dropped /b#3 restarts (a new token), then the other /b leaves: two /b entries for
    # one /b publisher, so the stalest of them has gone
    wall[0] += LOOKUP_NS
    assert p.report(5 * DT, "/b#4") == (False, False)
    assert set(p.taken) == {"/a#1", "/b#2", "/b#4"} and p.drop(wall[0], holds_up) == []
    on_graph.remove("/b")
    wall[0] += LOOKUP_NS
    assert p.drop(wall[0], holds_up) == [("/b#2", "has gone")]
    # gone from the graph: dropped at once
    on_graph.clear()
    wall[0] += LOOKUP_NS
    assert sorted(p.drop(wall[0], holds_up)) == [("/a#1", "has gone"), ("/b#4", "has gone")]
    assert p.slowest is None
    # at most MAX_RECORDERS are paced on
    on_graph += [f"/r{i}" for i in range(2 * MAX_RECORDERS)]
    wall[0] += LOOKUP_NS
    for i in range(2 * MAX_RECORDERS):
        p.report(6 * DT, f"/r{i}#0")
    assert len(p.taken) == MAX_RECORDERS


def test_the_recorders_present_at_the_start_are_paced_on_named_or_not_yet():
    # discovery names a node after its endpoints match: at the start the plant may see a
    # recorder's report publisher without its node's name (UNNAMED); each one present counts
    on_graph, wall = [UNNAMED, UNNAMED, "/a"], [0]
    p = RecorderPacing(3 * DT, 10 * LOOKUP_NS, lambda: list(on_graph), lambda: wall[0])
    p.start(-DT)
    assert p.n_pending == 3 and p.slowest == -DT
    on_graph[:] = ["/a", "/b", "/c"]             # named now
    wall[0] += LOOKUP_NS
    assert p.report(5 * DT, "/c#1") == (False, False) and p.n_pending == 2
    assert p.report(6 * DT, "/a#1") == (False, False) and p.n_pending == 1 and p.slowest == -DT
    assert p.report(4 * DT, "/b#1") == (True, False) and p.n_pending == 0
    assert p.slowest == 4 * DT
    # pending ones that never report are dropped together after the timeout, and the first
    # report of a new name then says one of them is back
    p.start(-DT)
    assert p.n_pending == 3 and p.taken == {}               # a new program starts afresh
    wall[0] += 10 * LOOKUP_NS + 1
    assert p.drop(0, lambda stamp: True) == [(PENDING, "sent no report within 0.2 s")]
    assert p.n_pending == 0 and p.slowest is None
    assert p.report(2 * DT, "/a#2") == (True, True)
    on_graph.clear()                             # and gone, before any report
    p.start(-DT)
    assert p.n_pending == 0 and p.slowest is None
    # a report while a publisher has no node name yet may be that one's: taken
    on_graph[:] = [UNNAMED]
    p.start(-DT)
    assert p.report(3 * DT, "/u#1") == (True, False) and p.n_pending == 0
    # a report that comes before the graph shows its node as a recorder (its reader of the
    # truth not associated with it yet): refused, kept, and taken once the graph shows it
    on_graph[:] = ["/a"]
    p.start(-DT)
    on_graph[:] = []
    wall[0] += LOOKUP_NS
    assert p.report(4 * DT, "/a#7") == (False, False) and p.report(5 * DT, "/a#7") == (
        False, False)
    assert p.retry() is False and p.slowest == -DT        # not on the graph yet
    on_graph[:] = ["/a"]
    wall[0] += LOOKUP_NS
    assert p.retry() is True and p.taken == {"/a#7": 5 * DT} and p.n_pending == 0
    # a recorder that joins later does not take the place of a named one that has not reported
    on_graph[:] = ["/a"]
    p.start(-DT)
    on_graph.append("/z")
    wall[0] += LOOKUP_NS
    assert p.report(5 * DT, "/z#1") == (False, False)
    assert p.n_pending == 1 and p.slowest == -DT and p.taken == {"/z#1": 5 * DT}


def test_the_plant_takes_for_a_recorder_a_node_that_reports_and_reads_the_truth(ros_context,
                                                                              graph):
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep")]))
    rec = graph(Node("rec_like", context=ros_context))
    endpoints.publisher(rec, "recorder_progress")
    endpoints.subscription(rec, "truth", lambda data: None)
    junk = graph(Node("junk", context=ros_context))     # reports, reads nothing: no recorder
    endpoints.publisher(junk, "recorder_progress")
    ex = graph(EventsExecutor(context=ros_context))
    for n in (plant, rec, junk):
        ex.add_node(n)
    spin_until(ex, lambda: plant.sub_progress.get_publisher_count() == 2
               and plant_endpoints.recorders(plant) == ["/rec_like"], 30.0,
               lambda: f"the plant sees {plant_endpoints.recorders(plant)}")
    assert rec.get_fully_qualified_name() == "/rec_like"     # the name its reports carry


def _paced_pair(ros_context, graph, lead, **controller):
    """A lockstep plant paced at `lead` and a sim-time skyhook controller (`controller`:
    more of its parameters) on one events executor; no timeout of theirs ends a test's
    waits."""
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("recorder_lead", value=lead),
        Parameter("recorder_timeout", value=120.0), Parameter("command_timeout", value=120.0)]))
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("algorithm", value="skyhook"),
        *(Parameter(k, value=v) for k, v in controller.items())]))
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(plant)
    ex.add_node(ctrl)
    return plant, ctrl, ex


def _controller_state(ctrl):
    """What a failure message says of the controller (why it may not have answered)."""
    return (f"controller: {ctrl.n_samples} samples, last {ctrl.last_stamp}, {ctrl.n_cmds} "
            f"commands, dropped {ctrl.n_dropped}, blind {ctrl.watch.reason}, "
            f"pending {sorted(ctrl.pending)[:3]}, lifecycle {ctrl.lifecycle.state}")


def _pacing_state(plant):
    """What a failure message says of the plant's pacing on the recorders."""
    p = plant.sched.pacing
    return (f"pacing: taken {p.taken}, pending {dict(p.pending)}, refused {p.refused}, "
            f"recorders on the graph {plant_endpoints.recorders(plant)}")


def _command_stamps(bag):
    """What a failure message says of the commands a bag holds: how many, which stamps."""
    with Bag(bag) as b:
        stamps = [stamp_from_cdr(d) // DT for _, d in b.raw_messages(
            load_contract()["current_cmd"].name)]
    return f"{len(stamps)} commands, samples {stamps[:5]} ... {stamps[-5:]}"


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
        # longer than the controller's clock_timeout: a pause it must see as one (below)
        plant, ctrl, ex = _paced_pair(ros_context, graph, lead, clock_timeout=0.2)
        progress = RecorderProgress(ros_context, graph)
        spin_until(ex, lambda: plant.pub_truth.get_subscription_count() >= 1
                   and plant.pub_sync.get_subscription_count() >= 1
                   and all(p.get_subscription_count() >= 2 for _, p in plant.pub_sensors)
                   and plant.sub_progress.get_publisher_count() >= 1
                   and plant.pub_segment.get_subscription_count() >= 2
                   and ctrl.pub_cmd is not None and ctrl.pub_cmd.get_subscription_count() >= 2,
                   40.0, "the recorder never subscribed", [proc])
        progress.wait_for_matched("recorder", PER_SAMPLE_WRITERS, procs=[proc])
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
                           f"{plant.state.value}; {_controller_state(ctrl)}; "
                           f"{_pacing_state(plant)}", [proc])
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


def test_a_sim_time_recorder_reports_the_programs_last_samples_without_the_timeout(
        ros_context, graph, tmp_path):
    """The recorder as the lockstep launch starts it (use_sim_time): its timers run on the
    wall's steady clock, since /clock stops with the program. On the node's clock the last
    fewer than 100 messages were never reported and the plant waited recorder_timeout (120 s
    here) before ending; the program of 1234 samples ends on the last report instead."""
    n = 1234
    bag = tmp_path / "bag"
    with contextlib.ExitStack() as stack:
        proc = start_process([sys.executable, "-m", "mr_halfcar_ros.nodes.recorder_node",
                              "--ros-args", "-p", f"bag:={bag}", "-p", "sensor_qos:=reliable",
                              "-p", "use_sim_time:=true"])
        stack.callback(lambda: proc.poll() is None and proc.kill())
        plant, ctrl, ex = _paced_pair(ros_context, graph, 300)
        progress = RecorderProgress(ros_context, graph)
        spin_until(ex, lambda: plant.pub_truth.get_subscription_count() >= 1
                   and all(p.get_subscription_count() >= 2 for _, p in plant.pub_sensors)
                   and plant.sub_progress.get_publisher_count() >= 1
                   and ctrl.pub_cmd is not None and ctrl.pub_cmd.get_subscription_count() >= 2,
                   40.0, "the recorder never subscribed", [proc])
        progress.wait_for_matched("recorder", PER_SAMPLE_WRITERS, procs=[proc])
        amplitude = load_model_params().road.amplitude
        plant.begin(make_program([2.0], "in", n * 1e-3, 0.5, amplitude))
        # well under the recorder_timeout of 120 s, far over the program's own time
        spin_until(ex, lambda: plant.done, 60.0,
                   lambda: f"the plant did not finish: sample {plant.k_global}, "
                           f"{plant.state.value}; {_pacing_state(plant)}", [proc])
        sched = plant.sched                                     # the last sample reported
        assert sched.n_recorder_timeouts == 0
        assert sched.recorded_ns >= sched.seg_start_ns + (sched.n_samples - 1) * DT
        proc.send_signal(signal.SIGINT)
        output = proc.communicate(timeout=30)[0]
        assert proc.returncode == 0, output
    truth = _messages(bag)[load_contract()["truth"].name]
    assert truth == n and "nothing lost" in output, output


def test_two_recorders_pace_the_plant_on_the_slower_and_both_bags_are_complete(
        ros_context, graph, tmp_path):
    n, lead = 1200, 300
    procs = {name: start_process([
        sys.executable, "-m", "mr_halfcar_ros.nodes.recorder_node", "--ros-args",
        "-r", f"__node:={name}", "-p", f"bag:={tmp_path / name}", "-p", "sensor_qos:=reliable"])
        for name in ("rec_fast", "rec_slow")}
    stopped = False
    outputs = {}
    try:
        plant, ctrl, ex = _paced_pair(ros_context, graph, lead)
        spin_until(ex, lambda: plant.pub_truth.get_subscription_count() >= 2
                   and plant.pub_sync.get_subscription_count() >= 2
                   and all(p.get_subscription_count() >= 3 for _, p in plant.pub_sensors)
                   and sorted(plant_endpoints.recorders(plant)) == ["/rec_fast", "/rec_slow"]
                   and plant.pub_segment.get_subscription_count() >= 3
                   and ctrl.pub_cmd is not None and ctrl.pub_cmd.get_subscription_count() >= 3,
                   40.0, "the recorders never subscribed", list(procs.values()))
        # and the slow one's readers have matched the writers, as it sees them (PER_SAMPLE_WRITERS)
        progress = RecorderProgress(ros_context, graph)
        progress.wait_for_matched("rec_slow", PER_SAMPLE_WRITERS, procs=list(procs.values()))
        os.kill(procs["rec_slow"].pid, signal.SIGSTOP)
        stopped = True
        plant.begin(make_program([2.0], "in", n * 1e-3, 0.5, load_model_params().road.amplitude))
        spin_until(ex, lambda: plant.state is State.WAIT_REC, 60.0,
                   lambda: f"the plant ran to sample {plant.k_global} without waiting")
        assert plant.k_global == lead
        # the running recorder has taken all that is out: its reports do not release the plant
        def fast_taken():
            return max([v for k, v in plant.sched.pacing.taken.items()
                        if k.startswith("/rec_fast#")] or [-1])
        spin_until(ex, lambda: fast_taken() >= (lead - 1) * DT, 60.0,
                   "the running recorder never caught up", [procs["rec_fast"]])
        assert plant.state is State.WAIT_REC and plant.k_global == lead
        # the stopped one has not reported: it counts as present at the start, nothing taken
        assert plant.sched.pacing.n_pending == 1 and plant.sched.recorded_ns == -DT
        os.kill(procs["rec_slow"].pid, signal.SIGCONT)
        stopped = False
        spin_until(ex, lambda: plant.done, 120.0,
                   lambda: f"the plant did not finish: sample {plant.k_global}, "
                           f"{plant.state.value}; {_controller_state(ctrl)}; "
                           f"{_pacing_state(plant)}", list(procs.values()))
        assert plant.sched.n_recorder_timeouts == 0
        spin_until(ex, lambda: min(plant.sched.pacing.taken.values()) >= (n - 1) * DT, 60.0,
                   "the recorders never reported the last sample", list(procs.values()))
        # the commands are not paced on: the stopped one's come back when the controller's
        # writer retransmits them (its heartbeat: seconds), after the program's end
        for name in procs:
            progress.wait_for_received(name, {"current_cmd": n // 2}, procs=list(
                procs.values()))
        for name, proc in procs.items():
            proc.send_signal(signal.SIGINT)
            outputs[name] = proc.communicate(timeout=30)[0]
    finally:
        if stopped:
            os.kill(procs["rec_slow"].pid, signal.SIGCONT)
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
    con = load_contract()
    per_sample = [con[k].name for k in (*SENSOR_TOPICS, "sensor_sync", "truth")]
    for name, proc in procs.items():
        assert proc.returncode == 0, outputs[name]
        counts = _messages(tmp_path / name)
        assert {t: counts[t] for t in per_sample} == {t: n for t in per_sample}, (name, counts)
        assert "nothing lost" in outputs[name], (outputs[name], _command_stamps(tmp_path / name))
