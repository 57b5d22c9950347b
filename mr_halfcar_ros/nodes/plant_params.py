"""The plant node's parameters (nodes/plant_node.py): the check of a set-parameters request
(rclpy's on-set callback: ranges from the declaration table, 0 < eval_window <= dwell, the road
parameters against the wheelbase and the dwell; invalid -> rejected with the reason), its
application (post-set callback: the scheduler's command_timeout, recorder_timeout, fallback
and max_catchup), and the excitation program the parameters describe. Functions of the node,
as nodes/controller_params.py does for the controller."""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import SetParametersResult

from mr_halfcar_ros.model.roadspec import check_duration
from mr_halfcar_ros.nodes import parameters, road_params
from mr_halfcar_ros.nodes.program import Segment, make_program


def validate(node: Any, params) -> SetParametersResult:
    values = {p.name: p.value for p in params}
    reasons = parameters.problems(node.table, values)
    if not reasons:
        dwell = values.get("dwell", node.get_parameter("dwell").value)
        ev = values.get("eval_window", node.get_parameter("eval_window").value)
        if not 0 < ev <= dwell:
            reasons.append(f"eval_window = {ev} must be in (0, dwell = {dwell}]")
        reasons += road_params.road_problems(lambda n: node.get_parameter(n).value, values,
                                             node.wheelbase, float(dwell))
    return SetParametersResult(successful=not reasons, reason="; ".join(reasons))


def apply(node: Any, params) -> None:
    for p in params:
        if p.name == "command_timeout":
            node.sched.command_timeout_ns = int(float(p.value) * 1e9)
        elif p.name == "recorder_timeout" and node.lockstep:
            node.sched.pacing.timeout_ns = int(float(p.value) * 1e9)
        elif p.name == "fallback":
            node.sched.fallback = p.value
        elif p.name == "max_catchup" and not node.lockstep:
            node.sched.max_catchup = int(p.value)
        node.health.update(p.name, p.value)
    node.publish_run_params()


def program_from_parameters(node: Any) -> list[Segment]:
    g = lambda n: node.get_parameter(n).value
    dwell, ev = float(g("dwell")), float(g("eval_window"))
    if not 0 < ev <= dwell:
        raise ValueError(f"eval_window = {ev} must be in (0, dwell = {dwell}]")
    for reason in parameters.problems(node.table, {"frequencies": g("frequencies")}):
        raise ValueError(reason)
    road = road_params.road_spec(g)
    if road is not None:
        check_duration(road, dwell, node.wheelbase)
    return make_program(list(g("frequencies")), g("phase"), dwell, ev, float(g("amplitude")),
                        road=road)
