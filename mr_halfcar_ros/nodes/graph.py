"""`mr-halfcar-run`: plant, controller and recorder nodes in ONE process and ONE executor, running
a sweep through the real ROS graph (topics, QoS, parameter service), lockstep by default, and
exiting when the program is done.

The plan is controllers x phases x frequencies (with --road ...: controllers x the roads of
mr-halfcar-sweep --road, one whole-run segment each; nodes/road_params.run_roads); each point is
one plant segment (from rest, the controller reset at its start), segment indices run on across
the whole plan. Between controller
configurations the controller's parameters are switched through its parameter interface
(validated like `ros2 param set`). Results: a transmissibility table per segment from the plant's
own running sums (the same sums as the batch engine), printed and, with --out, written as
transmissibility.csv / indices.csv (same format as mr-halfcar-sweep); with --bag, everything on
the contract topics goes into a bag, plus the plan in its metadata (custom data `mr_halfcar.plan`).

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
from dataclasses import dataclass
from pathlib import Path

import yaml

from mr_halfcar_ros.config import config_path
from mr_halfcar_ros.control import registry
from mr_halfcar_ros.offline.cli import (
    CliParser,
    ResultError,
    UsageError,
    parse_freqs,
    run_command,
)
from mr_halfcar_ros.offline.evaluation import PHASES
from mr_halfcar_ros.params import (
    ControllerParams,
    ParameterError,
    load_controller_params,
    load_model_params,
    load_yaml,
)

DEFAULT_CONTROLLERS = ("passive_0A", "skyhook", "skyhook2d_heave", "skyhook2d_pitch",
                       "mixed_fxlms")


@dataclass
class Config:
    name: str
    cp: ControllerParams
    source: str


def _ros_section(doc: dict, node: str) -> dict | None:
    """ros__parameters for `node` in a --params-file document ('/**' first, then the node)."""
    if not isinstance(doc, dict):
        return None
    found = None
    for key in ("/**", node, "/" + node):
        sec = doc.get(key)
        if isinstance(sec, dict) and isinstance(sec.get("ros__parameters"), dict):
            found = {**(found or {}), **sec["ros__parameters"]}
    return found


def is_ros_params_file(doc) -> bool:
    return isinstance(doc, dict) and any(isinstance(v, dict) and "ros__parameters" in v
                                         for v in doc.values())


def _read_yaml(path: Path) -> dict:
    try:
        doc = load_yaml(path.read_bytes())
    except OSError as exc:
        raise UsageError(f"{path}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"{path}: not valid YAML (text, UTF-8): "
                         f"{' '.join(str(exc).split())}") from None
    return doc or {}


def check_node_values(path: Path, doc: dict) -> None:
    """The plant's and the recorder's values in a ROS --params-file, checked against their
    declaration tables before any work (UsageError naming the user's file and the value)."""
    from mr_halfcar_ros.nodes import declarations, parameters
    for node, table in (("plant", declarations.plant_table()),
                        ("recorder", declarations.RECORDER_TABLE)):
        values = _ros_section(doc, node) or {}
        known = {p.name for p in table}
        for reason in parameters.problems(table, {k: v for k, v in values.items()
                                                  if k in known}):
            raise UsageError(f"{path}: {node}: {reason}")


def controller_values(path: Path) -> dict:
    """Controller parameters of a params file (ROS form, or a plain controller.yaml subset)."""
    doc = _read_yaml(path)
    if is_ros_params_file(doc):
        return _ros_section(doc, "controller") or {}
    if not isinstance(doc, dict):
        raise UsageError(f"{path}: expected a mapping")
    return doc


def resolve_config(name: str) -> Path | None:
    """A controller configuration: a YAML path, msg_configs/params_<name>.yaml, or a controller
    name of control.registry (passive -> passive_0A; None: the controller.yaml defaults with
    that algorithm)."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    alias = {"passive": "passive_0A"}.get(name, name)
    q = config_path(f"params_{alias}.yaml")
    if q.is_file():
        return q
    try:
        registry.resolve(name)               # any registered law, passive_<i>A, module:Class
    except ParameterError as exc:
        known = sorted(f.stem.removeprefix("params_") for f in q.parent.glob("params_*.yaml"))
        raise UsageError(f"--controllers: unknown configuration {name!r}; known: "
                         f"{', '.join(known)} (or a controller name: {exc}; or a YAML "
                         f"file)") from None
    return None


def build_configs(names: Sequence[str], user: dict, ideal: bool) -> list[Config]:
    """Each configuration: controller.yaml defaults <- its file <- the user's --params-file
    (except `algorithm`, which the configuration chooses) <- --ideal-sensing."""
    user = {k: v for k, v in user.items() if k != "algorithm"}
    out = []
    for name in names:
        path = resolve_config(name)
        values = {**(controller_values(path) if path else {"algorithm": name}), **user}
        if ideal:
            values["ideal_sensing"] = True
        try:
            cp = load_controller_params(overrides=values)
            registry.check(cp)
        except ParameterError as exc:
            raise UsageError(f"{path or name}: {exc}") from None
        label = Path(name).stem.removeprefix("params_") if path == Path(name) else name
        if label == "passive":
            label = "passive_0A"
        out.append(Config(label, cp, str(path or name)))
    if len({c.cp.ideal_sensing for c in out}) > 1:
        raise UsageError("all controller configurations must agree on ideal_sensing")
    return out


def _plant_range(name: str):
    """argparse type: a finite number in the plant parameter `name`'s declared range
    (nodes/declarations.py), the bound the plant would refuse anyway, checked before any
    work."""
    def parse(text: str) -> float:
        # the table is read when the option is used: `--help` imports no rclpy
        from mr_halfcar_ros.nodes.declarations import plant_table
        spec = next(p for p in plant_table() if p.name == name)
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and spec.lo <= v <= spec.hi):
            raise argparse.ArgumentTypeError(f"{text!r}: must be a number in "
                                             f"[{spec.lo:g}, {spec.hi:g}] s")
        return v
    return parse


def build_parser() -> argparse.ArgumentParser:
    p = CliParser(
        prog="mr-halfcar-run",
        description="Run the ROS 2 graph (plant + controller + recorder, one process) on a sweep.")
    p.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS), metavar="LIST",
                   help="comma list of configurations, run in turn: names of "
                        "msg_configs/params_<name>.yaml (passive_0A, skyhook, skyhook2d_heave, "
                        "skyhook2d_pitch, mixed_fxlms), algorithm names, or YAML files "
                        "(default: all five paper configurations)")
    p.add_argument("--phases", default="in,anti", metavar="LIST", help="comma list from in,anti")
    p.add_argument("--freqs", default="1.0:10.0:0.1", metavar="START:STOP:STEP",
                   help="bump frequencies, Hz, inclusive (default 1.0:10.0:0.1)")
    p.add_argument("--dwell", type=_plant_range("dwell"), default=8.0, metavar="S",
                   help="seconds per point (8)")
    p.add_argument("--eval-window", type=_plant_range("eval_window"), default=4.0, metavar="S",
                   help="evaluation window at the end of each point, s (4)")
    p.add_argument("--bag", metavar="PATH", help="record the run into this new bag directory")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument("--record-topics", metavar="LIST", default="",
                   help="contract topic keys to record (default: all but clock; a full bag is "
                        "~2.2 MB per simulated second, the sensors ~75 %% of it), e.g. "
                        "truth,current_cmd,segment,segment_ack,run_params,diagnostics")
    p.add_argument("--hold-inactive", action="store_true",
                   help="hold the controller (a managed node) configured but inactive: it "
                        "answers every control instant with its fail-safe current")
    p.add_argument("--ideal-sensing", action="store_true",
                   help="the controller reads the ground truth instead of the sensors")
    p.add_argument("--params-file", metavar="YAML",
                   help="ROS --params-file (sections plant / controller / recorder / '/**') or a "
                        "plain controller.yaml subset; controller values apply on top of every "
                        "configuration (except `algorithm`)")
    p.add_argument("--model-params", metavar="YAML",
                   help="model parameter overrides (subset of msg_configs/model.yaml), e.g. "
                        "sensor noise; given to plant and controller as model_file")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--executor", choices=("events", "single"), default="events",
                   help="rclpy executor (default events; 'single' = SingleThreadedExecutor)")
    p.add_argument("--command-timeout", type=_plant_range("command_timeout"), default=2.0,
                   metavar="S",
                   help="plant: wall-clock wait for a command before its fallback (2.0)")
    p.add_argument("--out", metavar="DIR", help="write transmissibility.csv and indices.csv here")
    p.add_argument("--results-json", metavar="FILE", help="per-segment results as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    from mr_halfcar_ros.offline.roadsweep.options import add_road_arguments
    add_road_arguments(p, run=True)        # --road ...: segments on roads (docs/roads.md)
    return p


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

    phases = [s.strip() for s in args.phases.split(",") if s.strip()]
    if not phases or any(p not in PHASES for p in phases):
        raise UsageError(f"--phases {args.phases!r}: comma list from in,anti")
    freqs = parse_freqs(args.freqs)
    if not (math.isfinite(args.dwell) and args.dwell > 0 and 0 < args.eval_window <= args.dwell):
        raise UsageError("need 0 < --eval-window <= --dwell")
    user, ros_args = {}, []
    if args.params_file:
        path = Path(args.params_file)
        doc = _read_yaml(path)
        if is_ros_params_file(doc):
            check_node_values(path, doc)
            ros_args = ["--ros-args", "--params-file", str(path)]
        user = controller_values(path)
        try:                        # the user's values on their own: errors name their file
            load_controller_params(overrides={k: v for k, v in user.items()
                                              if k != "algorithm"})
        except ParameterError as exc:
            raise UsageError(f"{path}: {exc}") from None
    names = [s.strip() for s in args.controllers.split(",") if s.strip()]
    if not names:
        raise UsageError("--controllers: empty list")
    configs = build_configs(names, user, args.ideal_sensing)
    model_file = str(Path(args.model_params).resolve()) if args.model_params else ""
    try:
        mp = load_model_params(model_file or None)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    plan: list[tuple[Config, Segment]] = []
    roads, road_overrides = road_params.run_roads(args, mp)   # --road: one segment per road
    for cfg in configs:
        if roads:
            plan += [(cfg, Segment(len(plan) + j, 0.0, False, 0.0, d, d, road=spec))
                     for j, (spec, d) in enumerate(roads)]
            continue
        for ph in phases:
            for f in freqs:
                plan.append((cfg, Segment(len(plan), f, ph == "anti", mp.road.amplitude,
                                          args.dwell, args.eval_window)))
    if args.bag and Path(args.bag).exists():
        raise UsageError(f"--bag {args.bag}: exists already; refusing to overwrite it")
    _check_outputs(args)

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


def _check_outputs(args) -> None:
    """--out and --results-json are checked before the run, not after it."""
    from mr_halfcar_ros.offline.results import file_problem, out_dir_problem
    if args.out and (problem := out_dir_problem(Path(args.out))):
        raise UsageError(problem)
    if args.results_json and (problem := file_problem(Path(args.results_json),
                                                      "--results-json")):
        raise UsageError(problem)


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
