#!/usr/bin/env python3
"""Benchmark: the recorder node's own Python per plant step, in process (no DDS delivery).

    scripts/benchmarks/recorder_step.py [--steps 20000] [--repeat 3]

A real RecorderNode (rclpy context, every contract topic it records by default, an MCAP bag in
a temporary directory) is fed what a lockstep step delivers, by calling its subscriptions'
callbacks directly as the executor would: the five sensor messages, the sensor_sync, the truth,
and a command every control_every-th step, serialized by the package's codecs. Per message
that is the stamp read, the bag write (nodes/bagwriter.py on the mcap library's writer), the
count and the progress bookkeeping (nodes/recorder_progress.py) that paces a lockstep plant.
Figures: microseconds per step, best of --repeat (and the median), each repeat a fresh node and
bag; and, apart, the same messages handed straight to an mcap Writer (`add_message`, CRCs on,
1 MiB chunks, into a sink that counts bytes): the library's share of the step. The companion of
plant_step.py and controller_step.py for the third node of a recorded lockstep graph; run it
from two trees (each tree's own copy) to compare them.
"""

import argparse
import os
import sys
import tempfile
import time

import benchlib

benchlib.reexec_in_venv(__file__)


def step_messages(node, steps: int, control_every: int):
    """Per step: [(callback, serialized message), ...] as a lockstep step delivers them."""
    from mr_halfcar_ros.contract import SENSOR_TOPICS
    from mr_halfcar_ros.nodes.codec import clock_cdr, codec
    from mr_halfcar_ros.nodes.stream_output import sync_ones

    cbs = {k: s.callback for k, s in node.subs.items()}
    enc = {k: codec(k) for k in (*SENSOR_TOPICS, "truth", "current_cmd")}
    t0, dt = 1_000_000_000, 1_000_000
    out = []
    for k in range(steps):
        stamp = t0 + k * dt
        msgs = [(cbs["clock"], clock_cdr(stamp))] if "clock" in cbs else []
        msgs += [(cbs[key], enc[key].encode(stamp, [0.1 * (j + 1) for j in range(enc[key].n)]))
                 for key in SENSOR_TOPICS]
        msgs.append((cbs["sensor_sync"], sync_ones(stamp)))
        msgs.append((cbs["truth"], enc["truth"].encode(stamp, [0.01 * j for j in range(24)])))
        if k % control_every == 0:
            msgs.append((cbs["current_cmd"], enc["current_cmd"].encode(stamp, [0.3, 0.4])))
        out.append(msgs)
    return out


def run_once(ctx, steps: int, control_every: int, bag: str) -> tuple[float, list]:
    from rclpy.parameter import Parameter

    from mr_halfcar_ros.nodes.recorder_node import RecorderNode
    node = RecorderNode(context=ctx, parameter_overrides=[Parameter("bag", value=bag)],
                        node_name=f"recorder_step_{os.path.basename(bag)}")
    try:
        msgs = step_messages(node, steps, control_every)
        t = time.perf_counter_ns()
        for sample in msgs:
            for cb, data in sample:
                cb(data)
        elapsed = (time.perf_counter_ns() - t) * 1e-3 / steps
        node.writer.close()
        node.closed = True
        return elapsed, msgs
    finally:
        node.destroy_node()


class _Sink:
    """A write-only stream that only counts bytes (the mcap writer's output)."""

    def __init__(self) -> None:
        self.pos = 0

    def write(self, data) -> int:
        self.pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        return None


def library_only(msgs) -> float:
    """The same messages into an mcap Writer alone: us per step."""
    from mcap.writer import CompressionType, Writer

    from mr_halfcar_ros.nodes.bagwriter import CHUNK_SIZE
    from mr_halfcar_ros.nodes.codec import stamp_from_cdr
    w = Writer(_Sink(), chunk_size=CHUNK_SIZE, compression=CompressionType.NONE,
               enable_crcs=True)
    w.start(profile="ros2", library="recorder_step")
    sid = w.register_schema("x", "ros2msg", b"")
    channels: dict = {}
    for sample in msgs:
        for cb, _ in sample:
            if cb not in channels:
                channels[cb] = w.register_channel(f"/t{len(channels)}", "cdr", sid)
    rows = [[(channels[cb], stamp_from_cdr(d), d) for cb, d in sample] for sample in msgs]
    add = w.add_message
    t = time.perf_counter_ns()
    for sample in rows:
        for ch, stamp, d in sample:
            add(ch, stamp, d, stamp)
    w.finish()
    return (time.perf_counter_ns() - t) * 1e-3 / len(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if args.steps < 10 or args.repeat < 1:
        print("recorder_step: --steps >= 10, --repeat >= 1", file=sys.stderr)
        return 2
    with benchlib.ros_in_process("recorder_step") as ctx:
        from mr_halfcar_ros.params import load_model_params
        ce = load_model_params().timing.control_every
        with tempfile.TemporaryDirectory() as tmp:
            run_once(ctx, min(args.steps, 2000), ce, os.path.join(tmp, "warm"))
            runs = [run_once(ctx, args.steps, ce, os.path.join(tmp, f"run{i}"))
                    for i in range(args.repeat)]
        times, msgs = [t for t, _ in runs], runs[-1][1]
        lib = [library_only(msgs) for _ in range(args.repeat)]
        per_step = sum(len(s) for s in msgs) / len(msgs)
        print(f"recorder node per step:          {min(times):7.2f} us (best; median "
              f"{benchlib.median(times):.2f}; {args.steps} steps x {args.repeat}, "
              f"{per_step:.1f} messages a step)")
        print(f"  of which the mcap writer alone: {min(lib):7.2f} us (best; median "
              f"{benchlib.median(lib):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
