"""Stamp checks (control/stamps.py): backwards and jumping stamps rejected and counted, a wild
stamp never moves what counts as older, a real new clock taken after RESYNC samples; the
scalar gate of the node and the vectorised gate of the batch engine agree on any sequence."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mr_halfcar_ros.control.stamps import RESYNC, ScalarStampGate, StampGate

MS = 1_000_000
JUMP = 500 * MS


def feed(gate, stamps):
    return [gate.check(s) for s in stamps]


def test_one_future_stamp_is_rejected_and_moves_nothing():
    g = ScalarStampGate(JUMP)
    stamps = [k * MS for k in range(10)] + [3600 * 10**9] + [k * MS for k in range(10, 20)]
    ok = feed(g, stamps)
    assert ok == [True] * 10 + [False] + [True] * 10
    assert (g.jumps, g.backwards, g.last) == (1, 0, 19 * MS)


def test_one_far_past_stamp_and_repeats_are_rejected():
    g = ScalarStampGate(JUMP)
    ok = feed(g, [10**12 + k * MS for k in range(5)] + [5 * MS] + [10**12 + 4 * MS]
              + [10**12 + 5 * MS])
    assert ok == [True] * 5 + [False, False, True]
    assert (g.jumps, g.backwards) == (1, 1)


def test_a_restarted_clock_is_taken_after_resync_consistent_samples():
    g = ScalarStampGate(JUMP)
    feed(g, [10**12 + k * MS for k in range(5)])
    ok = feed(g, [k * MS for k in range(6)])           # the plant restarted from t = 0
    assert ok == [False] * (RESYNC - 1) + [True] * (6 - RESYNC + 1)
    assert g.resyncs == 1 and g.jumps == RESYNC - 1


def test_two_wild_stamps_far_apart_never_take_over():
    g = ScalarStampGate(JUMP)
    ok = feed(g, [0, MS, 5 * 10**9, 2 * MS, 9 * 10**9, 3 * MS, 13 * 10**9, 4 * MS])
    assert ok == [True, True, False, True, False, True, False, True]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-2 * 10**9, 2 * 10**9), min_size=1, max_size=60))
def test_the_scalar_and_the_vector_gate_agree(stamps):
    s, v = ScalarStampGate(JUMP), StampGate(2, JUMP)
    for t in stamps:
        a = s.check(t)
        b = v.check(np.array([t, t]))
        assert a == b[0] == b[1]
    assert (s.backwards, s.jumps, s.resyncs) == (v.backwards // 2, v.jumps // 2, v.resyncs // 2)
