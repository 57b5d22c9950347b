"""What the launch files in launch/ start, as plain data (no `launch` import): their arguments
and, for given argument values, the nodes with their parameters. The launch files build their
LaunchDescription from it; test/test_launch.py checks it without `launch` (which is not on PyPI):
every executable exists, every parameter is one a node declares, every file loads.

Arguments (both graphs): namespace ('' = the root: topics /halfcar/...; '/car1':
/car1/halfcar/...),
algorithm ('' = the params file's, else the controller's default), params_file ('' = none; a
--params-file keyed '/**', e.g. the package's msg_configs/params_<name>.yaml), record
('true'/'false'), bag ('' = halfcar_<date>_<time>), frequencies, dwell, phase, autostart
('true'/'false': the controller configures and activates itself; with 'false' it waits,
unconfigured, for `ros2 lifecycle set`), exit_with_plant ('true'/'false': when the plant's
process ends, its program done, the launch shuts down: the controller and the recorder get
Ctrl-C, and the recorder closes its bag; with 'false' they stay up, e.g. for `ros2 topic`).

The controller is a managed node (nodes/lifecycle.py): launch_ros starts it as a `LifecycleNode`
action (its transitions become launch events; the action's own `autostart` is left off, the node's
parameter of that name does it, so that `ros2 run` and `mr-halfcar-run` behave the same).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

from mr_halfcar_ros.config import config_path

PACKAGE = "mr_halfcar_ros"


@dataclass(frozen=True)
class Argument:
    name: str
    default: str
    description: str


@dataclass
class NodeSpec:
    executable: str                  # a console script of setup.py
    name: str
    parameters: list[Any] = field(default_factory=list)   # dicts and params file paths
    namespace: str = ""
    lifecycle: bool = False          # a managed node: launch_ros.actions.LifecycleNode
    ends_launch: bool = False        # its process's exit shuts the launch down


ARGUMENTS = (
    Argument("namespace", "", "namespace of the graph (e.g. /car1); '' = the root"),
    Argument("algorithm", "", "controller algorithm ('' = the params file's or the default)"),
    Argument("params_file", "", "a --params-file for all nodes ('/**' keys), e.g. "
             "msg_configs/params_mixed_fxlms.yaml of the package; '' = none"),
    Argument("record", "false", "also start the recorder (true/false)"),
    Argument("bag", "", "the recorder's bag directory ('' = halfcar_<date>_<time>)"),
    Argument("frequencies", "[2.0, 5.0]", "bump frequencies of the program, Hz (a YAML list)"),
    Argument("dwell", "8.0", "segment length, s"),
    Argument("phase", "in", "'in' or 'anti'"),
    Argument("autostart", "true", "the controller (a managed node) configures and activates "
             "itself (true/false; false: unconfigured until `ros2 lifecycle set`)"),
    Argument("exit_with_plant", "true", "shut the launch down when the plant exits, its "
             "program done: the other nodes get Ctrl-C, the recorder closes its bag "
             "(true/false)"),
)
GRAPHS = ("realtime", "lockstep")


def shipped_params_file(name: str) -> str:
    """msg_configs/params_<name>.yaml of the package (installed: share/mr_halfcar_ros)."""
    return str(config_path(f"params_{name}.yaml"))


def node_specs(graph: str, args: dict[str, str]) -> list[NodeSpec]:
    """The nodes of `graph` ('realtime': wall clock; 'lockstep': the plant publishes /clock and
    every node runs on it) for argument values `args` (missing ones: their defaults)."""
    import yaml
    if graph not in GRAPHS:
        raise ValueError(f"graph must be one of {GRAPHS}, not {graph!r}")
    a = {x.name: x.default for x in ARGUMENTS}
    a.update({k: v for k, v in args.items() if v is not None})
    lockstep = graph == "lockstep"
    files = [a["params_file"]] if a["params_file"] else []
    ns = a["namespace"]
    plant = NodeSpec("mr-halfcar-plant", "plant", [*files, {
        "mode": graph, "frequencies": [float(f) for f in yaml.safe_load(a["frequencies"])],
        "dwell": float(a["dwell"]), "eval_window": min(4.0, float(a["dwell"])),
        "phase": a["phase"]}], ns, ends_launch=_flag(a, "exit_with_plant"))
    ctrl: dict[str, Any] = {"use_sim_time": lockstep, "autostart": _flag(a, "autostart")}
    if a["algorithm"]:
        ctrl["algorithm"] = a["algorithm"]
    nodes = [plant, NodeSpec("mr-halfcar-controller", "controller", [*files, ctrl], ns,
                             lifecycle=True)]
    if str(a["record"]).lower() in ("true", "1", "yes"):
        nodes.append(NodeSpec("mr-halfcar-recorder", "recorder", [*files, {
            "bag": a["bag"], "use_sim_time": lockstep,
            "sensor_qos": "reliable" if lockstep else "best_effort"}], ns))
    return nodes


def _flag(a: dict[str, str], name: str) -> bool:
    value = str(a[name]).lower()
    if value not in ("true", "false"):
        raise ValueError(f"{name} must be true or false, not {a[name]!r}")
    return value == "true"


def launch_description(graph: str) -> Any:
    """The launch_ros description of `graph`: the ARGUMENTS declared, the nodes of node_specs
    made when the arguments are known, and a shutdown when a node that ends the launch exits.
    `launch` is imported here only, on a ROS install (it is not on PyPI: the tests check the
    data above without it)."""
    from launch.actions import (
        DeclareLaunchArgument,
        EmitEvent,
        OpaqueFunction,
        RegisterEventHandler,
    )
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import LifecycleNode, Node

    from launch import LaunchDescription

    def nodes(context: Any) -> list[Any]:
        args = {a.name: LaunchConfiguration(a.name).perform(context) for a in ARGUMENTS}
        out: list[Any] = []
        for n in node_specs(graph, args):
            action = (LifecycleNode if n.lifecycle else Node)(
                package=PACKAGE, executable=n.executable, name=n.name,
                namespace=n.namespace, parameters=n.parameters, output="screen")
            out.append(action)
            if n.ends_launch:
                out.append(RegisterEventHandler(OnProcessExit(
                    target_action=action, on_exit=functools.partial(_shut_down, n.name))))
        return out

    def _shut_down(name: str, event: Any, context: Any) -> list[Any] | None:
        # not when the launch is shutting down already (Ctrl-C): a second Shutdown runs
        # launch_ros's adapter shutdown again, which raises, and the launch ends with status 1
        if context.is_shutdown:
            return None
        return [EmitEvent(event=Shutdown(reason=f"the {name} exited (exit_with_plant:=true)"))]

    return LaunchDescription(
        [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description)
         for a in ARGUMENTS] + [OpaqueFunction(function=nodes)])
