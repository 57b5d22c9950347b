#!/usr/bin/env python3
"""Benchmark: what one rclpy publish costs the publishing process, to a reader in another
process (the real-time graph's case) and to a reader in the same process (lockstep's).

    scripts/benchmarks/publish_cost.py [--count 3000] [--gap-ms 0.2]

A serialized sensor_msgs/Imu (the sensor topics' type) is published `--count` times per case,
`--gap-ms` apart (a plant period holds five such writes); the figure is the publishing thread's
CPU time per call (CLOCK_THREAD_CPUTIME_ID around `publish`, median of the per-call times), for
best-effort and reliable QoS. No model, no project code in the timed path: this is the floor
under every node's per-message cost, which the bare-bones nodes of lockstep.py and realtime.py
pay as well. Prints figures, asserts nothing.
"""

import argparse
import os
import subprocess
import sys
import time

import benchlib

benchlib.reexec_in_venv(__file__)

TOPICS = {'best_effort': '/bench/be', 'reliable': '/bench/rel'}


def _qos(reliability):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    best = reliability == 'best_effort'
    rel = ReliabilityPolicy.BEST_EFFORT if best else ReliabilityPolicy.RELIABLE
    return QoSProfile(reliability=rel, history=HistoryPolicy.KEEP_LAST, depth=5)


def _subscribe(node, counts):
    from sensor_msgs.msg import Imu

    for key, topic in TOPICS.items():
        counts[key] = 0
        node.create_subscription(
            Imu, topic, lambda d, key=key: counts.__setitem__(key, counts[key] + 1), _qos(key),
            raw=True)


def reader_main(seconds):
    import rclpy
    import rclpy.executors
    from rclpy.experimental import EventsExecutor

    rclpy.init()
    node = rclpy.create_node('publish_cost_reader')
    counts = {}
    _subscribe(node, counts)
    ex = EventsExecutor()
    ex.add_node(node)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass                                  # terminated by the writer's side: done
    return 0


def writer_main(args, in_process):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    rclpy.init()
    node = rclpy.create_node('publish_cost_writer')
    counts = {}
    if in_process:
        _subscribe(node, counts)
    pubs = {key: node.create_publisher(Imu, topic, _qos(key)) for key, topic in TOPICS.items()}
    ex = EventsExecutor()
    ex.add_node(node)
    end = time.monotonic() + 20
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > end:
            print('no reader matched', file=sys.stderr)
            return 1
        ex.spin_once(timeout_sec=0.05)
    data = serialize_message(Imu())
    gap = args.gap_ms * 1e-3
    out = {}
    for key, pub in pubs.items():
        per_call = []
        for _ in range(args.count):
            t0 = time.thread_time_ns()
            pub.publish(data)
            per_call.append(time.thread_time_ns() - t0)
            if in_process:
                ex.spin_once(timeout_sec=0)       # deliver, as the one-process graph does
            else:
                time.sleep(gap)
        out[key] = benchlib.median(per_call) / 1e3
    where = 'same process' if in_process else 'another process'
    for key, us in out.items():
        print(f'reader in {where:15s} {key:11s}  {us:6.1f} us CPU per publish (median)')
    node.destroy_node()
    rclpy.shutdown()
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--count', type=int, default=3000)
    ap.add_argument('--gap-ms', type=float, default=0.2)
    ap.add_argument('--role', choices=('reader',), help=argparse.SUPPRESS)
    ap.add_argument('--seconds', type=float, default=60.0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == 'reader':
        return reader_main(args.seconds)
    benchlib.set_ros_env(benchlib.private_domain())
    print(f'# bench_publish_cost: {benchlib.machine()}')
    reader = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--role', 'reader',
                               '--seconds', str(60 + args.count * args.gap_ms * 2e-3)],
                              stdout=subprocess.DEVNULL)
    try:
        rc = writer_main(args, in_process=False)
    finally:
        reader.terminate()
        reader.wait(timeout=20)
    return rc or writer_main(args, in_process=True)


if __name__ == '__main__':
    sys.exit(main())
