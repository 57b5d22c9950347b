"""nodes/codec and nodes/endpoints: contract-driven codecs, QoS, stamps, descriptors (no graph)."""
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import codec, endpoints
from mr_halfcar_ros.params import ControllerParams, describe
from mr_halfcar_ros.signals import GroundTruth, SensorReadings

VECTOR_TOPICS = [k for k, t in load_contract().topics.items()
                 if t.type == "sensor_msgs/msg/JointState"]


def test_contract_matches_signals():
    codec.check_contract()
    fmap = codec.field_map()
    assert set(fmap) == set(SENSOR_TOPICS)
    assert sorted(s for pairs in fmap.values() for _, s in pairs) == sorted(SensorReadings.names())
    assert tuple(load_contract()["truth"].names) == GroundTruth.names()


def test_sensor_codec_roundtrip_and_message_fields():
    sc = codec.SensorCodec()
    row = np.array([9.81 + 0.125, 9.81 - 0.5, 0.0625, 9.9, 9.7, 0.01, -0.02])
    stamp = 12_345_678_901_234
    msgs = sc.encode(stamp, row)
    back = np.full(7, np.nan)
    for key, data in msgs.items():
        assert sc.decode_into(key, data, back) == stamp
    assert np.array_equal(back, row)
    r = SensorReadings.names()
    imu = deserialize_message(msgs["imu_body_front"], endpoints.msg_class("sensor_msgs/msg/Imu"))
    assert codec.stamp_ns(imu) == stamp
    assert imu.header.frame_id == "body_front"
    assert imu.linear_acceleration.z == row[r.index("acc_body_f")]
    assert imu.angular_velocity.y == row[r.index("gyro_pitch")]
    assert imu.orientation_covariance[0] == -1.0 and imu.angular_velocity_covariance[0] == 0.0
    acc = deserialize_message(msgs["accel_axle_rear"], endpoints.msg_class("sensor_msgs/msg/Imu"))
    assert acc.linear_acceleration.z == row[r.index("acc_axle_r")]
    assert acc.angular_velocity_covariance[0] == -1.0
    js = deserialize_message(msgs["damper_stroke"],
                             endpoints.msg_class("sensor_msgs/msg/JointState"))
    assert list(js.name) == ["stroke_f", "stroke_r"]
    assert list(js.position) == [row[r.index("stroke_f")], row[r.index("stroke_r")]]


@pytest.mark.parametrize("key", VECTOR_TOPICS)
def test_vector_codec_roundtrip_rclpy_and_rosbags(key):
    from rosbags.typesys import Stores, get_typestore
    c = codec.codec(key)
    values = np.random.default_rng(1).normal(size=c.n)
    data = c.encode(3_000_000_007, values)
    assert data == c.encode(3_000_000_007, values)          # deterministic bytes (zeroed padding)
    assert c.decode(data) == (3_000_000_007, tuple(values))
    msg = deserialize_message(data, c.cls)
    assert list(msg.name) == list(load_contract()[key].names)
    assert np.array_equal(msg.position, values)
    ts = get_typestore(Stores.ROS2_JAZZY)
    rb = ts.deserialize_cdr(data, load_contract()[key].type)
    assert c.decode_msg(rb) == (3_000_000_007, tuple(values))
    # a message serialized by rclpy itself (uninitialised padding) takes the slow path, same result
    assert c.decode(serialize_message(msg)) == (3_000_000_007, tuple(values))


def test_decode_msg_matches_names_not_positions():
    c = codec.codec("current_cmd")
    msg = c.to_msg(5, [0.25, 0.75])
    msg.name, msg.position = ["i_r", "i_f"], [0.75, 0.25]
    assert c.decode_msg(msg) == (5, (0.25, 0.75))
    msg.name = ["i_r", "x"]
    with pytest.raises(ValueError, match="i_f"):
        c.decode_msg(msg)


def test_qos_stamps_and_types():
    con = load_contract()
    sd = endpoints.qos_profile(con["imu_body_front"].qos)
    assert sd.reliability == ReliabilityPolicy.BEST_EFFORT and sd.depth == 5
    rel = endpoints.qos_profile(con["imu_body_front"].qos, reliability="reliable", min_depth=1000)
    assert rel.reliability == ReliabilityPolicy.RELIABLE and rel.depth == 1000
    latched = endpoints.qos_profile(con["segment"].qos)
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert codec.time_to_ns(codec.ns_to_time(12_000_000_123)) == 12_000_000_123
    clock = deserialize_message(codec.clock_cdr(7_500_000_000),
                                endpoints.msg_class("rosgraph_msgs/msg/Clock"))
    assert codec.time_to_ns(clock.clock) == 7_500_000_000
    assert codec.stamp_from_cdr(codec.clock_cdr(42)) == 42
    for t in con.topics.values():
        assert endpoints.msg_class(t.type).__name__ == t.type.split("/")[-1]
        assert codec.has_leading_stamp(t.type) == (t.type != "std_msgs/msg/String")


def test_controller_descriptors_from_params_describe():
    from mr_halfcar_ros.nodes.controller_node import controller_descriptors
    desc = controller_descriptors()
    assert set(desc) == {f for f in ControllerParams.__dataclass_fields__} - {"law_params"}
    for name, meta in describe(ControllerParams).items():
        d = desc[name]
        assert d.description
        if meta["type"] in ("float", float):
            assert d.floating_point_range[0].from_value == meta["lo"]
            assert d.floating_point_range[0].to_value == meta["hi"]
        if meta["type"] in ("int", int):
            assert d.integer_range[0].from_value == meta["lo"]
    assert "mixed_fxlms" in desc["algorithm"].additional_constraints
    assert desc["ideal_sensing"].read_only
