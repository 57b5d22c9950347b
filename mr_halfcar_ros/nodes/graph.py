"""`mr-halfcar-run`: plant, controller and recorder nodes in ONE process and ONE executor, running
a sweep through the real ROS graph (topics, QoS, parameter service), lockstep by default, and
exiting when the program is done.

This module runs the nodes: the executor, the progress, the results. The command line, its
checks and the plan (controllers x phases x frequencies, or x roads; one plant segment per
point) are nodes/run_plan.py. Between controller configurations the controller's parameters
are switched through its parameter interface (validated like `ros2 param set`). Results: a
transmissibility table per segment from the plant's own running sums (the same sums as the
batch engine), printed and, with --out, written as transmissibility.csv / indices.csv (same
format as mr-halfcar-sweep); with --bag, everything on the contract topics goes into a bag, plus
the plan in its metadata (custom data `mr_halfcar.plan`).

Executor: rclpy's EventsExecutor (measured here ~5x the step rate of SingleThreadedExecutor for
this graph; MultiThreadedExecutor is not offered). Lockstep runs by callback chaining: the command
callback advances the plant and publishes the next samples; the loop here only calls spin_once.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from mr_halfcar_ros.nodes.run_plan import build_parser, make_plan
from mr_halfcar_ros.offline.cli import ResultError, UsageError, run_command
from mr_halfcar_ros.params import ControllerParams

__all__ = ["build_parser", "main", "run"]     # a run in-process: run(build_parser().parse_args())


class _Progress:
    def __init__(self, total: int, quiet: bool) -> None:
        self.total, self.quiet = total, quiet
        self.bar = None
        self.last_line = time.monotonic()
        self.done = 0
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="step", unit_scale=True, desc="lockstep",
                            leave=False)

    def update(self, done: int) -> None:
        if self.bar is not None:
            self.bar.update(done - self.done)
        elif not self.quiet and time.monotonic() - self.last_line > 10.0:
            self.last_line = time.monotonic()
            print(f"mr-halfcar-run: {done}/{self.total} steps ({100.0 * done / self.total:.0f} %)",
                  file=sys.stderr, flush=True)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args: argparse.Namespace) -> dict:
    """Build the graph, run the plan, return the results (raises UsageError on bad input)."""
    import rclpy
    from rclpy.parameter import Parameter

    from mr_halfcar_ros.nodes import road_params
    from mr_halfcar_ros.nodes.controller_node import ControllerNode
    from mr_halfcar_ros.nodes.plant_node import PlantNode, Segment
    from mr_halfcar_ros.nodes.recorder_node import RecorderError, RecorderNode

    rp = make_plan(args)                 # options checked, plan built (nodes/run_plan.py)
    configs, plan, phases, freqs, roads = rp.configs, rp.plan, rp.phases, rp.freqs, rp.roads
    mp, model_file, ros_args, road_overrides = rp.mp, rp.model_file, rp.ros_args, rp.road_overrides

    lockstep = args.mode == "lockstep"
    from rclpy.signals import SignalHandlerOptions

    from mr_halfcar_ros.nodes.process import install_stop_handlers
    ctx = rclpy.Context()
    rclpy.init(args=["mr-halfcar-run", *ros_args], context=ctx,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = install_stop_handlers()           # Ctrl-C: stop the run, close the bag cleanly
    nodes = []
    recorder = None
    try:
        plant = PlantNode(context=ctx, parameter_overrides=[
            Parameter("mode", value=args.mode), Parameter("wait_for_controller", value=5.0),
            Parameter("command_timeout", value=float(args.command_timeout)),
            Parameter("model_file", value=model_file),
            *(Parameter(k, value=v) for k, v in road_overrides.items())])
        nodes.append(plant)

        law_defaults: dict = {}         # the laws' own parameters a configuration leaves alone

        def ctrl_params(cp: ControllerParams, first: bool) -> list:
            vals = {k: v for k, v in (law_defaults | cp.flat()).items()
                    if first or k != "ideal_sensing"}
            return [Parameter(k, value=v) for k, v in vals.items()]

        controller = ControllerNode(context=ctx, parameter_overrides=[
            Parameter("use_sim_time", value=lockstep), Parameter("model_file", value=model_file),
            Parameter("autostart", value=not args.hold_inactive),
            *ctrl_params(configs[0].cp, True)])
        nodes.append(controller)
        if args.hold_inactive:
            controller.trigger_configure()
        law_defaults.update(controller.law_defaults)
        if args.bag:
            try:
                recorder = RecorderNode(context=ctx, parameter_overrides=[
                    Parameter("bag", value=str(args.bag)),
                    Parameter("storage", value=args.storage),
                    Parameter("sensor_qos", value="reliable" if lockstep else "best_effort"),
                    Parameter("topics", value=[t.strip() for t in args.record_topics.split(",")
                                               if t.strip()] or [""])])
            except RecorderError as exc:
                raise UsageError(str(exc)) from None
            nodes.append(recorder)
            recorder.set_custom_data("mr_halfcar.plan", yaml.safe_dump([
                {"index": s.index, "controller": c.name, "phase": s.phase,
                 "frequency_hz": s.frequency_hz, "dwell_s": s.dwell, "eval_s": s.eval_window,
                 **road_params.plan_entry(s.road)} for c, s in plan], sort_keys=False))
            recorder.set_custom_data("mr_halfcar.controllers", yaml.safe_dump(
                {c.name: law_defaults | c.cp.flat() for c in configs}, sort_keys=True))
        current = {"cfg": configs[0]}

        def on_segment_start(seg: Segment) -> None:
            cfg = plan[seg.index][0]
            if cfg is not current["cfg"]:
                results = controller.set_parameters(ctrl_params(cfg.cp, False))
                bad = [r.reason for r in results if not r.successful]
                if bad:
                    raise RuntimeError(f"controller rejected configuration {cfg.name}: {bad}")
                current["cfg"] = cfg
                plant.get_logger().info(f"controller configuration -> {cfg.name}")

        plant.on_segment_start = on_segment_start
        if args.executor == "events":
            from rclpy.experimental import EventsExecutor
            ex = EventsExecutor(context=ctx)
        else:
            from rclpy.executors import SingleThreadedExecutor
            ex = SingleThreadedExecutor(context=ctx)
        for n in nodes:
            ex.add_node(n)
        progress = _Progress(sum(int(round(s.dwell / mp.timing.dt)) for _, s in plan), args.quiet)
        if not args.quiet:
            print(f"mr-halfcar-run: {args.mode}, {len(configs)} controller configuration(s) "
                  f"({', '.join(c.name for c in configs)}) x " + (
                      f"{len(roads)} road(s) ({args.road})" if roads else
                      f"{len(phases)} phase(s) x {len(freqs)} frequencies") +
                  f" = {len(plan)} segments of {plan[0][1].dwell:g} s"
                  + (f", bag {args.bag}" if args.bag else ""), file=sys.stderr, flush=True)
        gc.freeze()       # the long-lived set-up out of the collector's scans (process.run_node)
        t0 = time.perf_counter()
        from rclpy.task import Future
        plant.done_future = Future()
        plant.begin([s for _, s in plan])
        def on_tick() -> None:
            # EventsExecutor's spin_until_future_complete does not return on its timeout while
            # callbacks keep coming: progress and Ctrl-C are served from a wall-clock timer
            progress.update(plant.k_global)
            if stop and not plant.done_future.done():
                plant.done_future.set_result(False)

        plant.create_timer(0.25, on_tick, clock=plant.wall)
        # another graph on this domain publishing our topics: its messages would mix into
        # this run's (nodes/domain.py); looked for once a second, reported in the summary
        from mr_halfcar_ros.nodes.domain import ForeignPublishers
        foreign = ForeignPublishers(nodes)
        plant.create_timer(1.0, foreign.check, clock=plant.wall)
        foreign.check()
        while ctx.ok() and not plant.done and not stop:
            # the C++ loop of spin_until_future_complete, not one Python call per event
            ex.spin_until_future_complete(plant.done_future, timeout_sec=1.0)
        if stop:
            plant.stop()
            print(f"mr-halfcar-run: interrupted after {plant.k_global} steps; closing",
                  file=sys.stderr)
        wall = time.perf_counter() - t0
        progress.update(plant.k_global)
        progress.close()
        # drain: everything published has reached the recorder
        if recorder is not None:
            deadline = time.monotonic() + 10.0
            while ctx.ok() and time.monotonic() < deadline and not (
                    recorder.counts.get("truth", math.inf) >= plant.published["truth"]
                    and recorder.counts.get("current_cmd", math.inf) >= controller.n_cmds):
                ex.spin_once(timeout_sec=0.01)
        controller.publish_diagnostics()
        end = time.monotonic() + 0.1
        while ctx.ok() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        steps = plant.k_global
        foreign.check()
        summary = {"foreign_publishers": foreign.summary(),
                   "mode": args.mode, "executor": args.executor, "steps": steps,
                   "interrupted": bool(stop),
                   "wall_s": wall, "steps_per_s": steps / wall if wall > 0 else math.nan,
                   "realtime_factor": steps * mp.timing.dt / wall if wall > 0 else math.nan,
                   "command_timeouts": plant.n_timeouts, "clipped_commands": plant.clipped_total,
                   "dropped_samples": controller.n_dropped,
                   "controller_state": controller.lifecycle.state,
                   "bag": str(args.bag) if args.bag else None,
                   "recorded": dict(recorder.counts) if recorder is not None else None}
        segs = []
        for res in plant.results:
            cfg = plan[res["index"]][0]
            segs.append({"controller": cfg.name, "algorithm": cfg.cp.algorithm, **res})
        return {"summary": summary, "segments": segs, "configs": configs}
    finally:
        gc.unfreeze()        # run() may be called again in this process (tests): let it all go
        write_error = None
        if recorder is not None:
            try:
                recorder.close()
            except RecorderError as exc:         # e.g. disk full: set aside as <bag>.incomplete
                write_error = exc
        for n in nodes:
            try:
                n.destroy_node()
            except RecorderError:
                pass
        if ctx.ok():
            rclpy.shutdown(context=ctx)
        stop.restore()
        if write_error is not None:
            raise UsageError(str(write_error))   # not the run's results: the bag is incomplete


RUN_OUTPUTS = ("transmissibility.csv", "indices.csv")


def _write_outputs(args, out: dict) -> None:
    from mr_halfcar_ros.offline.results import (
        REFERENCE_LABEL,
        TransmissibilityRow,
        compute_indices,
        controller_label,
        format_index_table,
        non_finite,
        publish_dir,
        write_indices_csv,
        write_text_file,
        write_transmissibility_csv,
    )
    rows = []
    for s in out["segments"]:
        cp = next(c.cp for c in out["configs"] if c.name == s["controller"])
        rows.append(TransmissibilityRow(controller_label(cp.algorithm, cp.passive_current),
                                        s["phase"], s["frequency_hz"], s["T_vs"], s["T_ws"],
                                        s["T_as"], s["T_es"]))
    idx = []
    if any(r.controller == REFERENCE_LABEL for r in rows):
        try:
            idx = compute_indices(rows, reference=REFERENCE_LABEL)
            if not args.quiet:
                print(format_index_table(idx))
        except ValueError as exc:                     # e.g. no point inside 1-10 Hz
            print(f"mr-halfcar-run: no quality indices: {exc}", file=sys.stderr)
    bad = non_finite(rows, idx)
    try:
        if args.results_json:       # the per-segment record, also (above all) of a bad run
            write_text_file(Path(args.results_json), json.dumps(
                {"summary": out["summary"], "segments": out["segments"]}, indent=1))
        if bad:
            raise ResultError(f"{bad}; nothing written to {args.out}" if args.out else bad)
        if args.out:
            def write(d: Path) -> list[Path]:
                files = [write_transmissibility_csv(d / "transmissibility.csv", rows)]
                if idx:
                    files.append(write_indices_csv(d / "indices.csv", idx))
                return files
            publish_dir(Path(args.out), write, RUN_OUTPUTS)
    except OSError as exc:
        raise UsageError(f"writing results: {exc}") from None


def main(argv: Sequence[str] | None = None) -> int:
    return run_command("mr-halfcar-run", lambda: _run_command(argv))


def _run_command(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    # one process: a private domain and localhost discovery unless the user set them
    from mr_halfcar_ros.nodes.process import isolation_defaults
    isolation_defaults(private_domain=True)
    out = run(args)
    s = out["summary"]
    if s["foreign_publishers"]:              # two graphs on one domain: not this run's numbers
        print(f"mr-halfcar-run: another graph on ROS domain {os.environ.get('ROS_DOMAIN_ID')} "
              f"published on this run's topics: {s['foreign_publishers']}; no results written",
              file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"mr-halfcar-run: {s['steps']} steps in {s['wall_s']:.1f} s wall = "
              f"{s['steps_per_s']:.0f} steps/s ({s['realtime_factor']:.2f}x real time), "
              f"{s['command_timeouts']} command timeouts, {s['dropped_samples']} dropped samples"
              + (f"; bag {s['bag']}" if s["bag"] else ""), file=sys.stderr)
    _write_outputs(args, out)
    if s["interrupted"]:
        return 130
    return 0 if s["command_timeouts"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
