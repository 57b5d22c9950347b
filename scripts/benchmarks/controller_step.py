#!/usr/bin/env python3
"""Benchmark: the controller node's own Python per plant sample, in process (no DDS delivery).

    scripts/benchmarks/controller_step.py [--samples 20000] [--repeat 5] [--law skyhook]
                                          [--no-sim-time] [--ideal]

A real ControllerNode (rclpy context, lifecycle autostart, use_sim_time as in lockstep unless
--no-sim-time) is fed pre-serialized sensor messages (or the truth with --ideal) by calling its
input subscriptions' callbacks directly, as the executor would: decode, stamp gates, sample
synchronisation, estimator, law at every control instant, command publish (a real publisher with
no reader), diagnostics counters. Figures: microseconds per plant sample (1 sample = 5 sensor
messages; a command every control_every-th), best of --repeat, with the pieces timed alone
(decodes, ControllerRuntime.on_sample, command publish, a sim-time clock read) to show where
the rest goes. `--paced N`: then N samples fed one per wall millisecond, as in real time, and
the same N back to back, each sample's CPU time (time.thread_time_ns) taken alone in both: what
the same Python costs when caches and branch predictors have gone cold between samples (the
real-time node's case) against the hot loop of an in-process micro-benchmark.
`commands sha1`: the hash of every command message published in a separate run (the node's
command send wrapped, fail-safe ones included), to check that a change moved no number: compare it
between two trees (PYTHONPATH=<tree> scripts/benchmarks/controller_step.py).

The readings are synthetic but plausible (2 Hz body motion, 12 Hz wheel hop, strokes of a few
mm), so the estimator and the law do their ordinary work and the currents are not saturated.
"""

import argparse
import hashlib
import math
import sys
import time

import benchlib

benchlib.reexec_in_venv(__file__)


def readings(n: int, g: float):
    """(n, 7) plausible sensor readings (SensorReadings order) at 1 kHz."""
    import numpy as np
    t = np.arange(n) * 1e-3
    body = 0.8 * np.sin(2 * math.pi * 2.0 * t)
    wheel = 6.0 * np.sin(2 * math.pi * 12.0 * t + 0.3)
    m = np.empty((n, 7))
    m[:, 0] = g + body
    m[:, 1] = g - 0.7 * body
    m[:, 2] = 0.05 * np.cos(2 * math.pi * 2.0 * t)
    m[:, 3] = g + wheel
    m[:, 4] = g - 0.8 * wheel
    m[:, 5] = 0.004 * np.sin(2 * math.pi * 2.0 * t + 0.5)
    m[:, 6] = -0.003 * np.sin(2 * math.pi * 2.0 * t + 0.9)
    return m


def truths(n: int):
    import numpy as np

    from mr_halfcar_ros.signals import GroundTruth
    t = np.arange(n) * 1e-3
    m = np.zeros((n, len(GroundTruth.names())))
    for j in range(m.shape[1]):
        m[:, j] = 0.01 * (j + 1) * np.sin(2 * math.pi * (1.0 + 0.3 * j) * t)
    return m


_made = [0]


def make_node(ctx, args):
    from rclpy.parameter import Parameter

    from mr_halfcar_ros.nodes.controller_node import ControllerNode
    over = [Parameter("use_sim_time", value=not args.no_sim_time),
            Parameter("algorithm", value=args.law),
            Parameter("ideal_sensing", value=args.ideal)]
    _made[0] += 1                            # a name of its own (rosout registers each)
    return ControllerNode(context=ctx, parameter_overrides=over,
                          node_name=f"controller_step_{_made[0]}")


def messages(node, args):
    """Per sample: [(callback, serialized message), ...] in topic order."""
    from mr_halfcar_ros.contract import SENSOR_TOPICS
    from mr_halfcar_ros.nodes.codec import SensorCodec, codec
    t0 = 1_000_000_000
    dt = node.dt_ns
    if args.ideal:
        tc = codec("truth")
        cb = node.inputs[0].callback
        return [[(cb, tc.encode(t0 + k * dt, row))] for k, row in enumerate(truths(args.samples))]
    sc = SensorCodec()
    cbs = [s.callback for s in node.inputs]
    assert len(cbs) == len(SENSOR_TOPICS)
    out = []
    for k, row in enumerate(readings(args.samples, node.mp.vehicle.g)):
        enc = sc.encode(t0 + k * dt, row.tolist())
        out.append([(cb, enc[key]) for cb, key in zip(cbs, SENSOR_TOPICS)])
    return out


def run_once(ctx, args, record=None):
    """us per sample of one fresh node fed every sample once."""
    node = make_node(ctx, args)
    try:
        if record is not None and getattr(node, "send_cmd", None) is not None:
            send = node.send_cmd                   # the node's per-period send (bytes)

            def recording(msg):
                record.append(bytes(msg))
                send(msg)
            node.send_cmd = recording
        elif record is not None:                   # a tree from before send_cmd
            pub = node.pub_cmd
            real = type(pub).publish

            class Recording(type(pub)):
                def publish(self, msg):
                    record.append(bytes(msg))
                    real(self, msg)
            pub.__class__ = Recording
        msgs = messages(node, args)
        t = time.perf_counter_ns()
        for sample in msgs:
            for cb, data in sample:
                cb(data)
        elapsed = time.perf_counter_ns() - t
        if node.n_samples != args.samples:
            raise SystemExit(f"controller_step: {node.n_samples} of {args.samples} samples "
                             f"processed (dropped {node.n_dropped}, invalid "
                             f"{node.n_invalid_msgs})")
        return elapsed / 1e3 / args.samples, node.n_cmds
    finally:
        node.destroy_node()


def paced(ctx, args):
    """(us CPU per sample fed one per wall ms, us CPU per sample back to back): mean over
    args.paced samples each, one fresh node per way, the same timer around each sample."""
    out = []
    for pace in (True, False):
        node = make_node(ctx, args)
        try:
            msgs = messages(node, args)[:args.paced]
            cpu = 0
            next_t = time.monotonic() + 1e-3
            for sample in msgs:
                if pace:          # the next sample a wall ms on (no back-to-back catching up)
                    time.sleep(max(0.0, next_t - time.monotonic()))
                    next_t = max(next_t + 1e-3, time.monotonic())
                t = time.thread_time_ns()
                for cb, data in sample:
                    cb(data)
                cpu += time.thread_time_ns() - t
            if node.n_samples != len(msgs):
                raise SystemExit(f"controller_step: paced, {node.n_samples} of {len(msgs)} "
                                 f"samples processed")
            out.append(cpu / 1e3 / len(msgs))
        finally:
            node.destroy_node()
    return out[0], out[1]


def _per_call(fn, items) -> float:
    """us per item of fn(item) over every item, best of two passes (the first warms up)."""
    best = math.inf
    for _ in range(2):
        t = time.perf_counter_ns()
        for item in items:
            fn(item)
        best = min(best, (time.perf_counter_ns() - t) / 1e3 / len(items))
    return best


def pieces(ctx, args):
    """us per sample of the parts, each alone on the same data."""
    import numpy as np

    from mr_halfcar_ros.accel.backend import make_runtime
    from mr_halfcar_ros.contract import SENSOR_TOPICS
    from mr_halfcar_ros.nodes.codec import SensorCodec
    node = make_node(ctx, args)
    n = args.samples
    res = {}
    try:
        if not args.ideal:
            sc = SensorCodec()
            m = readings(n, node.mp.vehicle.g)
            encs = [sc.encode(1_000_000_000 + k * node.dt_ns, m[k].tolist()) for k in range(n)]
            codecs = [(sc.codecs[key].decode, key) for key in SENSOR_TOPICS]

            def decode_all(enc):
                for decode, key in codecs:
                    decode(enc[key])
            res["5 sensor decodes"] = _per_call(decode_all, encs)
            rows = [(k, m[k:k + 1].copy()) for k in range(n)]
            rt = make_runtime(node.cp, node.mp, 1, contain=True)
            res["ControllerRuntime.on_sample (1, 7) array"] = _per_call(
                lambda kr: rt.on_sample(*kr), rows)
            rt = make_runtime(node.cp, node.mp, 1, contain=True)
            if hasattr(rt, "on_values"):
                values = [(k, r[0].tolist()) for k, r in rows]
                res["ControllerRuntime.on_values (7 floats)"] = _per_call(
                    lambda kv: rt.on_values(*kv), values)
        send, cc = getattr(node, "send_cmd", None) or node.pub_cmd.publish, node.cmd_codec
        cur = np.array([0.3, 0.4])
        res["command encode + publish (per command)"] = _per_call(
            lambda k: send(cc.encode(k, cur)), range(n))
        clock = node.get_clock()
        res["clock.now().nanoseconds"] = _per_call(lambda _: clock.now().nanoseconds, range(n))
        if hasattr(node, "now_ns"):
            res["node.now_ns()"] = _per_call(lambda _: node.now_ns(), range(n))
    finally:
        node.destroy_node()
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--law", default="skyhook")
    ap.add_argument("--no-sim-time", action="store_true")
    ap.add_argument("--ideal", action="store_true", help="ideal_sensing: the truth topic")
    ap.add_argument("--paced", type=int, default=0, metavar="N",
                    help="then N samples at one per wall ms against N back to back (CPU each)")
    args = ap.parse_args()
    if args.samples < 10 or args.repeat < 1 or not 0 <= args.paced <= args.samples:
        print("controller_step: --samples >= 10, --repeat >= 1, 0 <= --paced <= --samples",
              file=sys.stderr)
        return 2
    with benchlib.ros_in_process("controller_step") as ctx:
        print(f"law {args.law}, {'ideal sensing' if args.ideal else 'sensor-based'}, "
              f"use_sim_time {not args.no_sim_time}, {args.samples} samples x {args.repeat}")
        record: list[bytes] = []
        _, n_cmds = run_once(ctx, args, record)
        if len(record) < n_cmds:                   # a send the wrapper did not see
            raise SystemExit(f"controller_step: {len(record)} of {n_cmds} commands recorded")
        print(f"commands sha1 {hashlib.sha1(b''.join(record)).hexdigest()} ({n_cmds} commands)")
        times = [run_once(ctx, args)[0] for _ in range(args.repeat)]
        print(f"node per sample: {min(times):7.2f} us (best; median "
              f"{benchlib.median(times):.2f})")
        for name, us in pieces(ctx, args).items():
            print(f"  {name:40s} {us:7.2f} us")
        if args.paced:
            cold, hot = paced(ctx, args)
            print(f"CPU per sample, one per wall ms: {cold:7.2f} us; back to back: {hot:7.2f} "
                  f"us ({cold / hot:.2f}x; {args.paced} samples each, one thread_time per sample)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
