"""nodes/endpoints.py's `raw_publish`, the nodes' per-sample send: a reader receives exactly the
bytes sent, as through `Publisher.publish`, in order; after the publisher is destroyed a send
raises rcl's error instead of reaching a freed writer."""
import time

import pytest
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec, endpoints


def _spin_until(ex, done, what, bound_s=20.0):
    end = time.monotonic() + bound_s           # a bound, not the synchronisation
    while not done():
        assert time.monotonic() < end, what
        ex.spin_once(timeout_sec=0.01)


def test_raw_publish_delivers_the_bytes_publish_would(ros_context, graph):
    node = graph(Node("raw_publish_probe", context=ros_context))
    pub = endpoints.publisher(node, "current_cmd", min_depth=100)
    got: list[bytes] = []
    t = load_contract()["current_cmd"]
    node.create_subscription(endpoints.msg_class(t.type), t.name, got.append,
                             endpoints.qos_profile(t.qos, min_depth=100), raw=True)
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(node)
    _spin_until(ex, lambda: pub.get_subscription_count() == 1, "the reader never matched")
    c = codec.codec("current_cmd")
    sent = [c.encode(1_000_000 * k + 7, [0.25 * k, 2.0 - 0.25 * k]) for k in range(8)]
    send = endpoints.raw_publish(pub)
    for data in sent[:4]:
        send(data)
    for data in sent[4:]:
        pub.publish(data)                       # rclpy's public path, for comparison
    _spin_until(ex, lambda: len(got) >= len(sent), f"{len(got)} of {len(sent)} received")
    assert got == sent
    assert [c.decode(d)[0] for d in got] == [1_000_000 * k + 7 for k in range(8)]

    node.destroy_publisher(pub)
    with pytest.raises(Exception, match="publisher pointer is invalid") as err:
        send(sent[0])
    assert type(err.value).__name__ == "RCLError"
