"""rosbags' CDR deserializer, message by message: the slow decoder, and the fast one's check of
its template and its fallback for messages of another layout."""
from __future__ import annotations

import functools
import struct

import numpy as np

from .errors import BagError

JOINT_STATE = "sensor_msgs/msg/JointState"


def deserialize_cdr(typestore, raw: bytes, typename: str):
    """rosbags' CDR deserializer, tolerant of bytes after the end of the message.

    ``Typestore.deserialize_cdr`` rejects a message followed by more than 3 bytes; rclpy with
    rmw_fastrtps (Jazzy) produces messages with trailing bytes beyond that (e.g. JointState: 8),
    which rclpy itself reads fine. This runs the same generated deserializer and only requires
    that the message fits in `raw`."""
    from rosbags.serde import SerdeError
    if len(raw) < 4 or bytes(raw[:2]) not in (b"\x00\x00", b"\x00\x01"):
        raise SerdeError("Invalid or unsupported CDR encapsulation.")
    msgdef = typestore.get_msgdef(typename)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    try:
        message, pos = func(memoryview(raw)[4:], 0, msgdef.cls, typestore)
    except (struct.error, UnicodeDecodeError, ValueError, IndexError) as exc:
        raise SerdeError(f"Could not deserialize {typename!r}: {exc}") from exc
    if pos + 4 > len(raw):
        raise SerdeError(f"CDR message too short for {typename!r}.")
    return message


@functools.cache
def typestore():
    """rosbags' ROS 2 Jazzy type store (built once)."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def deserialize_joint_state(raw: bytes, store=None) -> tuple[int, tuple[str, ...], np.ndarray]:
    """(header stamp ns, names, positions) of one serialized JointState."""
    try:
        msg = deserialize_cdr(store or typestore(), raw, JOINT_STATE)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds on bad bytes
        raise BagError(f"undecodable JointState message ({type(exc).__name__}: {exc})") from None
    st = msg.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec), tuple(msg.name),
            np.asarray(msg.position, dtype=np.float64))
