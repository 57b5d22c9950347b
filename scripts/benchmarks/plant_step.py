#!/usr/bin/env python3
"""Benchmark: the plant node's own Python per plant step, in process (no DDS readers).

    scripts/benchmarks/plant_step.py [--steps 20000] [--repeat 3]

A real lockstep PlantNode (rclpy context, no controller: it waits for none) runs one bump
segment; its command callback is fed the command each control instant waits for (the stamp
of the sample just published, 0.3 A / 0.4 A), as the executor would hand it over, and its
acknowledgement callback the segment's acknowledgement. Each command runs two steps: the
scheduler, hold the currents, RK4, sample, the /clock and five sensor messages encoded and
published (real publishers, no reader), the statistics. Figure: microseconds per step, best
of --repeat (and the median). The companion of controller_step.py for the other node; run it
from two trees (each tree's own copy) to compare them.
"""

import argparse
import os
import sys
import tempfile
import time

import benchlib

benchlib.reexec_in_venv(__file__)


def run_once(node, steps: int) -> float:
    """us per step of one segment of `steps` steps driven by its commands."""
    from mr_halfcar_ros.nodes.codec import codec
    from mr_halfcar_ros.nodes.plant_node import make_program
    from mr_halfcar_ros.nodes.scheduler import State
    cmd, ack = codec("current_cmd"), codec("segment_ack")
    node.begin(make_program([2.0], "in", steps * node.dt + 1.0, 1.0, 0.3))
    node._on_kick()                       # the kick the executor's timer would run
    s = node.sched
    if s.state is not State.WAIT_ACK:
        raise SystemExit(f"plant_step: the segment did not wait for its acknowledgement "
                         f"({s.state})")
    node._on_ack(ack.encode(s.seg_start_ns, [float(s.index)]))
    k0 = s.k_global
    t = time.perf_counter_ns()
    while s.k_global - k0 < steps:
        node._on_cmd(cmd.encode(s.wait_stamp, [0.3, 0.4]))
    elapsed = time.perf_counter_ns() - t
    n = s.k_global - k0
    node.stop()
    if node.n_timeouts:
        raise SystemExit(f"plant_step: {node.n_timeouts} command timeouts")
    return elapsed / 1e3 / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if args.steps < 10 or args.repeat < 1:
        print("plant_step: --steps >= 10, --repeat >= 1", file=sys.stderr)
        return 2
    benchlib.set_ros_env(benchlib.private_domain())
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="plant_step_log_"))
    import rclpy
    from rclpy.parameter import Parameter

    import mr_halfcar_ros
    from mr_halfcar_ros.nodes.plant_node import PlantNode
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--log-level", "warn"])
    node = None
    try:
        print(benchlib.machine())
        print(f"package: {os.path.dirname(mr_halfcar_ros.__file__)}")
        node = PlantNode(context=ctx, parameter_overrides=[
            Parameter("mode", value="lockstep"), Parameter("wait_for_controller", value=0.0),
            Parameter("command_timeout", value=600.0)])
        run_once(node, min(args.steps, 2000))          # warm up
        times = [run_once(node, args.steps) for _ in range(args.repeat)]
        print(f"plant node per step: {min(times):7.2f} us (best; median "
              f"{benchlib.median(times):.2f}; {args.steps} steps x {args.repeat})")
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
