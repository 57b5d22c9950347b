"""Real-time mode across two OS processes: the plant and controller console scripts as
subprocesses for a few seconds; the controller receives the sensor data and the plant the
commands (rates checked loosely; timing figures belong to the benchmark)."""
import signal
import time

from helpers import console, start_process
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import endpoints

DWELL = 3.0


def test_realtime_plant_and_controller_processes(ros_context, graph, tmp_path):
    con = load_contract()
    node = graph(Node("observer", context=ros_context))
    counts = {"truth": 0, "cmd": 0}
    diag = {}

    def on_diag(msg):
        for st in msg.status:
            diag[st.name.split(":")[0]] = {kv.key: kv.value for kv in st.values}

    for key, name in (("truth", "truth"), ("current_cmd", "cmd")):
        t = con[key]
        node.create_subscription(endpoints.msg_class(t.type), t.name,
                                 lambda d, name=name: counts.__setitem__(name, counts[name] + 1),
                                 endpoints.qos_profile(t.qos, min_depth=1000), raw=True)
    t = con["diagnostics"]
    endpoints.subscription(node, "diagnostics", on_diag, raw=False)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(node)
    ctrl = start_process(console("mr-halfcar-controller", "mr_halfcar_ros.nodes.controller_node")
                         + ["--ros-args", "-p", "algorithm:=skyhook"], cwd=tmp_path)
    plant = start_process(console("mr-halfcar-plant", "mr_halfcar_ros.nodes.plant_node")
                          + ["--ros-args", "-p", "mode:=realtime", "-p", "frequencies:=[2.0]",
                             "-p", f"dwell:={DWELL}", "-p", "eval_window:=1.0"], cwd=tmp_path)
    try:
        end = time.monotonic() + 60.0
        while plant.poll() is None:
            assert time.monotonic() < end, "the plant did not finish"
            assert ctrl.poll() is None, ctrl.communicate()[0]
            ex.spin_once(timeout_sec=0.05)
        for _ in range(20):
            ex.spin_once(timeout_sec=0.05)
        plant_out = plant.communicate()[0]
        assert plant.returncode == 0, plant_out
        ctrl.send_signal(signal.SIGINT)
        ctrl_out = ctrl.communicate(timeout=20)[0]
        assert ctrl.returncode == 0, ctrl_out
    finally:
        for p in (plant, ctrl):
            if p.poll() is None:
                p.kill()
    n = int(DWELL * 1000)
    assert "program done" in plant_out
    p, c = diag["plant"], diag["controller"]
    # loose (>= 5 % of nominal): on a loaded 2-core machine Python nodes lose real time; the
    # timing figures are the benchmark's business
    assert int(p["steps"]) == n
    assert int(p["commands"]) > 0.05 * n / 2, p         # the plant received commands
    assert int(c["samples"]) > 0.05 * n, c              # the controller received sensor data
    assert int(c["commands"]) > 0.05 * n / 2, c
    assert counts["truth"] > 0.05 * n and counts["cmd"] > 0.05 * n / 2, counts
