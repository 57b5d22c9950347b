"""The plant's schedulers without DDS (nodes/scheduler.py): events in, actions out, a fake wall
clock. Lockstep: a segment starts after its acknowledgement, the plant advances past a control
instant only with the command stamped for it, falls back after command_timeout and waits again
once commands return. Real time: late ticks catch up to max_catchup, then slip whole control
periods; segments follow one another on one time line."""
import pytest

from mr_halfcar_ros.nodes.scheduler import (
    Currents,
    Do,
    LockstepScheduler,
    RealtimeScheduler,
    State,
)

DT = 1_000_000          # 1 kHz
CE = 2                  # control every second sample
TIMEOUT = 50_000_000    # 50 ms


class Wall:
    """A wall clock the test moves by hand."""

    def __init__(self):
        self.now = 0

    def __call__(self):
        return self.now


def _lockstep(wall, present=True):
    return LockstepScheduler(DT, CE, command_timeout_ns=TIMEOUT, fallback="failsafe", wall=wall,
                             controller_present=lambda: present)


def _kinds(actions):
    return [a.do for a in actions]


def _published(actions):
    """(k, stamp) of every sample published: PUBLISH, and STEP (publish, then advance)."""
    return [(a.k, a.stamp) for a in actions if a.do is Do.PUBLISH or a.do is Do.STEP]


def _advanced(actions):
    return [a.currents for a in actions if a.do is Do.ADVANCE or a.do is Do.STEP]


def test_lockstep_waits_for_the_ack_then_for_each_command_stamped_for_its_sample():
    wall = Wall()
    s = _lockstep(wall)
    assert _kinds(s.begin([(7, 4)], wait_s=1.0)) == [Do.KICK]
    out = s.kick()
    assert [(a.do, a.segment, a.stamp) for a in out] == [(Do.ANNOUNCE, 0, 0)]
    assert s.state is State.WAIT_ACK
    assert s.ack(0, 6) == [] and s.ack(5, 7) == []           # another segment / another start
    out = s.ack(0, 7)
    assert _published(out) == [(0, 0)] and _advanced(out) == []
    assert s.state is State.WAIT_CMD and s.wait_stamp == 0
    # a command for another stamp does not advance the plant past the control instant
    assert s.command(DT) == [] and s.state is State.WAIT_CMD and s.n_late == 1
    assert s.k == 0 and s.poll() == []                         # no timeout yet
    out = s.command(0)
    # past the control instant with its command; sample 1 and its period as one STEP (no wait
    # between them); sample 2 alone, a control instant that waits for its command
    assert _kinds(out) == [Do.ADVANCE, Do.STEP, Do.PUBLISH]
    assert _advanced(out) == [Currents.COMMAND, Currents.HOLD]
    assert _published(out) == [(1, DT), (2, 2 * DT)]
    assert s.state is State.WAIT_CMD and s.wait_stamp == 2 * DT
    out = s.command(2 * DT)
    assert _published(out) == [(3, 3 * DT)]
    assert _kinds(out) == [Do.ADVANCE, Do.STEP, Do.END_SEGMENT, Do.FINISH]
    assert s.done and s.k_global == 4 and s.n_timeouts == 0


def test_lockstep_falls_back_after_command_timeout_and_waits_again_when_commands_return():
    wall = Wall()
    s = _lockstep(wall)
    s.begin([(0, 10)], wait_s=0.0)
    s.kick()
    s.ack(0, 0)
    assert s.state is State.WAIT_CMD
    wall.now += TIMEOUT                                         # not more than the timeout yet
    assert s.poll() == []
    wall.now += 1
    out = s.poll()
    assert out[0].do is Do.WARN and "fallback 'failsafe'" in out[0].text
    assert s.degraded and s.n_timeouts == 1
    # degraded: the fallback for sample 0, then one step per executor turn
    assert _advanced(out) == [Currents.FALLBACK, Currents.HOLD] and _kinds(out)[-1] is Do.KICK
    assert _published(out) == [(1, DT)]
    out = s.kick()
    assert _published(out) == [(2, 2 * DT)] and _advanced(out) == [Currents.FALLBACK]
    # the controller is back (its command is for an old stamp): wait for each command again
    out = s.command(0)
    assert not s.degraded and out[0].do is Do.INFO
    out = s.kick()
    assert _published(out) == [(3, 3 * DT), (4, 4 * DT)] and s.state is State.WAIT_CMD
    assert _advanced(out) == [Currents.HOLD]
    assert _advanced(s.command(4 * DT))[0] is Currents.COMMAND


def test_lockstep_ack_timeout_starts_the_segment_anyway():
    wall = Wall()
    s = _lockstep(wall)
    s.begin([(3, 4)], wait_s=0.0)
    s.kick()
    wall.now += TIMEOUT + 1
    out = s.poll()
    assert out[0].do is Do.WARN and "segment 3 anyway" in out[0].text
    assert _published(out) == [(0, 0)] and s.state is State.WAIT_CMD


def test_lockstep_discovery_waits_for_a_controller_until_its_deadline():
    wall = Wall()
    present = []
    s = LockstepScheduler(DT, CE, command_timeout_ns=TIMEOUT, wall=wall,
                          controller_present=lambda: bool(present))
    out = s.begin([(0, 4)], wait_s=2.0)
    assert _kinds(out) == [Do.INFO, Do.KICK] and "waiting up to 2.0 s" in out[0].text
    assert s.kick() == [] and s.poll() == [] and s.state is State.DISCOVERY
    present.append(True)
    assert _kinds(s.poll()) == [Do.ANNOUNCE]
    s2 = LockstepScheduler(DT, CE, command_timeout_ns=TIMEOUT, wall=wall,
                           controller_present=lambda: False)
    s2.begin([(0, 4)], wait_s=2.0)
    wall.now += 2_000_000_000
    out = s2.poll()
    assert _kinds(out) == [Do.WARN, Do.ANNOUNCE] and "starting anyway" in out[0].text


def test_segments_start_from_rest_on_one_time_line():
    wall = Wall()
    s = _lockstep(wall)
    s.begin([(0, 2), (1, 4)], wait_s=0.0)
    s.kick()
    s.ack(0, 0)
    out = s.command(0)
    # sample 1, end of segment 0, announcement of segment 1 at the next global sample time
    assert [(a.do, a.segment) for a in out if a.do in (Do.END_SEGMENT, Do.ANNOUNCE)] == [
        (Do.END_SEGMENT, 0), (Do.ANNOUNCE, 1)]
    assert [a.stamp for a in out if a.do is Do.ANNOUNCE] == [2 * DT]
    assert s.index == 1 and s.k == 0 and s.state is State.WAIT_ACK
    out = s.ack(2 * DT, 1)
    assert _published(out) == [(0, 2 * DT)]                    # segment-local k, global stamp


def test_stop_finishes_once():
    s = _lockstep(Wall())
    s.begin([(0, 4)], wait_s=0.0)
    assert _kinds(s.stop()) == [Do.INFO, Do.FINISH] and s.done
    assert s.stop() == []


def test_begin_refuses_an_empty_program():
    with pytest.raises(ValueError, match="at least one segment"):
        _lockstep(Wall()).begin([], wait_s=0.0)


def _realtime(wall, max_catchup=3):
    return RealtimeScheduler(DT, CE, command_timeout_ns=TIMEOUT, fallback="hold", wall=wall,
                             max_catchup=max_catchup, controller_present=lambda: True)


def test_realtime_catches_up_late_ticks_then_slips_whole_control_periods():
    wall = Wall()
    s = _realtime(wall)
    s.begin([(0, 100)], wait_s=0.0)
    t0 = 5 * DT
    out = s.tick(t0)                                # announced one period before sample 0
    assert [(a.do, a.stamp) for a in out] == [(Do.ANNOUNCE, t0)] and s.state is State.RUN
    assert _published(s.tick(t0)) == [(0, t0)]
    assert _published(s.tick(t0 + DT)) == [(1, t0 + DT)]
    # two periods late: both due samples at once (within max_catchup = 3), each one STEP
    # (its sample published, then its period; no command has come: the plant holds its own)
    out = s.tick(t0 + 3 * DT)
    assert _kinds(out) == [Do.STEP, Do.STEP] and _advanced(out) == [Currents.HOLD] * 2
    assert _published(out) == [(2, t0 + 2 * DT), (3, t0 + 3 * DT)]
    assert s.n_missed == 0
    # eight periods late: three catch up, the other five due ones slip, rounded up to whole
    # control periods (6), so that the next control instant stays on the control grid
    out = s.tick(t0 + 11 * DT)
    assert _published(out) == [(4, t0 + 4 * DT), (5, t0 + 5 * DT), (6, t0 + 6 * DT)]
    assert s.n_missed == 6
    assert _published(s.tick(t0 + 13 * DT)) == [(7, t0 + 13 * DT)]
    assert (13 - 7) % CE == 0


def test_realtime_fallback_after_command_timeout_until_commands_resume():
    wall = Wall()
    s = _realtime(wall)
    s.begin([(0, 100)], wait_s=0.0)
    s.tick(0)
    assert _advanced(s.tick(0)) == [Currents.COMMAND]
    wall.now += TIMEOUT + 1                           # nothing since the segment started
    out = s.poll()
    assert _kinds(out) == [Do.WARN, Do.FALLBACK] and s.fallback_active and s.n_timeouts == 1
    assert s.poll() == []                               # once
    assert _advanced(s.tick(DT)) == [Currents.FALLBACK]
    out = s.command()
    assert _kinds(out) == [Do.INFO] and not s.fallback_active
    assert _advanced(s.tick(2 * DT)) == [Currents.COMMAND]
    wall.now += TIMEOUT
    assert s.poll() == []                               # the command just now counts


def test_realtime_applies_the_latest_command_once_after_it_comes_and_at_each_segment_start():
    s = _realtime(Wall(), max_catchup=10)
    s.begin([(0, 4), (1, 4)], wait_s=0.0)
    s.tick(0)                                       # announced
    assert _advanced(s.tick(0)) == [Currents.COMMAND]   # the first period: the held command
    assert _advanced(s.tick(DT)) == [Currents.HOLD]     # nothing new
    assert s.command() == []
    # a command between periods: the next period applies it, the ones after hold it; sample 3
    # ends segment 0, and segment 1 (no lead here) starts at once
    out = s.tick(3 * DT)
    assert [(a.do, a.currents) for a in out] == [
        (Do.STEP, Currents.COMMAND), (Do.STEP, Currents.HOLD), (Do.END_SEGMENT, None),
        (Do.ANNOUNCE, None)]
    # segment 1's reset plant gets the held command at its first period, with no new one
    assert _advanced(s.tick(5 * DT)) == [Currents.COMMAND, Currents.HOLD]


def test_realtime_program_runs_segment_after_segment_and_finishes():
    s = _realtime(Wall(), max_catchup=10)
    s.begin([(0, 2), (1, 2)], wait_s=0.0)
    s.tick(0)
    out = s.tick(3 * DT)
    assert _published(out) == [(0, 0), (1, DT), (0, 2 * DT), (1, 3 * DT)]
    assert [(a.do, a.segment) for a in out
            if a.do not in (Do.PUBLISH, Do.ADVANCE, Do.STEP)] == [
        (Do.END_SEGMENT, 0), (Do.ANNOUNCE, 1), (Do.END_SEGMENT, 1), (Do.FINISH, -1)]
    assert s.done and s.tick(10 * DT) == []
