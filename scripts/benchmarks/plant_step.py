#!/usr/bin/env python3
"""Benchmark: the plant node's own Python per plant step, in process (no DDS readers).

    scripts/benchmarks/plant_step.py [--steps 20000] [--repeat 3] [--realtime]

A real lockstep PlantNode (rclpy context, no controller: it waits for none) runs one bump
segment; its command callback is fed the command each control instant waits for (the stamp
of the sample just published, 0.3 A / 0.4 A), as the executor would hand it over, and its
acknowledgement callback the segment's acknowledgement. Each command runs two steps: the
scheduler, hold the currents, RK4, sample, the /clock and five sensor messages encoded and
published (real publishers, no reader), the statistics. --realtime: a real-time PlantNode
instead, its 1 kHz timer's callback called once per period on a node clock set by hand (one
period further each call) and a command fed every second period, as the controller sends
them: the per-period work of the real-time graph (no /clock). Figure: microseconds per step,
best of --repeat (and the median). The companion of controller_step.py for the other node;
run it from two trees (each tree's own copy) to compare them.
"""

import argparse
import sys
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


class _Clock:
    """What the real-time plant reads its node clock through (rcl's time point): set by hand."""
    nanoseconds = 0


def run_realtime(node, steps: int) -> float:
    """us per period of one real-time segment of `steps` periods, a command every second."""
    from mr_halfcar_ros.nodes.codec import codec
    from mr_halfcar_ros.nodes.plant_node import make_program
    from mr_halfcar_ros.nodes.scheduler import State
    cmd, ack = codec("current_cmd"), codec("segment_ack")
    clock = _Clock()
    node._clock_now = lambda: clock
    node.begin(make_program([2.0], "in", steps * node.dt + 1.0, 1.0, 0.3))
    s = node.sched
    clock.nanoseconds = 10**9
    node._rt_tick()                        # discovery over: the segment is announced
    node._on_ack(ack.encode(s.announced_ns, [float(s.index)]))
    clock.nanoseconds = s.seg_start_ns
    node._rt_tick()                        # its first period
    if s.state is not State.RUN:
        raise SystemExit(f"plant_step: the real-time segment did not start ({s.state})")
    k0 = s.k_global
    t = time.perf_counter_ns()
    for i in range(steps):
        clock.nanoseconds += 1_000_000
        if i % 2 == 0:
            node._on_cmd(cmd.encode(clock.nanoseconds, [0.3, 0.4]))
        node._rt_tick()
    elapsed = time.perf_counter_ns() - t
    n = s.k_global - k0
    node.stop()
    if n != steps:
        raise SystemExit(f"plant_step: {n} periods for {steps} ticks")
    return elapsed / 1e3 / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--realtime", action="store_true",
                    help="a real-time plant, its timer driven by hand (see above)")
    args = ap.parse_args()
    if args.steps < 10 or args.repeat < 1:
        print("plant_step: --steps >= 10, --repeat >= 1", file=sys.stderr)
        return 2
    with benchlib.ros_in_process("plant_step") as ctx:
        from rclpy.parameter import Parameter

        from mr_halfcar_ros.nodes.plant_node import PlantNode
        mode = "realtime" if args.realtime else "lockstep"
        node = PlantNode(context=ctx, parameter_overrides=[
            Parameter("mode", value=mode), Parameter("wait_for_controller", value=0.0),
            Parameter("command_timeout", value=600.0)])
        try:
            run = run_realtime if args.realtime else run_once
            run(node, min(args.steps, 2000))               # warm up
            times = [run(node, args.steps) for _ in range(args.repeat)]
            print(f"plant node per step ({mode}): {min(times):7.2f} us (best; median "
                  f"{benchlib.median(times):.2f}; {args.steps} steps x {args.repeat})")
        finally:
            node.destroy_node()
    return 0


if __name__ == "__main__":
    sys.exit(main())
