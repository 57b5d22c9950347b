"""TopicCodec.encode packs a message in one struct call (issue 15: Python work per
message); the bytes must be those of the template with the stamp and the values patched in at
the offsets found by the sentinel probe, for every topic the codecs serve."""
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import codec

KEYS = list(SENSOR_TOPICS) + [k for k, t in load_contract().topics.items()
                              if t.type == "sensor_msgs/msg/JointState"]


def _patched(c: codec.TopicCodec, stamp: int, values) -> bytes:
    buf = bytearray(c.template)
    struct.pack_into("<iI", buf, 4, *divmod(stamp, 1_000_000_000))
    for o, v in zip(c.offsets, values):
        struct.pack_into("<d", buf, o, float(v))
    return bytes(buf)


@pytest.mark.parametrize("key", KEYS)
def test_encode_equals_the_patched_template(key):
    c = codec.codec(key)
    rng = np.random.default_rng(7)
    for stamp in (0, 1, 999_999_999, 1_000_000_000, 1_797_331_809_557_497_456):
        values = rng.normal(size=c.n)
        for given in (values, values.tolist()):
            data = c.encode(stamp, given)
            assert data == _patched(c, stamp, values)
            assert len(data) == c.size and c.fast(data)
            assert c.decode(data) == (stamp, tuple(values.tolist()))
    msg = deserialize_message(c.encode(5, np.arange(c.n, dtype=float)), c.cls)
    assert codec.stamp_ns(msg) == 5


def test_row_encoders_give_each_sensor_topics_encode_of_its_part_of_the_row():
    # the plant's path: one readings row (SensorReadings order), the stamp split once, each
    # topic's message packed from its entries of the row (one or two values spelled out:
    # imu_body_front's two fields lie apart in the Imu layout, damper_stroke's side by side);
    # two-value messages and a truth vector (the general path) picked in reverse from a
    # longer row
    sc = codec.SensorCodec()
    rng = np.random.default_rng(11)
    for stamp in (0, 999_999_999, 1_797_331_809_557_497_456):
        row = rng.normal(size=7).tolist()
        sec, nsec = divmod(stamp, 1_000_000_000)
        for key in SENSOR_TOPICS:
            c, index = sc.codecs[key], sc.index[key]
            want = c.encode(stamp, [row[i] for i in index])
            assert c.row_encoder(index)(sec, nsec, row) == want == sc.encode(stamp, row)[key]
        truth = codec.codec("truth")
        wide = rng.normal(size=truth.n + 3).tolist()
        index = list(range(truth.n + 2, 2, -1))[:truth.n]
        assert (truth.row_encoder(index)(sec, nsec, wide)
                == truth.encode(stamp, [wide[i] for i in index]))
        for key in ("imu_body_front", "damper_stroke", "current_cmd"):
            c = codec.codec(key)
            assert (c.row_encoder([7, 2])(sec, nsec, wide)
                    == c.encode(stamp, [wide[7], wide[2]]))
