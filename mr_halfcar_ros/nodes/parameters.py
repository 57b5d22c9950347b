"""ROS parameters of the package's nodes from one declaration table per node.

A node's table is a sequence of `Param` (name, default - whose type is the parameter's type -,
range or choices, description, read-only, an optional extra check); `declare` declares them all
with their descriptors (ros2 param describe shows the range, choices and text) and `problems`
validates values against the table, at start-up and for every set (a rejected set keeps the old
value and says why). The tables themselves are in `nodes.declarations`.

Also here: refusing parameters that no node of the package knows (a typo in a --params-file is an
error at start, not silently ignored) and a node's parameter set in --params-file YAML (what the
nodes publish on /halfcar/run_params).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node


@dataclass(frozen=True)
class Param:
    """One parameter of a node. Its type is the type of `default` (bool, int, float, str, a list
    of floats or of strings); `lo`/`hi` a closed range for numbers; `choices` the allowed
    strings; `check(value)` returns a reason why a value is refused, or None."""
    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    check: Callable[[Any], str | None] | None = None
    constraints: str = ""            # additional_constraints text (default: from `choices`)

    def descriptor(self) -> ParameterDescriptor:
        kw: dict[str, Any] = {"description": self.description, "read_only": self.read_only}
        if self.constraints or self.choices:
            kw["additional_constraints"] = self.constraints or "one of: " + ", ".join(self.choices)
        if self.lo is not None and self.hi is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                kw["integer_range"] = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi),
                                                    step=1)]
            elif isinstance(self.default, float):
                kw["floating_point_range"] = [FloatingPointRange(
                    from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        return ParameterDescriptor(**kw)

    def problem(self, value: Any) -> str | None:
        """Why `value` is refused (one line naming the parameter), or None."""
        if self.choices and value not in self.choices:
            allowed = (f"'{self.choices[0]}' or '{self.choices[1]}'" if len(self.choices) == 2
                       else "one of " + ", ".join(self.choices))
            return f"{self.name} = {value!r}: must be {allowed}"
        if (self.lo is not None and self.hi is not None and isinstance(value, (int, float))
                and not isinstance(value, bool) and not self.lo <= value <= self.hi):
            return f"{self.name} = {value!r}: must be in [{self.lo:g}, {self.hi:g}]"
        if self.check is not None:
            return self.check(value)
        return None


def positive_floats(name: str, unit: str) -> Callable[[Any], str | None]:
    """A check: a non-empty list of finite numbers > 0."""
    def check(value: Any) -> str | None:
        v = list(value)
        if not v or not all(isinstance(x, float) and math.isfinite(x) and x > 0 for x in v):
            return f"{name} must be a non-empty list of finite numbers > 0 ({unit})"
        return None
    return check


def names(table: Iterable[Param]) -> tuple[str, ...]:
    return tuple(p.name for p in table)


def declare(node: Node, table: Sequence[Param], known_elsewhere: Iterable[str] | None = ()
            ) -> dict[str, Any]:
    """Declare every parameter of `table` on `node`, refuse overrides that neither the table
    nor `known_elsewhere` has (None: accept any), and check the start-up values (ValueError
    naming the first bad one). Returns name -> value."""
    for p in table:
        node.declare_parameter(p.name, p.default, p.descriptor())
    if known_elsewhere is not None:
        refuse_unknown_overrides(node, known_elsewhere)
    values = {p.name: node.get_parameter(p.name).value for p in table}
    for reason in problems(table, values):
        raise ValueError(reason)
    return values


def declare_late(node: Node, entries: Sequence[Param]) -> None:
    """Declare `entries` on a running node (their values: an override given at start, else the
    default). The node's set-parameters callbacks see them as any change, and validate them."""
    for p in entries:
        node.declare_parameter(p.name, p.default, p.descriptor())


def problems(table: Sequence[Param], values: Mapping[str, Any]) -> list[str]:
    """The reasons why `values` (name -> value, any subset of the table) are refused."""
    by_name = {p.name: p for p in table}
    out = []
    for name, value in values.items():
        p = by_name.get(name)
        reason = p.problem(value) if p is not None else None
        if reason is not None:
            out.append(reason)
    return out


def unknown_overrides(node: Node, known_elsewhere: Iterable[str] = ()) -> list[str]:
    """Parameters given to `node` (--params-file, -p, parameter_overrides) that it does not
    declare and no other node of the package knows: a typo, refused at start."""
    declared = set(node._parameters) | set(known_elsewhere)
    return sorted(n for n in node._parameter_overrides
                  if n not in declared and not n.startswith("qos_overrides."))


def refuse_unknown_overrides(node: Node, known_elsewhere: Iterable[str] = ()) -> None:
    """ValueError naming the unknown parameters and the allowed ones."""
    bad = unknown_overrides(node, known_elsewhere)
    if bad:
        raise ValueError(f"unknown parameter(s) {', '.join(bad)} for node {node.get_name()}; "
                         f"allowed: {', '.join(sorted(node._parameters))}")


def parameters_yaml(node: Node) -> str:
    """All of `node`'s parameters in --params-file form: {fqn: {ros__parameters: {...}}}."""
    values = {}
    for name, p in sorted(node.get_parameters_by_prefix("").items()):
        v = p.value
        if isinstance(v, (list, tuple)) or type(v).__name__ == "array":
            v = list(v)
        values[name] = v
    return yaml.safe_dump({node.get_fully_qualified_name(): {"ros__parameters": values}},
                          sort_keys=True)


def run_params_msg(node: Node):
    """The std_msgs/String of /halfcar/run_params: `parameters_yaml(node)`."""
    from std_msgs.msg import String
    return String(data=parameters_yaml(node))


def _mistyped(node: Node, params: list) -> str:
    """'name, ...: ' of the parameters of a refused request whose type is not the declared one
    (rclpy's reason does not say which), '' if none. A float that `ros2 param load` read as a
    string (rclpy issue 1672: its loader turns 1e-15 into '1e-15') is named as such."""
    from rclpy.parameter import Parameter
    bad = []
    for p in params:
        if not node.has_parameter(p.name):
            continue
        declared = node.get_parameter(p.name).type_
        if declared is Parameter.Type.NOT_SET or p.type_ is declared:
            continue
        note = ""
        if declared is Parameter.Type.DOUBLE and p.type_ is Parameter.Type.STRING:
            try:
                float(p.value)
                note = (" (a number sent as the string "
                        f"{p.value!r}: `ros2 param load` does this to floats such as 1e-15, "
                        "rclpy issue 1672; use `ros2 param set` for it)")
            except ValueError:
                pass
        bad.append(f"{p.name} {p.type_.name.lower()} for a {declared.name.lower()}{note}")
    return "; ".join(bad) + ": " if bad else ""


def all_or_nothing_set_parameters(node: Node) -> None:
    """Make `node`'s ~/set_parameters service all-or-nothing, as ~/set_parameters_atomically
    is: rclpy's applies each parameter of a request on its own, so the good ones of a mixed
    request were applied and the bad ones refused. Now a request with any refused (or
    undeclared) parameter changes nothing, and every result carries the refusal's reason. A
    read-only parameter at the value it has is no change and no refusal: `ros2 param load` of a
    `ros2 param dump` sends every parameter, the read-only ones too, and applied nothing."""
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.exceptions import ParameterNotDeclaredException
    from rclpy.parameter import Parameter

    def unchanged_read_only(msg) -> bool:
        if not node.has_parameter(msg.name) or not node.describe_parameter(msg.name).read_only:
            return False
        return node.get_parameter(msg.name).get_parameter_value() == msg.value

    def callback(request, response):
        params = [Parameter.from_parameter_msg(p) for p in request.parameters
                  if not unchanged_read_only(p)]
        try:
            result = (node.set_parameters_atomically(params) if params
                      else SetParametersResult(successful=True))
        except ParameterNotDeclaredException as exc:
            result = SetParametersResult(successful=False, reason=str(exc))
        if not result.successful:
            result.reason = f"nothing applied: {_mistyped(node, params)}{result.reason}"
        response.results = [result] * len(request.parameters)
        return response

    name = f"{node.get_name()}/set_parameters"          # as rclpy's ParameterService names it
    services = [s for s in node.services if s.srv_name.endswith(name)]
    if len(services) != 1:
        raise RuntimeError(f"{name}: no parameter service to make all-or-nothing")
    services[0].callback = callback
