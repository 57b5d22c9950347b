"""The plant node's endpoints (nodes/plant_node.py): its publishers, with the encoder of each
sensor topic's share of a readings row, its subscriptions with the message callbacks of
nodes/plant_inputs.py bound to the node, and who reads what it publishes (the truth and the
lockstep sensor_sync go out only to a reader; the recorders present pace a lockstep plant).
Functions of the node, as nodes/plant_segments.py.

QoS comes from the contract (nodes/endpoints.py, nodes/qos.py). In lockstep the per-sample
writers keep 1000 samples for a reader that has not acknowledged them: room for a recorder in
another process to lag, which the plant's `recorder_lead` keeps within that history."""
from __future__ import annotations

from functools import partial
from typing import Any

from mr_halfcar_ros.contract import SENSOR_TOPICS
from mr_halfcar_ros.nodes import plant_inputs, qos
from mr_halfcar_ros.nodes.codec import SensorCodec, codec
from mr_halfcar_ros.nodes.endpoints import publisher, raw_publish, ros_name, subscription
from mr_halfcar_ros.nodes.guard import InvalidInput
from mr_halfcar_ros.nodes.readers import MatchedReaders
from mr_halfcar_ros.nodes.recorder_pacing import UNNAMED
from mr_halfcar_ros.nodes.stream_output import StreamOutput

LOCKSTEP_HISTORY = 1000      # samples a lockstep per-sample writer keeps for a lagging reader


def make_endpoints(node: Any, sensor_qos: str) -> None:
    """The node's publishers and subscriptions, as attributes of `node`."""
    sensor_rel = qos.plant_sensor_reliability(sensor_qos)
    depth = LOCKSTEP_HISTORY if node.lockstep else 0
    sc = SensorCodec()
    node.pub_sensors = [(k, publisher(node, k, reliability=sensor_rel, min_depth=depth,
                                      event_callbacks=node.qos_watch.publisher(ros_name(k))))
                        for k in SENSOR_TOPICS]
    # per topic: its send (bytes) and the encoder of its share of a readings row
    node._sensor_out = [(raw_publish(pub), sc.codecs[k].row_encoder(sc.index[k]))
                        for k, pub in node.pub_sensors]
    # lockstep: a sensor_sync after each sample's sensor messages (docs/streams.md)
    node.pub_sync = publisher(node, "sensor_sync", min_depth=depth) if node.lockstep else None
    node.stream_out = None if node.mp.ideal_streams else StreamOutput(
        node, dict(node.pub_sensors), node.pub_sync)
    node.truth_codec, node.cmd_codec = codec("truth"), codec("current_cmd")
    node.seg_codec, node.ack_codec = codec("segment"), codec("segment_ack")
    node.pub_truth = publisher(node, "truth", min_depth=depth)
    # readers of the truth and the sync, asked of DDS every 16 samples (nodes/readers.py)
    node.truth_readers = MatchedReaders(node.pub_truth.get_subscription_count)
    node.sync_readers = (MatchedReaders(node.pub_sync.get_subscription_count)
                         if node.pub_sync is not None else None)
    node.pub_segment = publisher(node, "segment")
    node.pub_params = publisher(node, "run_params")
    node.pub_diag = publisher(node, "diagnostics")
    node.pub_clock = publisher(node, "clock") if node.lockstep else None
    # the per-sample sends (bytes) of the clock, the sync and the truth
    node.send_clock = raw_publish(node.pub_clock) if node.pub_clock is not None else None
    node.send_sync = raw_publish(node.pub_sync) if node.pub_sync is not None else None
    node.send_truth = raw_publish(node.pub_truth)
    node.invalid_input = InvalidInput(node.get_logger().warning)
    # the message callbacks (nodes/plant_inputs.py), bound to the node
    node._on_cmd = partial(plant_inputs.on_cmd, node)
    node._on_ack = partial(plant_inputs.on_ack, node)
    node._on_progress = partial(plant_inputs.on_progress, node)
    node.sub_cmd = subscription(node, "current_cmd",
                                node.invalid_input.wrap("current_cmd", node._on_cmd))
    subscription(node, "segment_ack", node.invalid_input.wrap("segment_ack", node._on_ack))
    node.sub_progress = (subscription(node, "recorder_progress", node._on_progress)
                         if node.lockstep else None)


def recorders(node: Any) -> list[str]:
    """The recorders on the graph that a lockstep plant paces on (nodes/recorder_pacing.py):
    per publisher of the progress report whose node reads what it reports on (the truth or
    the sync), its node's fully qualified name; UNNAMED per publisher whose node has no name
    yet (discovery names a node after its endpoints match). Another publisher of the report
    is no recorder."""
    if node.sub_progress.get_publisher_count() == 0 or not (
            node.pub_truth.get_subscription_count() > 0
            or (node.pub_sync is not None and node.pub_sync.get_subscription_count() > 0)):
        return []
    readers = _names(node.get_subscriptions_info_by_topic(node.pub_truth.topic_name))
    if node.pub_sync is not None:
        readers |= _names(node.get_subscriptions_info_by_topic(node.pub_sync.topic_name))
    out = []
    for e in node.get_publishers_info_by_topic(node.sub_progress.topic_name):
        if e.node_name == "_NODE_NAME_UNKNOWN_":
            out.append(UNNAMED)
        elif not _placeholder(e.node_name) and _name(e) in readers:
            out.append(_name(e))
    return out


def _name(e) -> str:
    return f"{e.node_namespace.rstrip('/')}/{e.node_name}"


def _placeholder(name: str) -> bool:
    """The name of an endpoint whose node is not known yet ("_NODE_NAME_UNKNOWN_"), or that
    no ROS node made ("_CREATED_BY_BARE_DDS_APP_")."""
    return name.startswith("_") and name.endswith("_")


def _names(endpoints) -> set[str]:
    """Fully qualified node names of `endpoints` that have one."""
    return {_name(e) for e in endpoints if not _placeholder(e.node_name)}
