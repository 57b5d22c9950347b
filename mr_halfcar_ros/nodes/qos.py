"""Sensor QoS that cannot mismatch, and the incompatible-QoS events that say when it still does.

The choice (docs/ros_graph.md): the plant OFFERS its sensor topics reliable in both modes
(`sensor_qos: auto`). A reliable writer matches every reader, reliable or best effort; it pays
for reliability (heartbeats, acknowledgements, repairs) only towards reliable readers, and a
keep-last writer never blocks on a slow one. So every subscriber's choice matches: the controller
subscribes reliable with `use_sim_time` (lockstep: no sample may be lost) and best effort
otherwise (real time: a late sample is worthless), whatever the plant's mode. The one way to a
mismatch left is asking for it (plant `sensor_qos: best_effort` or `contract` against a reliable
subscriber); rclpy's incompatible-QoS event then reports it as ERROR on /diagnostics and the log
(`QosWatch`).
"""
from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import QoSPolicyKind


def plant_sensor_reliability(choice: str) -> str | None:
    """The plant's offered reliability for `sensor_qos` (None: the contract's best effort)."""
    return {"auto": "reliable", "contract": None, "reliable": "reliable",
            "best_effort": "best_effort"}[choice]


def controller_sensor_reliability(choice: str, use_sim_time: bool) -> str:
    """The controller's requested reliability for `sensor_qos`."""
    return {"auto": "reliable" if use_sim_time else "best_effort",
            "best_effort": "best_effort", "reliable": "reliable"}[choice]


def _policy(kind) -> str:
    try:
        return QoSPolicyKind(int(kind)).name.lower()
    except ValueError:
        return str(kind)


class QosWatch:
    """Incompatible-QoS events of a node's endpoints: `subscription(name)` / `publisher(name)`
    give the event callbacks to create an endpoint with; every incompatibility is logged as an
    error (once per topic and count) and kept in `incompatible` (topic -> text) for the node's
    diagnostics, which report ERROR while it is non-empty."""

    def __init__(self, logger, on_change=None) -> None:
        self.logger = logger
        self.on_change = on_change
        self.incompatible: dict[str, str] = {}

    def _event(self, topic: str, side: str):
        def cb(info) -> None:
            what = (f"incompatible QoS on {topic}: {info.total_count} {side} endpoint(s) with an "
                    f"incompatible {_policy(info.last_policy_kind)} policy (no sample passes "
                    f"between them)")
            if self.incompatible.get(topic) != what:
                self.incompatible[topic] = what
                self.logger.error(what)
                if self.on_change is not None:
                    self.on_change()
        return cb

    def subscription(self, topic: str) -> SubscriptionEventCallbacks:
        return SubscriptionEventCallbacks(incompatible_qos=self._event(topic, "publisher"))

    def publisher(self, topic: str) -> PublisherEventCallbacks:
        return PublisherEventCallbacks(incompatible_qos=self._event(topic, "subscriber"))

    def summary(self) -> str:
        return "; ".join(self.incompatible.values())
