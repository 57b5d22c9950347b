"""The topic contract of msg_configs/topics.yaml, as plain data (no rclpy here).

The loader checks the contract's own consistency: topic names unique, QoS profiles known, every
Imu field that carries a signal names it in a structured `signal:` entry, no signal carried twice,
a vector's `names` unique, and the truth vector's names exactly `signals.GroundTruth`'s fields in
order (the one list of them). That the sensor topics carry each `signals.SensorReadings` field
once is checked by `nodes.codec.check_contract`, before any codec is built."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import yaml

from mr_halfcar_ros.config import config_path
from mr_halfcar_ros.signals import GroundTruth


@dataclass(frozen=True)
class QosSpec:
    reliability: str
    history: str
    depth: int
    durability: str = "volatile"


@dataclass(frozen=True)
class Topic:
    key: str                      # the contract's name for it, e.g. "truth"
    name: str                     # the ROS topic name
    type: str                     # e.g. "sensor_msgs/msg/Imu"
    qos: QosSpec
    qos_name: str
    rate_hz: float
    publisher: str
    frame_id: str = ""
    names: tuple[str, ...] = ()   # JointState name order of a stamped named vector
    fields: dict = field(default_factory=dict, compare=False, hash=False)   # path -> description
    signals: tuple[tuple[str, str], ...] = ()   # (field path, signal name) of an Imu topic


@dataclass(frozen=True)
class Contract:
    topics: dict[str, Topic]

    def __getitem__(self, key: str) -> Topic:
        try:
            return self.topics[key]
        except KeyError:
            raise KeyError(f"no topic {key!r} in the contract; known: "
                           f"{', '.join(self.topics)}") from None

    def published_by(self, node: str) -> list[Topic]:
        return [t for t in self.topics.values()
                if node in [p.strip() for p in t.publisher.split(",")]]


SENSOR_TOPICS = ("imu_body_front", "imu_body_rear", "accel_axle_front", "accel_axle_rear",
                 "damper_stroke")


def _fields(key: str, raw: dict) -> tuple[dict[str, str], tuple[tuple[str, str], ...]]:
    """A topic's `fields`: path -> description (a signal field as 'signal: doc', the form of the
    README table), and the (path, signal) pairs of the fields given as {signal:, doc:}."""
    fields, signals = {}, []
    for path, desc in (raw or {}).items():
        if isinstance(desc, dict):
            if set(desc) != {"signal", "doc"} or not str(desc["signal"]).isidentifier():
                raise ValueError(f"topic {key}: field {path} must be {{signal: <name>, doc: "
                                 f"<text>}}, not {desc!r}")
            signals.append((str(path), str(desc["signal"])))
            fields[str(path)] = f"{desc['signal']}: {desc['doc']}"
        else:
            fields[str(path)] = str(desc)
    return fields, tuple(signals)


@lru_cache(maxsize=4)
def load_contract(path: str | None = None) -> Contract:
    data = yaml.safe_load(Path(path or config_path("topics.yaml")).read_text())
    profiles = {k: QosSpec(**v) for k, v in data["qos_profiles"].items()}
    topics = {}
    for key, t in data["topics"].items():
        if t["qos"] not in profiles:
            raise ValueError(f"topic {key}: unknown QoS profile {t['qos']!r}")
        fields, signals = _fields(key, t.get("fields"))
        names = tuple(t.get("names", ()))
        if len(set(names)) != len(names):
            raise ValueError(f"topic {key}: `names` must be unique")
        if t["type"] == "sensor_msgs/msg/Imu" and not signals:
            raise ValueError(f"topic {key}: an Imu topic needs at least one field with a signal")
        topics[key] = Topic(key=key, name=t["name"], type=t["type"], qos=profiles[t["qos"]],
                            qos_name=t["qos"], rate_hz=float(t["rate_hz"]),
                            publisher=t["publisher"], frame_id=t.get("frame_id", ""),
                            names=names, fields=fields, signals=signals)
    names = [t.name for t in topics.values()]
    if len(set(names)) != len(names):
        raise ValueError("topic names in the contract must be unique")
    carried = [s for t in topics.values() for _, s in t.signals]
    if len(set(carried)) != len(carried):
        raise ValueError(f"a signal is carried by two Imu fields: {carried}")
    if "truth" in topics and topics["truth"].names != GroundTruth.names():
        raise ValueError(f"topics.yaml truth names {list(topics['truth'].names)} differ from the "
                         f"field order of signals.GroundTruth {list(GroundTruth.names())}")
    return Contract(topics)


def namespace_of(fqn: str) -> str:
    """The namespace of a node's fully qualified name ("/car1/plant" -> "/car1", "/plant" ->
    "/"). The topics are relative (a whole car moves with its namespace), /diagnostics is
    global: its statuses name their node in a "node" value, by which a car's are told apart."""
    return fqn.rsplit("/", 1)[0] or "/"


def markdown_table(contract: Contract | None = None) -> str:
    """The contract as the README's Markdown table (test_contract checks the README has it)."""
    contract = contract or load_contract()
    rows = ["| topic | type | QoS | rate | from | carries |", "|---|---|---|---|---|---|"]
    for t in contract.topics.values():
        if t.names:
            carries = "`position` = [" + ", ".join(t.names) + "]"
        else:
            carries = "; ".join(f"`{k}`: {v}" for k, v in t.fields.items() if k != "other")
        rate = f"{t.rate_hz:g} Hz" if t.rate_hz else "on event"
        rows.append(f"| `{t.name}` | {t.type.replace('/msg/', '/')} | {t.qos_name} | {rate} | "
                    f"{t.publisher} | {' '.join(carries.split())} |")
    return "\n".join(rows)
