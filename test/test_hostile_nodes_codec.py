"""The codecs' CDR templates are built deterministically (issue 16, item 9: "damper_stroke: cannot
locate the field offsets in the CDR template" in about one controller start in 180).

Cause: rclpy's serialize_message() returns the rmw buffer with its padding and, for a JointState,
8 bytes of trailing slack left uninitialised; the sentinel search looked at the whole buffer, so
a stale copy of a sentinel there (a reused allocation) made it appear twice. The search now looks
only at the message's data (padding and slack zeroed from the XCDR1 layout walk)."""
import struct

import pytest
from rclpy.serialization import serialize_message

from mr_halfcar_ros.contract import SENSOR_TOPICS, load_contract
from mr_halfcar_ros.nodes import codec

CON = load_contract()
KEYS = [*SENSOR_TOPICS, "truth", "current_cmd", "segment", "segment_ack"]


def _sentinels(n):
    return [codec._SENTINEL0 * (1.0 + 1e-3 * j) for j in range(n)]


def _layout_offsets(c, msg):
    """The fields' offsets from the layout walk alone (independent of any byte search)."""
    spans = codec._cdr_data_spans(msg)
    if c.vector:                              # position[]: the first 8-byte run of n doubles
        run = next(o for o, n in spans if n == 8 * c.n)
        return [run + 8 * j for j in range(c.n)]
    return None


@pytest.mark.parametrize("key", [k for k in KEYS if CON[k].type.endswith("JointState")])
def test_a_stale_sentinel_in_the_slack_does_not_break_the_template(key):
    c = codec.codec(key)
    msg = c._template_msg()
    sentinels = _sentinels(c.n)
    c._fill(msg, sentinels)
    raw = serialize_message(msg)
    end = max(o + n for o, n in codec._cdr_data_spans(msg))
    # what a reused buffer may hold after the data: a copy of a sentinel of an earlier probe
    stale = raw[:end] + struct.pack("<d", sentinels[0]) + raw[end + 8:]
    assert stale.count(struct.pack("<d", sentinels[0])) == 2     # the old search's failure
    offsets = codec.locate_fields(codec._zero_padding(msg, stale), sentinels, key)
    assert offsets == _layout_offsets(c, msg)


def test_templates_built_thousands_of_times_are_identical():
    """2000 builds of every contract codec from fresh messages, each preceded by serializing a
    message full of sentinels (the stale memory a build may meet): the same template and offsets
    every time, and for the vectors the offsets of the layout walk."""
    first = {k: codec.codec(k) for k in KEYS}
    fmap = codec.field_map()
    junk_cls = codec.codec("damper_stroke").cls
    for i in range(2000):
        junk = junk_cls()
        junk.position = _sentinels(2) * (1 + i % 4)
        serialize_message(junk)
        key = KEYS[i % len(KEYS)]
        c = codec.TopicCodec(CON[key], fmap.get(key))
        ref = first[key]
        assert (c.template, c.offsets) == (ref.template, ref.offsets), key
        if c.vector:
            msg = c._template_msg()
            c._fill(msg, [0.0] * c.n)
            assert list(c.offsets) == _layout_offsets(c, msg)
