#!/usr/bin/env python3
"""Benchmark: `mr-halfcar-controller` start-up, process start to the first command published.

    scripts/benchmarks/startup.py [--repeat 5] [--algorithm mixed_fxlms]

A real-time plant (`mr-halfcar-plant -p mode:=realtime`, one long segment) runs first; then,
--repeat times, `mr-halfcar-controller` is started and an observer node here records the wall
time from just before the controller's Popen to the arrival of the first command it publishes (the
command's delivery, well under 1 ms, is included). Between runs the controller is stopped with
SIGINT and the observer waits until its publisher is gone. Also printed: when the node was up
(the wall-clock stamp of its first log line, printed once parameters, gains and kernels are
ready; the rest until the first command is DDS discovery and the first sample), and the
controller's import time (time to `import mr_halfcar_ros.nodes.controller_node`).
"""

import argparse
import re
import subprocess
import sys
import time

import benchlib

benchlib.reexec_in_venv(__file__)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=5)
    ap.add_argument('--algorithm', default='mixed_fxlms')
    args = ap.parse_args()
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from mr_halfcar_ros.contract import load_contract
    from mr_halfcar_ros.nodes import endpoints

    domain = benchlib.private_domain() + 3
    env = benchlib.ros_env(domain)
    benchlib.set_ros_env(domain)
    print(
        f'# bench_startup: {args.repeat} controller starts ({args.algorithm}); '
        f'{benchlib.machine()}',
        flush=True,
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    con = load_contract()
    node = Node('bench_startup_observer', context=ctx)
    first = []
    t = con['current_cmd']
    node.create_subscription(
        endpoints.msg_class(t.type),
        t.name,
        lambda d: first.append(time.perf_counter()) if not first else None,
        endpoints.qos_profile(t.qos),
        raw=True,
    )
    seen = []
    t = con['damper_stroke']
    node.create_subscription(
        endpoints.msg_class(t.type),
        t.name,
        lambda d: seen.append(1) if not seen else None,
        endpoints.qos_profile(t.qos),
        raw=True,
    )
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    plant = subprocess.Popen(
        benchlib.console('mr-halfcar-plant', 'mr_halfcar_ros.nodes.plant_node')
        + [
            '--ros-args',
            '-p',
            'mode:=realtime',
            '-p',
            'frequencies:=[2.0]',
            '-p',
            'dwell:=3600.0',
            '-p',
            'eval_window:=1.0',
            '-p',
            'wait_for_controller:=0.0',
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    times, up = [], []
    try:
        end = time.monotonic() + 60
        while not seen and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        if not seen:
            sys.exit('the plant did not start publishing')
        for i in range(args.repeat):
            first.clear()
            t0, wall0 = time.perf_counter(), time.time()
            ctrl = subprocess.Popen(
                benchlib.console('mr-halfcar-controller', 'mr_halfcar_ros.nodes.controller_node')
                + ['--ros-args', '-p', f'algorithm:={args.algorithm}'],
                env=dict(env, RCUTILS_CONSOLE_OUTPUT_FORMAT='[{time}] [{name}]: {message}'),
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
            end = time.monotonic() + 60
            while not first and time.monotonic() < end and ctrl.poll() is None:
                ex.spin_once(timeout_sec=0.01)
            dt = first[0] - t0 if first else float('nan')
            times.append(dt)
            ctrl.send_signal(2)
            try:
                log = ctrl.communicate(timeout=20)[0]
            except subprocess.TimeoutExpired:
                ctrl.kill()
                log = ctrl.communicate()[0]
            m = re.search(r'^\[(\d+\.\d+)\] \[controller\]', log, re.M)
            up.append(float(m.group(1)) - wall0 if m else float('nan'))
            print(
                f'start {i + 1}: node up after {up[-1]:.3f} s, first command after {dt:.3f} s',
                flush=True,
            )
            end = time.monotonic() + 10
            while node.count_publishers(con['current_cmd'].name) and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            end = time.monotonic() + 0.5  # drain commands still in flight
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
    finally:
        plant.send_signal(2)
        try:
            plant.wait(timeout=20)
        except subprocess.TimeoutExpired:
            plant.kill()
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    imp = []
    for _ in range(3):
        out = subprocess.run(
            [
                sys.executable,
                '-c',
                'import time; t = time.perf_counter(); '
                'import mr_halfcar_ros.nodes.controller_node; '
                'print(time.perf_counter() - t)',
            ],
            env=env,
            capture_output=True,
            text=True,
        )
        imp.append(float(out.stdout.strip() or 'nan'))
    print(f'# median over {len(times)} starts; {benchlib.machine()}')
    print(
        f'controller start -> first command [s]   {benchlib.median(times):6.3f}   '
        f'(max {max(times):.3f})'
        f'   target <= 2'
    )
    print(
        f'  of which node up (first log line) [s]  {benchlib.median(up):6.3f}   '
        f'(max {max(up):.3f})'
    )
    print(f'  of which importing controller_node [s] {benchlib.median(imp):6.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
