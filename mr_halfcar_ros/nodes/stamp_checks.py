"""The controller node's per-topic stamp checks (control/stamps.py): one ScalarStampGate per
input topic, made on first use, tuned by the `max_stamp_jump` parameter."""
from __future__ import annotations

from typing import Any

from mr_halfcar_ros.control.stamps import ScalarStampGate


def stamp_gate(node: Any, key: str) -> ScalarStampGate:
    """The node's gate of topic `key` (node.stamp_gates, node.cp.max_stamp_jump)."""
    gate = node.stamp_gates.get(key)
    if gate is None:
        gate = node.stamp_gates[key] = ScalarStampGate(int(node.cp.max_stamp_jump * 1e9))
    return gate


def retune(node: Any) -> None:
    """A new max_stamp_jump: every gate keeps its clock and uses the new bound."""
    gates = list(node.stamp_gates.values())
    if getattr(node, "stream_in", None) is not None:      # the streams input's own gates
        gates += node.stream_in.stage.gates
    for gate in gates:
        gate.max_jump_ns = int(node.cp.max_stamp_jump * 1e9)
