"""The contract's topics as rclpy endpoints: message class and QoS profile of a topic key, and
one helper each for its publisher and its subscription (msg_configs/topics.yaml via
`contract.load_contract`; docs/ros_platform.md has the QoS reasoning).

Names: the contract's names are those of the root namespace; every topic but /clock and
/diagnostics (global by ROS convention) is created relative (`halfcar/...`), so a node pushed into
a namespace (`-r __ns:=/car1`, a launch file's namespace) takes its topics with it
(`/car1/halfcar/...`) and two cars share a domain without a remap (docs/ros_graph.md)."""
from __future__ import annotations

import importlib
from collections.abc import Callable
from functools import cache
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from mr_halfcar_ros.contract import Contract, QosSpec, load_contract

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE,
                "best_effort": ReliabilityPolicy.BEST_EFFORT}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE,
               "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}


def qos_profile(spec: QosSpec, *, reliability: str | None = None,
                min_depth: int = 0) -> QoSProfile:
    """rclpy QoSProfile of a contract QoS spec; `reliability` overrides it ('reliable' or
    'best_effort'), `min_depth` raises the history depth (depth never affects matching)."""
    rel = reliability or spec.reliability
    if rel not in _RELIABILITY:
        raise ValueError(f"reliability must be one of {', '.join(_RELIABILITY)}, not {rel!r}")
    return QoSProfile(reliability=_RELIABILITY[rel], history=_HISTORY[spec.history],
                      depth=max(int(spec.depth), int(min_depth)),
                      durability=_DURABILITY[spec.durability])


GLOBAL_TOPICS = ("clock", "diagnostics")     # contract keys that stay absolute


def ros_name(key: str, contract: Contract | None = None) -> str:
    """The name a node creates topic `key` with: relative (resolved in the node's namespace)
    except the global ones."""
    name = (contract or load_contract())[key].name
    return name if key in GLOBAL_TOPICS else name.lstrip("/")


@cache
def msg_class(type_name: str) -> type:
    """'sensor_msgs/msg/Imu' -> the rclpy message class."""
    try:
        pkg, kind, name = type_name.split("/")
    except ValueError:
        raise ValueError(f"message type must look like pkg/msg/Name, not {type_name!r}") from None
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def publisher(node: Node, key: str, *, reliability: str | None = None, min_depth: int = 0,
              contract: Contract | None = None,
              event_callbacks: PublisherEventCallbacks | None = None) -> Publisher:
    """A publisher of contract topic `key` (its name, type and QoS; see `qos_profile` for the
    overrides)."""
    t = (contract or load_contract())[key]
    return node.create_publisher(msg_class(t.type), ros_name(key, contract),
                                 qos_profile(t.qos, reliability=reliability, min_depth=min_depth),
                                 event_callbacks=event_callbacks)


def raw_publish(pub: Publisher) -> Callable[[bytes], None]:
    """`pub`'s serialized-message send, for the per-sample writers (the plant's sensors, clock,
    sync and truth, the controller's command): the C++ publisher's `publish_raw`, reached
    through the publisher's public `handle`. `Publisher.publish` runs the same call behind a
    use guard of the handle (`with self.handle`) and two `isinstance` checks: ~0.5 us of Python
    a message on the machine of BENCHMARKS.md, 1.1 us against 0.56 us, at six messages a
    millisecond. The guard only holds off the handle's destruction while another thread
    publishes; the nodes publish from the thread of their executor, which also destroys
    them, and a send after the publisher is destroyed raises rcl's error (RCLError), as
    test/test_endpoints.py checks. Takes CDR bytes (nodes/codec.py) only."""
    return pub.handle.publish_raw


def subscription(node: Node, key: str, callback: Callable[[Any], None], *, raw: bool = True,
                 reliability: str | None = None, min_depth: int = 0,
                 contract: Contract | None = None,
                 event_callbacks: SubscriptionEventCallbacks | None = None) -> Subscription:
    """A subscription to contract topic `key`; by default raw (the callback gets the serialized
    CDR bytes, decoded with `codec.codec(key)`), `raw=False` for message objects."""
    t = (contract or load_contract())[key]
    return node.create_subscription(msg_class(t.type), ros_name(key, contract), callback,
                                    qos_profile(t.qos, reliability=reliability,
                                                min_depth=min_depth), raw=raw,
                                    event_callbacks=event_callbacks)
