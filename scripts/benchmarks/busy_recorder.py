#!/usr/bin/env python3
"""Benchmark: a lockstep graph in three processes on a busy machine, and what its bag holds.

    scripts/benchmarks/busy_recorder.py [--samples 4000] [--hogs 3] [--nice 19]
                                        [--sensor-qos reliable] [--lead 500] [--repeat 1]

The case a lockstep plant's `recorder_lead` is for (docs/ros_graph.md, QoS): the recorder
(`mr-halfcar-recorder`, at `nice -n --nice`), the controller (`mr-halfcar-controller`, sim
time) and the plant (`mr-halfcar-plant -p mode:=lockstep`) each in their own process, with
--hogs CPU-bound processes (`while True: pass`) started once the recorder and the controller
are on the graph and stopped when the plant's program is done. The program: two bump
segments (2 and 3 Hz in phase) of --samples / 2 samples each. `--lead 0` turns the plant's
pacing off: the recorder then keeps up or loses samples for good.

Printed per run: the plant's "program done" line (its rate, its waits for the recorder), the
recorder's closing line (messages written, "nothing lost" or what it lost per topic), and the
bag's own count of every per-sample topic against the samples the plant published.
Processes start on a private ROS_DOMAIN_ID; the packages are this tree's (PYTHONPATH), so the
script run from two trees compares them.
"""

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import benchlib

benchlib.reexec_in_venv(__file__)


def _wait_on_graph(env: dict, timeout: float) -> bool:
    """True once the recorder (its progress report, a truth reader) and the controller (its
    command publisher) are on the graph, seen from a probe node of this process."""
    import rclpy
    from rclpy.node import Node

    from mr_halfcar_ros.contract import load_contract
    con = load_contract()
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = Node('busy_recorder_probe', context=ctx)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if (node.count_publishers(con['recorder_progress'].name) >= 1
                    and node.count_subscribers(con['truth'].name) >= 1
                    and node.count_publishers(con['current_cmd'].name) >= 1):
                return True
            time.sleep(0.1)          # polling the graph cache; no message to wait on yet
        return False
    finally:
        rclpy.shutdown(context=ctx)


def _bag_counts(bag: str) -> dict:
    from mr_halfcar_ros.offline.bagio.bag import Bag
    with Bag(bag) as b:
        return {t: info.count for t, info in b.topics.items()}


def run_once(args, tmp: str, round_: int) -> int:
    from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
    env = benchlib.ros_env(benchlib.private_domain() + round_ % 3)
    env['ROS_LOG_DIR'] = os.path.join(tmp, f'log_{round_}')
    bag = os.path.join(tmp, f'bag_{round_}')
    half = args.samples // 2
    rec = subprocess.Popen(
        ['nice', '-n', str(args.nice)]
        + benchlib.console('mr-halfcar-recorder', 'mr_halfcar_ros.nodes.recorder_node')
        + ['--ros-args', '-p', f'bag:={bag}', '-p', f'sensor_qos:={args.sensor_qos}'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctrl = subprocess.Popen(
        benchlib.console('mr-halfcar-controller', 'mr_halfcar_ros.nodes.controller_node')
        + ['--ros-args', '-p', 'use_sim_time:=true'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    hogs = []
    try:
        if not _wait_on_graph(env, 120.0):
            print(f'run {round_}: the recorder or the controller never came up', file=sys.stderr)
            return 1
        hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                for _ in range(args.hogs)]
        plant = subprocess.run(
            benchlib.console('mr-halfcar-plant', 'mr_halfcar_ros.nodes.plant_node')
            + ['--ros-args', '-p', 'mode:=lockstep', '-p', 'frequencies:=[2.0, 3.0]',
               '-p', f'dwell:={half * 1e-3!r}', '-p', f'eval_window:={min(1.0, half * 5e-4)!r}',
               '-p', f'recorder_lead:={args.lead}'],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            timeout=args.samples * 0.5 + 120)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        ctrl.send_signal(signal.SIGINT)
        rec.send_signal(signal.SIGINT)
        rec_out = rec.communicate(timeout=120)[0]
        try:
            ctrl.wait(timeout=30)
        except subprocess.TimeoutExpired:
            ctrl.kill()
    done = re.search(r'program done: .*', plant.stdout)
    closed = re.search(r'bag closed: .*', rec_out)
    print(f'run {round_}: plant  {done.group(0) if done else "no program done line"}')
    print(f'run {round_}: recorder  {closed.group(0) if closed else "no closing line"}')
    if plant.returncode != 0 or rec.returncode != 0 or not closed:
        print(f'run {round_}: failed (plant rc {plant.returncode}, recorder rc '
              f'{rec.returncode})\n{plant.stdout[-1500:]}\n{rec_out[-1500:]}', file=sys.stderr)
        return 1
    con = load_contract()
    counts = _bag_counts(bag)
    per_sample = [con[k].name for k in (*SENSOR_TOPICS, 'sensor_sync', 'truth')]
    short = {t: counts.get(t, 0) for t in per_sample if counts.get(t, 0) != args.samples}
    print(f'run {round_}: bag  {sum(counts.values())} messages; per-sample topics: '
          + (f'all {len(per_sample)} hold {args.samples}' if not short else
             ', '.join(f'{t} {c} of {args.samples}' for t, c in short.items())))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--samples', type=int, default=4000, help='plant samples, two segments')
    ap.add_argument('--hogs', type=int, default=3, help='CPU-bound processes beside it (3)')
    ap.add_argument('--nice', type=int, default=19, help="the recorder's niceness (19)")
    ap.add_argument('--sensor-qos', default='reliable', choices=('reliable', 'best_effort'),
                    help="the recorder's sensor readers (reliable)")
    ap.add_argument('--lead', type=int, default=500,
                    help="the plant's recorder_lead, samples (500; 0 = no pacing)")
    ap.add_argument('--repeat', type=int, default=1)
    args = ap.parse_args()
    if args.samples < 200 or args.samples % 2 or args.hogs < 0 or args.repeat < 1:
        print('busy_recorder: --samples even and >= 200, --hogs >= 0, --repeat >= 1',
              file=sys.stderr)
        return 2
    print(f'# busy_recorder: {args.samples} samples, {args.hogs} CPU-bound process(es), '
          f'recorder nice {args.nice} sensor_qos {args.sensor_qos}, recorder_lead '
          f'{args.lead}; {benchlib.machine()}')
    rc = 0
    with tempfile.TemporaryDirectory(prefix='busy_recorder_') as tmp:
        for r in range(1, args.repeat + 1):
            rc |= run_once(args, tmp, r)
    return rc


if __name__ == '__main__':
    sys.exit(main())
