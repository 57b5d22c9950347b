#!/usr/bin/env python3
"""Soak benchmark (not in CI): the real-time graph, plant and controller as two OS processes, for
--minutes N (default 30). Every minute it prints the plant step rate, the controller's sample and
command rates, latency percentiles (plant: sample publication -> command received; controller:
sample stamp -> command published) and the resident set size (RSS) of both processes, read from
/proc. At the end: first vs last minute (drift of rates and latency, growth of RSS) and a
PASS/FAIL verdict; --out FILE also writes the table as Markdown.

  scripts/setup_env && .venv/bin/python scripts/benchmarks/soak.py --minutes 30 \
      [--algorithm skyhook] [--out soak.md]

Isolation: unless set, ROS_DOMAIN_ID (from this PID) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
sys.path.insert(0, str(ROOT))



ROW_FORMAT = ("{minute:4.1f}  {plant_hz:8.1f}  {rt:9.3f}  {jit99:8.2f}  {cmd_hz:6.1f}  "
              "{smp_hz:6.1f}  {plat50:8.3f}  {plat99:8.3f}  {platmax:8.2f}  {clat50:8.3f}  "
              "{clat99:8.3f}  {missed:6.0f}  {timeouts:8.0f}  {dropped:7.0f}  {rss_p:9.1f}  "
              "{rss_c:8.1f}  {cpu_p:8.0f}%  {cpu_c:7.0f}%")


def _row_line(r):
    """One minute's line of the table (the header above it names the columns)."""
    return ROW_FORMAT.format(**r)

def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def cpu_s(pid: int) -> float:
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
    except OSError:
        return math.nan


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--algorithm", default="skyhook")
    ap.add_argument("--out", help="also write the per-minute table (Markdown) here")
    ap.add_argument("--interval", type=float, default=60.0, help="report interval, s")
    a = ap.parse_args(argv)

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from mr_halfcar_ros.contract import load_contract
    from mr_halfcar_ros.nodes import endpoints

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.setdefault("ROS_LOG_DIR", "/tmp/mr_halfcar_soak_log")
    dwell = a.minutes * 60.0 + 30.0
    py = sys.executable
    log = subprocess.DEVNULL
    ctrl = subprocess.Popen(
        [
            py,
            "-m",
            "mr_halfcar_ros.nodes.controller_node",
            "--ros-args",
            "-p",
            f"algorithm:={a.algorithm}",
        ],
        env=env,
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    plant = subprocess.Popen(
        [
            py,
            "-m",
            "mr_halfcar_ros.nodes.plant_node",
            "--ros-args",
            "-p",
            "mode:=realtime",
            "-p",
            "frequencies:=[2.0]",
            "-p",
            f"dwell:={dwell}",
            "-p",
            "eval_window:=1.0",
            "-p",
            "wait_for_controller:=60.0",
        ],
        env=env,
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node("soak_observer", context=ctx)
    con = load_contract()
    window: dict[str, list[dict]] = {"plant": [], "controller": []}

    def on_diag(msg):
        for st in msg.status:
            key = st.name.split(":")[0]
            if key in window:
                vals = {}
                for kv in st.values:
                    try:
                        vals[kv.key] = float(kv.value)
                    except ValueError:
                        vals[kv.key] = kv.value
                vals["_level"] = (
                    int.from_bytes(st.level, "little")
                    if isinstance(st.level, bytes)
                    else int(st.level)
                )
                window[key].append(vals)

    t = con["diagnostics"]
    node.create_subscription(
        endpoints.msg_class(t.type), t.name, on_diag, endpoints.qos_profile(t.qos)
    )
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    rows = []
    header = (
        "min  plant_Hz  rt_factor  jit99_ms  cmd_Hz  smp_Hz  plat_p50  plat_p99  plat_max  "
        "clat_p50  clat_p99  missed  timeouts  dropped  rss_plant  rss_ctrl  cpu_plant  cpu_ctrl"
    )
    print(header, flush=True)
    t_start = time.monotonic()
    next_report = t_start + a.interval
    end = t_start + a.minutes * 60.0
    prev_cpu = (cpu_s(plant.pid), cpu_s(ctrl.pid), time.monotonic())
    last = {"plant": {}, "controller": {}}
    stopped = []
    signal.signal(signal.SIGINT, lambda *_: stopped.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stopped.append(1))
    ok = True
    try:
        while time.monotonic() < end and not stopped:
            ex.spin_once(timeout_sec=0.1)
            if plant.poll() is not None or ctrl.poll() is not None:
                print(f"a node exited early: plant {plant.poll()}, controller {ctrl.poll()}")
                ok = False
                break
            if time.monotonic() >= next_report:
                next_report += a.interval
                p, c = window["plant"], window["controller"]
                window["plant"], window["controller"] = [], []
                if p:
                    last["plant"] = p[-1]
                if c:
                    last["controller"] = c[-1]

                def med(lst, k):
                    v = sorted(
                        x[k] for x in lst if isinstance(x.get(k), float) and math.isfinite(x[k])
                    )
                    return v[len(v) // 2] if v else math.nan

                def mx(lst, k):
                    v = [x[k] for x in lst if isinstance(x.get(k), float) and math.isfinite(x[k])]
                    return max(v) if v else math.nan

                now_cpu = (cpu_s(plant.pid), cpu_s(ctrl.pid), time.monotonic())
                span = now_cpu[2] - prev_cpu[2]
                r = {
                    "minute": round((time.monotonic() - t_start) / 60.0, 1),
                    "plant_hz": med(p, "step_rate_hz"),
                    "rt": med(p, "realtime_factor"),
                    "jit99": mx(p, "period_jitter_p99_ms"),
                    "cmd_hz": med(c, "command_rate_hz"),
                    "smp_hz": med(c, "sample_rate_hz"),
                    "plat50": med(p, "command_latency_p50_ms"),
                    "plat99": med(p, "command_latency_p99_ms"),
                    "platmax": mx(p, "command_latency_max_ms"),
                    "clat50": med(c, "stamp_to_command_latency_p50_ms"),
                    "clat99": med(c, "stamp_to_command_latency_p99_ms"),
                    "missed": last["plant"].get("missed_periods", math.nan),
                    "timeouts": last["plant"].get("command_timeouts", math.nan),
                    "dropped": last["controller"].get("dropped_samples", math.nan),
                    "rss_p": rss_mb(plant.pid),
                    "rss_c": rss_mb(ctrl.pid),
                    "cpu_p": 100 * (now_cpu[0] - prev_cpu[0]) / span,
                    "cpu_c": 100 * (now_cpu[1] - prev_cpu[1]) / span,
                }
                prev_cpu = now_cpu
                rows.append(r)
                print(_row_line(r), flush=True)
    finally:
        for proc in (plant, ctrl):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in (plant, ctrl):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    verdict = []
    steady = rows[1:]  # minute 1 includes start-up (imports, JIT, discovery)
    for prev, r in zip(rows, rows[1:]):
        r["dropped_rate"] = r["dropped"] - prev["dropped"]
    if len(steady) >= 3:
        import numpy as np

        def trend(key):  # median of the 2nd half - median of the 1st
            y = np.array([r[key] for r in steady], dtype=float)  # (robust to a load spike)
            h = len(y) // 2
            a, b = y[:h][np.isfinite(y[:h])], y[h:][np.isfinite(y[h:])]
            return float(np.median(b) - np.median(a)) if a.size and b.size else math.nan

        g_p = steady[-1]["rss_p"] - steady[0]["rss_p"]
        g_c = steady[-1]["rss_c"] - steady[0]["rss_c"]
        d_rate, d_lat = trend("plant_hz"), trend("clat99")
        verdict = [
            f"RSS growth (minute {steady[0]['minute']} -> {steady[-1]['minute']}): plant "
            f"{g_p:+.1f} MB, controller {g_c:+.1f} MB",
            f"drift (median of the 2nd half of the minutes minus the 1st): plant rate "
            f"{d_rate:+.1f} Hz, controller stamp-to-command p99 {d_lat:+.2f} ms, plant "
            f"round-trip p99 {trend('plat99'):+.2f} ms, controller dropped samples/min "
            f"{trend('dropped_rate'):+.0f}",
        ]
        ok = ok and abs(g_p) < 5.0 and abs(g_c) < 5.0 and not abs(d_rate) > 20.0
    verdict.append(
        "PASS: no drift, no growth (RSS within 5 MB, rate trend within 20 Hz)"
        if ok
        else "FAIL (see above)"
    )
    for line in verdict:
        print(line, flush=True)
    if a.out:
        cols = [
            "minute",
            "plant_hz",
            "rt",
            "jit99",
            "cmd_hz",
            "smp_hz",
            "plat50",
            "plat99",
            "platmax",
            "clat50",
            "clat99",
            "missed",
            "timeouts",
            "dropped",
            "rss_p",
            "rss_c",
            "cpu_p",
            "cpu_c",
        ]
        with open(a.out, "w") as f:
            f.write("| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n")
            for r in rows:
                f.write(
                    "| "
                    + " | ".join(
                        f"{r[k]:.3g}" if isinstance(r[k], float) else str(r[k]) for k in cols
                    )
                    + " |\n"
                )
            f.write("\n" + "\n".join(verdict) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
