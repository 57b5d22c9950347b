"""Issue 14, finding 2: in real time every segment reset happens, under CPU load too. The plant
and controller console scripts run as processes beside a bounded CPU-bound process (one busy
loop per core, each ending by itself); the controller must have had every announcement before
the segment's first sample (its diagnostics count `late_segment_announcements`; it logs "not
reset" for each) and have reached the last segment. Before: the announcement went out one
plant period ahead of the first sample on another topic and lost the race under load."""
import os
import signal
import sys
import time

from helpers import console, start_process
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from mr_halfcar_ros.nodes import endpoints

N_SEG, DWELL = 16, 0.25
HOG = "import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end:\n    pass\n"


def test_every_realtime_segment_resets_the_controller_under_cpu_load(ros_context, graph,
                                                                     tmp_path):
    node = graph(Node("observer", context=ros_context))
    diag = {}

    def on_diag(msg):
        for st in msg.status:
            diag[st.name.split(":")[0]] = {kv.key: kv.value for kv in st.values}

    endpoints.subscription(node, "diagnostics", on_diag, raw=False)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(node)
    freqs = ",".join(f"{1.0 + 0.5 * j}" for j in range(N_SEG))
    hogs = [start_process([sys.executable, "-c", HOG.format(s=60)])
            for _ in range(os.cpu_count() or 2)]
    ctrl = start_process(console("mr-halfcar-controller", "mr_halfcar_ros.nodes.controller_node")
                         + ["--ros-args", "-p", "algorithm:=skyhook", "-p",
                            "sensor_timeout:=5.0"], cwd=tmp_path)
    plant = start_process(console("mr-halfcar-plant", "mr_halfcar_ros.nodes.plant_node")
                          + ["--ros-args", "-p", "mode:=realtime", "-p", f"frequencies:=[{freqs}]",
                             "-p", f"dwell:={DWELL}", "-p", "eval_window:=0.1",
                             "-p", "command_timeout:=5.0"], cwd=tmp_path)
    try:
        end = time.monotonic() + 120.0
        while plant.poll() is None:
            assert time.monotonic() < end, "the plant did not finish"
            assert ctrl.poll() is None, ctrl.communicate()[0]
            ex.spin_once(timeout_sec=0.05)
        plant_out = plant.communicate()[0]
        assert plant.returncode == 0, plant_out
        while int(diag.get("controller", {}).get("segment", -1)) != N_SEG - 1:
            assert time.monotonic() < end, diag
            ex.spin_once(timeout_sec=0.05)
        ctrl.send_signal(signal.SIGINT)
        ctrl_out = ctrl.communicate(timeout=30)[0]
    finally:
        for p in (plant, ctrl, *hogs):
            if p.poll() is None:
                p.kill()
                p.wait()
    c = diag["controller"]
    assert c["late_segment_announcements"] == "0" and "not reset" not in ctrl_out, ctrl_out
    assert f"segment {N_SEG - 1}:" in plant_out
