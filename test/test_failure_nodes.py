"""Controller and plant nodes under faults (real nodes, real topics): glitched sensor samples,
sensor timeout with fail-safe current and recovery, bad parameters (run time and start-up),
bad current commands at the plant, and a SIGKILLed controller process replaced by a new one."""
import math
import signal
import subprocess
import sys

import numpy as np
import pytest
from helpers import UDP_ONLY, plant_readings, spin_for, spin_until, start_process
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import codec, controller_node, endpoints, plant_node
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program
from mr_halfcar_ros.params import load_model_params
from mr_halfcar_ros.signals import SensorReadings

CON = load_contract()
MP = load_model_params()
I_MAX = MP.bouc_wen.i_max


class _Sensors:
    """A stand-in plant: publishes sensor samples and collects the controller's commands and
    diagnostics."""

    def __init__(self, ctx, add):
        self.node = add(Node("fake_sensors", context=ctx))
        self.codec = codec.SensorCodec()
        self.pubs = {k: endpoints.publisher(self.node, k, reliability="reliable", min_depth=100)
                     for k in SENSOR_TOPICS}
        self.cmds, self.diag = [], []
        cc = codec.codec("current_cmd")
        t = CON["current_cmd"]
        self.node.create_subscription(endpoints.msg_class(t.type), t.name,
                                      lambda d: self.cmds.append(cc.decode(d)),
                                      endpoints.qos_profile(t.qos, min_depth=10000), raw=True)
        t = CON["diagnostics"]
        self.node.create_subscription(endpoints.msg_class(t.type), t.name, self._on_diag,
                                      endpoints.qos_profile(t.qos, min_depth=100))

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.startswith("controller"):
                level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
                self.diag.append((level, st.message, {kv.key: kv.value for kv in st.values}))

    def publish(self, stamp, row):
        for k, data in self.codec.encode(stamp, list(row)).items():
            self.pubs[k].publish(data)


def _controller_graph(ctx, add, **params):
    ctrl = add(ControllerNode(context=ctx, parameter_overrides=[
        Parameter("sensor_qos", value="reliable"),
        *[Parameter(k, value=v) for k, v in params.items()]]))
    fake = _Sensors(ctx, add)
    ex = add(EventsExecutor(context=ctx))
    ex.add_node(ctrl)
    ex.add_node(fake.node)
    spin_until(ex, lambda: ctrl._inputs_matched() and ctrl.pub_cmd.get_subscription_count() > 0,
               what="no match")
    return ctrl, fake, ex


def _feed(ex, ctrl, fake, rows, k0):
    """One sample at a time, each processed before the next (about 1 kHz)."""
    for j, row in enumerate(rows):
        n = ctrl.n_samples
        fake.publish((k0 + j) * 1_000_000, row)
        spin_until(ex, lambda n=n: ctrl.n_samples > n, 5.0, f"sample {k0 + j} not processed")
    spin_for(ex, 0.05)


def test_glitched_samples_rejected_counted_commands_stay_safe(ros_context, graph):
    ctrl, fake, ex = _controller_graph(ros_context, graph, sensor_timeout=30.0)
    rows = plant_readings(120)
    names = SensorReadings.names()
    for j, (field, value) in enumerate([("acc_body_f", math.nan), ("gyro_pitch", math.inf),
                                        ("acc_axle_f", 60 * 9.81), ("stroke_r", 0.25)]):
        rows[40 + 10 * j][names.index(field)] = value
    _feed(ex, ctrl, fake, rows[:100], 0)
    spin_until(ex, lambda: ctrl.n_samples >= 100, what=f"{ctrl.n_samples} samples")
    ctrl.publish_diagnostics()
    spin_until(ex, lambda: fake.diag and int(fake.diag[-1][2]["rejected_samples"]) == 4,
               what=str(fake.diag[-1:]))
    assert ctrl.runtime.rejected == 4
    vals = np.array([v for _, v in fake.cmds])
    assert len(vals) == 50 and np.all(np.isfinite(vals)) and np.all((vals >= 0) & (vals <= I_MAX))
    assert np.all(np.isfinite(ctrl.runtime.estimator.estimates.as_matrix()))


def test_sensor_timeout_failsafe_error_and_recovery(ros_context, graph):
    ctrl, fake, ex = _controller_graph(ros_context, graph, sensor_timeout=0.1,
                                       failsafe_current=0.5)
    rows = plant_readings(200)
    _feed(ex, ctrl, fake, rows[:60], 0)                # then silence
    spin_until(ex, lambda: ctrl.blind and len([c for c in fake.cmds if c[1] == (0.5, 0.5)]) >= 3,
               what="no fail-safe commands")
    spin_until(ex, lambda: any(d[0] == 2 for d in fake.diag), what="no ERROR diagnostics")
    err = [d for d in fake.diag if d[0] == 2][-1]
    assert "fail-safe current 0.5 A" in err[1] and err[2]["sensor_timeout_active"] == "True"
    n_before, n_diag = len(fake.cmds), len(fake.diag)
    _feed(ex, ctrl, fake, rows[60:100], 60)            # data returns: control resumes by itself
    assert not ctrl.blind and ctrl.n_sensor_timeouts == 1
    resumed = [c for c in fake.cmds[n_before:] if c[0] in {k * 1_000_000 for k in range(60, 100)}]
    assert len(resumed) >= 15
    # the recovery is reported OK (at once, on the first sample back); not "the latest report":
    # once the feed above ends the controller is rightly blind again after its 0.1 s, which a
    # slow machine reaches before this line
    spin_until(ex, lambda: any(d[0] == 0 for d in fake.diag[n_diag:]),
               what=f"no OK after recovery: levels {[d[0] for d in fake.diag[n_diag:]]}")


def test_safety_parameters_have_ranges_and_bad_values_keep_the_old_one(ros_context):
    ctrl = ControllerNode(context=ros_context)
    try:
        for name, bad in [("failsafe_current", 2.0), ("damper_travel", -0.1),
                          ("sensor_timeout", 0.0),
                          ("max_acceleration", 1e9), ("algorithm", "bang_bang")]:
            old = ctrl.get_parameter(name).value
            res = ctrl.set_parameters([Parameter(name, value=bad)])[0]
            assert not res.successful and res.reason, name
            assert ctrl.get_parameter(name).value == old
        res = ctrl.set_parameters([Parameter("algorithm", value="x")])[0]
        assert "unknown controller" in res.reason
        d = ctrl.describe_parameters(["failsafe_current"])[0]
        assert d.floating_point_range[0].to_value == pytest.approx(1.33) and d.description
    finally:
        ctrl.destroy_node()


BAD_FILES = {
    "not_yaml": ("{node}:\n  ros__parameters:\n    algorithm: [skyhook\n", "params file"),
    "type": ("{node}:\n  ros__parameters:\n    {float_param}: abc\n", "expecting type 'DOUBLE'"),
    "range": ("{node}:\n  ros__parameters:\n    {float_param}: -5.0\n", "out of range"),
    "unknown_name": ("{node}:\n  ros__parameters:\n    no_such_parameter: 1.0\n",
                     "unknown parameter(s) no_such_parameter"),
}


@pytest.mark.parametrize("which,case", [(w, c) for w in ("controller", "plant")
                                        for c in sorted(BAD_FILES)]
                         + [("controller", "unknown_algorithm"), ("plant", "bad_fallback")])
def test_malformed_params_file_refused_at_start(which, case, tmp_path, capsys):
    main = controller_node.main if which == "controller" else plant_node.main
    if case == "unknown_algorithm":
        text = "controller:\n  ros__parameters:\n    algorithm: foo\n"
        expect = "unknown controller; known: passive"
    elif case == "bad_fallback":
        text = "plant:\n  ros__parameters:\n    fallback: maybe\n"
        expect = "must be 'hold' or 'failsafe'"
    else:
        text, expect = BAD_FILES[case]
        text = text.format(node=which, float_param="g_f" if which == "controller" else "dwell")
    f = tmp_path / "p.yaml"
    f.write_text(text)
    import rclpy.utilities
    try:
        assert main([which, "--ros-args", "--params-file", str(f)]) == 2
    finally:                      # main() used (and shut down) the default context: a fresh one
        rclpy.utilities.get_default_context(shutting_down=True)
    err = capsys.readouterr().err
    assert expect in err, err


def test_plant_counts_and_clips_bad_commands(ros_context, graph):
    """A misbehaving controller answers with NaN, negative, too large and malformed commands."""
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("command_timeout", value=0.5),
        Parameter("wait_for_controller", value=5.0)]))
    bad = graph(Node("bad_controller", context=ros_context))
    cc, ac = codec.codec("current_cmd"), codec.codec("segment_ack")
    sc, tc = codec.codec("segment"), codec.codec("truth")
    cmd_pub = endpoints.publisher(bad, "current_cmd")
    ack_pub = endpoints.publisher(bad, "segment_ack")
    answers = iter([(0.2, 0.3), (math.nan, 0.4), (-1.0, 5.0), "junk", (0.6, math.inf)]
                   + [(0.1, 0.1)] * 100)
    truth = []
    i_f, i_r = CON["truth"].names.index("i_f"), CON["truth"].names.index("i_r")

    def on_truth(data):
        stamp, v = tc.decode(data)
        truth.append((stamp, v[i_f], v[i_r]))
        if (stamp // 1_000_000) % 2 == 0:
            a = next(answers)
            if a == "junk":                          # a JointState with the wrong names
                m = endpoints.msg_class(CON["current_cmd"].type)()
                m.header.stamp = codec.ns_to_time(stamp)
                m.name, m.position = ["x"], [1.0]
                cmd_pub.publish(m)
                cmd_pub.publish(cc.encode(stamp, [0.5, 0.5]))
            else:
                cmd_pub.publish(cc.encode(stamp, list(a)))

    bad.create_subscription(endpoints.msg_class(CON["truth"].type), CON["truth"].name, on_truth,
                            endpoints.qos_profile(CON["truth"].qos, min_depth=1000), raw=True)
    bad.create_subscription(endpoints.msg_class(CON["segment"].type), CON["segment"].name,
                            lambda d: ack_pub.publish(ac.encode(sc.decode(d)[0],
                                                                [sc.decode(d)[1][0]])),
                            endpoints.qos_profile(CON["segment"].qos), raw=True)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(plant)
    ex.add_node(bad)
    spin_until(ex, lambda: plant.sub_cmd.get_publisher_count() > 0, what="no match")
    plant.begin(make_program([2.0], "in", 0.04, 0.02, 0.3))
    spin_until(ex, lambda: plant.done, what="plant hung")
    spin_until(ex, lambda: len(truth) >= plant.published["truth"], what="truth samples missing")
    got = {s // 1_000_000: (a, b) for s, a, b in truth}
    # the command for sample k acts from sample k+1 on (zero-order hold)
    assert got[1] == (0.2, 0.3)
    assert got[3] == (0.2, 0.4)                       # NaN: the previous command is held
    assert got[5] == (0.0, I_MAX)                     # clipped into [0, 1.33]
    assert got[7] == (0.5, 0.5)                       # the malformed one was ignored
    assert got[9] == (0.6, 0.5)                       # inf: the previous 0.5 is held
    assert plant.n_invalid_cmds == 1
    assert int(plant.sim.clipped.sum()) == 4
    diag = {}
    dn = graph(Node("diag_probe", context=ros_context))
    dn.create_subscription(endpoints.msg_class(CON["diagnostics"].type), CON["diagnostics"].name,
                           lambda m: diag.update({kv.key: kv.value for st in m.status
                                                  if st.name.startswith("plant")
                                                  for kv in st.values}),
                           endpoints.qos_profile(CON["diagnostics"].qos))
    ex.add_node(dn)
    # both ends matched (a volatile sample reaches only the readers its writer has matched)
    spin_until(ex, lambda: dn.count_publishers(CON["diagnostics"].name) > 0
               and plant.pub_diag.get_subscription_count() > 0, what="no diag")
    plant.publish_diagnostics()
    spin_until(ex, lambda: "clipped_commands" in diag, what="no plant diagnostics")
    assert diag["clipped_commands"] == "4" and diag["invalid_commands"] == "1"


# The plant and controllers of the kill test talk over UDP, as nodes on two machines do
# (helpers.UDP_ONLY: what a SIGKILL leaves of Fast DDS's shared-memory transport)


def _controller_proc():
    return start_process([sys.executable, "-m", "mr_halfcar_ros.nodes.controller_node",
                          "--ros-args", "-p", "algorithm:=skyhook"], extra_env=UDP_ONLY)


def test_sigkilled_controller_plant_falls_back_and_a_new_controller_takes_over(ros_context, graph):
    con = CON
    obs = graph(Node("observer", context=ros_context))
    diag, cmds = {}, [0]

    ctrl_diag: dict = {}
    diag_count = [0]

    def on_diag(msg):
        for st in msg.status:
            if st.name.startswith("plant"):
                diag_count[0] += 1
                diag.update({kv.key: kv.value for kv in st.values})
                diag["_level"] = st.level[0] if isinstance(st.level, bytes) else int(st.level)
            elif st.name.startswith("controller"):
                ctrl_diag.update({kv.key: kv.value for kv in st.values})

    obs.create_subscription(endpoints.msg_class(con["diagnostics"].type), con["diagnostics"].name,
                            on_diag, endpoints.qos_profile(con["diagnostics"].qos, min_depth=100))
    obs.create_subscription(endpoints.msg_class(con["current_cmd"].type), con["current_cmd"].name,
                            lambda d: cmds.__setitem__(0, cmds[0] + 1),
                            endpoints.qos_profile(con["current_cmd"].qos, min_depth=1000),
                            raw=True)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(obs)
    ctrl = _controller_proc()
    plant = start_process([sys.executable, "-m", "mr_halfcar_ros.nodes.plant_node", "--ros-args",
                           # a program longer than all the waits below can add up to on a
                           # slow, busy machine (the test ends the plant itself): a 60 s one
                           # ran out during a cold start under load, before the restart
                           "-p", "mode:=realtime", "-p", "frequencies:=[2.0]",
                           "-p", "dwell:=3600.0",
                           "-p", "eval_window:=1.0", "-p", "command_timeout:=0.2",
                           "-p", "fallback:=failsafe", "-p", "failsafe_current:=0.5",
                           "-p", "wait_for_controller:=30.0",
                           # this test is about the fallback: the rate and missed-period levels
                           # (honest under load, test_health.py) are out of its way
                           "-p", "diag_rate_warn:=1.0", "-p", "diag_rate_error:=1.0",
                           "-p", "diag_missed_warn:=1000000", "-p", "diag_missed_error:=1000000"],
                          extra_env=UDP_ONLY)
    ctrl2 = None
    try:
        # the controller in control (on a busy machine, e.g. the other test worker compiling a
        # cold numba cache, a command may come later than the 0.2 s timeout once at start: wait
        # for the steady state this test starts from instead of asserting it at one moment)
        spin_until(ex, lambda: int(diag.get("commands", 0)) > 200
                   and diag.get("fallback_active") == "False", 60.0,
                   "the plant never got commands steadily", [plant, ctrl])
        ctrl.send_signal(signal.SIGKILL)
        ctrl.communicate(timeout=10)
        n_diag_seen = diag_count[0]
        try:
            spin_until(ex, lambda: diag.get("fallback_active") == "True", 60.0,
                       "no fallback after the kill", [plant])
        except AssertionError:
            plant.send_signal(signal.SIGINT)
            raise AssertionError(f"no fallback after the kill: {diag_count[0] - n_diag_seen} "
                                 f"plant diagnostics since, the last {diag}\nplant: "
                                 f"{plant.communicate(timeout=20)[0]}") from None
        assert diag["_level"] == 1 and int(diag["command_timeouts"]) >= 1
        steps_then = int(diag["steps"])
        spin_until(ex, lambda: int(diag["steps"]) > steps_then + 500, 20.0,   # carries on
                   "the plant stopped after the kill", [plant])
        assert diag["fallback_active"] == "True"
        n_cmds = int(diag["commands"])
        cmd_name = con["current_cmd"].name

        def cmd_publishers():
            return {bytes(i.endpoint_gid) for i in obs.get_publishers_info_by_topic(cmd_name)}
        # the restart comes once DDS has dropped the killed participant (its lease ran out and
        # its command publisher left the graph), as a supervisor's restart after a crash would;
        # a process started while the dead one is still listed can take its participant id,
        # hence its ports, and a writer may then go on delivering to the dead reader's proxy.
        # Dropped by the plant itself, not only by this observer: the two participants' leases
        # run out apart, and a restart the observer allowed while the plant still held the dead
        # one matched the plant and received nothing for 300 s (CI on a fresh clone, UDP)
        diag.pop("command_publishers", None)          # from a report made after the kill
        spin_until(ex, lambda: not cmd_publishers() and diag.get("command_publishers") == "0",
                   120.0, "the killed controller's publisher never left the graph", [plant])
        before = cmd_publishers()
        ctrl_diag.clear()                    # from here on: the new controller's
        ctrl2 = _controller_proc()
        # synchronised on events, not on a fixed wait from the spawn: the new process starts
        # (imports, kernels from the cache, or compiled on a cold one), its command publisher
        # is discovered and it receives the plant's samples (discovery of the five sensor
        # topics both ways), however long a loaded machine takes; from then on it must take
        # over within 30 s
        def wait_or_report(cond, timeout, what):
            """spin_until, and on failure both processes' output with the diagnostics seen."""
            try:
                spin_until(ex, cond, timeout, what, [plant, ctrl2])
            except AssertionError:
                for p in (plant, ctrl2):
                    p.send_signal(signal.SIGINT)
                raise AssertionError(f"{what}: controller {ctrl_diag}\nplant {diag}\n"
                                     f"plant: {plant.communicate(timeout=20)[0]}\n"
                                     f"controller: {ctrl2.communicate(timeout=20)[0]}") from None

        wait_or_report(lambda: cmd_publishers() - before
                       and int(ctrl_diag.get("samples", 0)) > 0, 300.0,
                       "the new controller never received samples")
        wait_or_report(lambda: diag.get("fallback_active") == "False"
                       and int(diag.get("commands", 0)) > n_cmds + 200, 30.0,
                       "the new controller did not take over")
        assert diag["_level"] == 0
    finally:
        for p in (plant, ctrl, ctrl2):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
        outs = {}
        for p in (plant, ctrl, ctrl2):
            if p is not None:
                try:
                    outs[p.pid] = p.communicate(timeout=20)[0]
                except subprocess.TimeoutExpired:
                    p.kill()
    assert plant.returncode == 0
    # the new controller joined the running segment (its start adopted from the latched
    # announcement, whichever of it and the first samples came first): never "late"
    assert "announced after its start" not in outs[ctrl2.pid], outs[ctrl2.pid]


def test_end_of_the_plants_program_is_not_a_sensor_fault(ros_context, graph):
    """Real time, one process: after the last announced segment the controller idles at the
    fail-safe current with OK diagnostics (the analysis must not flag the last segment)."""
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("wait_for_controller", value=10.0)]))
    ctrl = graph(ControllerNode(context=ros_context, parameter_overrides=[
        Parameter("sensor_timeout", value=0.05)]))
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(plant)
    ex.add_node(ctrl)
    plant.begin(make_program([2.0], "in", 0.3, 0.1, 0.3))
    spin_until(ex, lambda: plant.done, 30.0, "plant did not finish")
    # a stall of more than sensor_timeout while the program ran (a busy machine, one process)
    # is a sensor timeout, rightly; what the end of the program must not add is another one
    during = ctrl.n_sensor_timeouts
    spin_until(ex, lambda: ctrl.blind and ctrl.program_ended, 30.0, "not idle")
    failsafe = ctrl.n_failsafe_cmds
    spin_until(ex, lambda: ctrl.n_idle_cmds > 2, 30.0, "no idle commands")
    # the fail-safe commands of the idle tail count apart: failsafe_commands, a fault counter
    # for the analysis, stays where the program left it
    assert ctrl.n_sensor_timeouts == during and ctrl.n_failsafe_cmds == failsafe
    got = []
    ctrl.pub_diag.publish = lambda data: got.append(data)     # what it would report now
    ctrl.publish_diagnostics()
    st = got[0].status[0]
    level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
    assert level == 0 and "program ended" in st.message
    values = {kv.key: kv.value for kv in st.values}
    assert int(values["idle_commands"]) > 2 and int(values["failsafe_commands"]) == failsafe
