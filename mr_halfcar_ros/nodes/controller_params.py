"""The controller node's run-time parameters (nodes/controller_node.py): the own parameters of a
`module:Class` law named at start, the check of a set-parameters request (rclpy's on-set
callback: ranges from the declaration table, then `ControllerParams.replace`, `registry.check`
and a trial build of the law; invalid -> rejected with the reason, the old values stay) and its
application (post-set callback: the runtime takes the new ControllerParams at the next control
instant; a law named just now gets its own parameters declared). Functions of the node, as
nodes/controller_status.py, so that controller_node.py stays about control."""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import SetParametersResult

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.control import registry
from mr_halfcar_ros.nodes import declarations, parameters
from mr_halfcar_ros.nodes.stamp_checks import retune
from mr_halfcar_ros.params import ParameterError


def start_law_table(node: Any) -> tuple:
    """The own parameters of a `module:Class` law named at start (the registered laws' are
    in the declaration table); a name that does not load: ValueError, one line."""
    given = node._parameter_overrides.get("algorithm")
    name = given.value if given is not None else None
    for problem in registry.law_specs()[1]:
        node.get_logger().warning(f"an installed controller does not load: {problem}")
    if not isinstance(name, str) or ":" not in name:
        return ()
    try:
        cls, prefix, _ = registry.resolve(name)
    except ParameterError as exc:
        raise ValueError(str(exc)) from None
    return declarations.law_table({prefix: cls.parameters})


def validate(node: Any, params) -> SetParametersResult:
    changes, other = {}, {}
    for p in params:
        own = p.name in node.cp.__dataclass_fields__ or p.name in node.law_defaults
        (changes if own else other)[p.name] = p.value
    reasons = parameters.problems(node.table, {**changes, **other})
    if reasons:
        return SetParametersResult(successful=False, reason="; ".join(reasons))
    if "trigger" in other and other["trigger"] != node.trigger:
        return SetParametersResult(successful=False, reason="trigger can only be set at "
                                   "start-up (allowed: sample, timer)")
    if changes:
        try:
            cp = node.cp.replace(**changes)
            registry.check(cp)
            # can it be built? (e.g. a Riccati solution must exist)
            registry.make_controller(cp, node.mp, 1, kernels=kernels_for())
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:         # numerical, or a foreign law's constructor
            return SetParametersResult(successful=False,
                                       reason=f"controller cannot be built with these "
                                              f"values: {exc}")
        node._pending_cp = cp
    return SetParametersResult(successful=True)


def apply(node: Any, params) -> None:
    if node._pending_cp is not None:
        old = node.cp
        node.cp = node._pending_cp
        node._pending_cp = None
        node.runtime.set_params(node.cp)            # effective at the next control instant
        late = declarations.undeclared_law_params(node.cp.algorithm, node.table)
        if late:                                    # a module:Class law named just now
            node.table += late
            node.law_defaults.update({p.name: p.default for p in late})
            parameters.declare_late(node, late)     # validated by validate(), applied here
        before = old.flat()
        changed = {k: v for k, v in node.cp.flat().items() if before.get(k) != v}
        if changed:
            node.get_logger().info("parameters: " + ", ".join(
                f"{k} = {v}" for k, v in changed.items()))
    for p in params:
        if p.name == "reset_on_segment":
            node.reset_on_segment = bool(p.value)
        node.health.update(p.name, p.value)
        if p.name == "clock_timeout":
            node.watch.clock_timeout_ns = int(p.value * 1e9)
    node.watch.sensor_timeout_ns = int(node.cp.sensor_timeout * 1e9)
    retune(node)
    node.publish_run_params()

