"""The command line of `mr-halfcar-run` (nodes/graph.py runs it): the argument parser, the
option checks, the reading of a --params-file (ROS form or a plain controller.yaml subset), the
controller configurations and the plan, all before any rclpy is loaded (`--help` imports none).

The plan is controllers x phases x frequencies (with --road ...: controllers x the roads of
mr-halfcar-sweep --road, one whole-run segment each; nodes/road_params.run_roads); each point is
one plant segment (from rest, the controller reset at its start), segment indices run on across
the whole plan. Each configuration: controller.yaml defaults <- its file <- the user's
--params-file (except `algorithm`) <- --ideal-sensing.
"""
from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mr_halfcar_ros.config import config_path
from mr_halfcar_ros.control import registry
from mr_halfcar_ros.offline.cli import CliParser, UsageError, parse_freqs
from mr_halfcar_ros.offline.evaluation import PHASES
from mr_halfcar_ros.params import (
    ControllerParams,
    ModelParams,
    ParameterError,
    load_controller_params,
    load_model_params,
    read_yaml_file,
)

if TYPE_CHECKING:
    from mr_halfcar_ros.nodes.program import Segment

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
        doc = read_yaml_file(path)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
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


@dataclass
class RunPlan:
    """What one run does, from its options (make_plan): the controller configurations, the
    segments in order (each with its configuration), the model, and the ROS arguments that hand
    a ROS --params-file to the nodes."""
    configs: list[Config]
    plan: list[tuple[Config, Segment]]
    phases: list[str]
    freqs: list[float]
    roads: list
    road_overrides: dict
    mp: ModelParams
    model_file: str
    ros_args: list[str]


def make_plan(args: argparse.Namespace) -> RunPlan:
    """The options checked and the plan built, before any node (UsageError on bad input)."""
    from mr_halfcar_ros.nodes import road_params
    from mr_halfcar_ros.nodes.program import Segment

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
    return RunPlan(configs, plan, phases, freqs, roads, road_overrides, mp, model_file,
                   ros_args)


def _check_outputs(args) -> None:
    """--out and --results-json are checked before the run, not after it."""
    from mr_halfcar_ros.offline.results import file_problem, out_dir_problem
    if args.out and (problem := out_dir_problem(Path(args.out))):
        raise UsageError(problem)
    if args.results_json and (problem := file_problem(Path(args.results_json),
                                                      "--results-json")):
        raise UsageError(problem)
