"""The plant's schedulers without DDS (nodes/lockstep_scheduler.py and realtime_scheduler.py):
events in, actions out, a fake wall clock. Lockstep: a segment starts after its acknowledgement,
the plant advances past a control instant only with the command stamped for it, falls back after
command_timeout and waits again once commands return; paced on a recorder, it stays within
recorder_lead of its reports. Real time: late ticks catch up to max_catchup, then slip whole
control periods; segments follow one another on one time line."""
import pytest

from mr_halfcar_ros.nodes.lockstep_scheduler import LockstepScheduler
from mr_halfcar_ros.nodes.realtime_scheduler import RealtimeScheduler, timer_lateness
from mr_halfcar_ros.nodes.recorder_pacing import LOOKUP_NS
from mr_halfcar_ros.nodes.scheduler import Currents, Do, State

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


REC_LEAD = 4 * DT                 # pace on a recorder: at most 4 samples past its report
REC_TIMEOUT = 4 * TIMEOUT


REC = "/recorder"                 # the recorder's node name on the graph
REC_ID = "/recorder#a1"           # its name in its reports


def _paced(wall, recorder_present, lead=REC_LEAD):
    """`recorder_present`: a bool, a list (recorder REC while it is not empty), or a set of
    the recorders' names on the graph."""
    def recorders():
        if isinstance(recorder_present, set):
            return frozenset(recorder_present)
        return frozenset({REC}) if recorder_present else frozenset()
    return LockstepScheduler(DT, CE, command_timeout_ns=TIMEOUT, wall=wall,
                             recorder_lead_ns=lead, recorder_timeout_ns=REC_TIMEOUT,
                             recorders=recorders)


def _serve(s, out, until_k=None):
    """Answer every acknowledgement and command the plant waits for, as a controller does,
    until it waits for something else (or reaches global sample `until_k`); returns the
    (k, stamp) of every sample published, from `out` on."""
    published = _published(out)
    while until_k is None or s.k_global < until_k:
        if s.state is State.WAIT_ACK:
            out = s.ack(s.seg_start_ns, s.index)
        elif s.state is State.WAIT_CMD:
            out = s.command(s.wait_stamp)
        else:
            break
        published += _published(out)
    return published


def test_lockstep_paces_on_a_recorder_within_its_lead_across_segments():
    wall = Wall()
    s = _paced(wall, recorder_present=True)
    s.begin([(0, 6), (1, 6)], wait_s=0.0)
    # a recorder present at the start has taken nothing: the program may run 4 samples ahead
    # of it (stamps 0..3), and the control instant at 4 waits for its report
    published = _serve(s, s.kick())
    assert published == [(k, k * DT) for k in range(4)]
    assert s.state is State.WAIT_REC and s.k == 4 and s.n_recorder_waits == 1
    # waiting for the recorder is not waiting for the controller: no fallback, and only the
    # recorder's own timeout ends the wait
    wall.now += 2 * TIMEOUT
    assert s.poll() == [] and not s.degraded and s.state is State.WAIT_REC
    # the recorder has samples 0 and 1: 4 samples past 1, the control instant at 6 waits; it
    # is the first sample of segment 1 (segment-local k 0, stamp 6 dt on the global line)
    published = _serve(s, s.recorded(DT, REC_ID))
    assert published == [(4, 4 * DT), (5, 5 * DT)]
    assert s.state is State.WAIT_REC and s.index == 1 and s.n_recorder_waits == 2
    assert s.recorded(0, REC_ID) == [] and s.recorded_ns == DT      # an older report moves nothing
    # a report that keeps the next instant beyond the lead leaves the plant waiting
    assert s.recorded(DT + DT // 2, REC_ID) == [] and s.state is State.WAIT_REC
    published = _serve(s, s.recorded(3 * DT, REC_ID))
    assert published == [(0, 6 * DT), (1, 7 * DT)] and s.k_global == 8
    assert s.n_timeouts == 0 and s.n_recorder_timeouts == 0


def test_lockstep_runs_on_after_the_recorder_timeout_until_it_reports_again():
    wall = Wall()
    s = _paced(wall, recorder_present=True)
    s.begin([(0, 20)], wait_s=0.0)
    _serve(s, s.kick())
    assert s.state is State.WAIT_REC and s.k == 4
    wall.now += REC_TIMEOUT
    assert s.poll() == []                                      # not more than the timeout yet
    wall.now += 1
    out = s.poll()
    assert out[0].do is Do.WARN
    assert "the recorder(s) present at the start sent no report within 0.2 s" in out[0].text
    assert s.n_recorder_timeouts == 1 and s.recorded_ns is None
    # unpaced: the controller's commands alone move the plant, to global sample 10
    published = _serve(s, out, until_k=10)
    assert published[0] == (4, 4 * DT) and s.k_global == 10 and s.state is State.WAIT_CMD
    # it reports again (it has sample 6): an INFO, and the pacing resumes from that report
    out = s.recorded(6 * DT, REC_ID)
    assert [a.do for a in out] == [Do.INFO] and "reports again" in out[0].text
    published = _serve(s, s.command(s.wait_stamp))
    assert published == [(11, 11 * DT)]          # 10 is the instant just answered; 12 > 6 + 4
    assert s.state is State.WAIT_REC and s.k == 12


def test_lockstep_program_ends_once_the_recorder_has_its_last_sample_or_has_gone():
    wall = Wall()
    present = [True]
    s = _paced(wall, present)
    s.begin([(0, 6)], wait_s=0.0)
    _serve(s, s.kick())
    assert _serve(s, s.recorded(3 * DT, REC_ID)) == [(4, 4 * DT), (5, 5 * DT)]
    # all six samples are out; the end waits for the report of the last one (stamp 5 dt)
    assert s.state is State.WAIT_REC and not s.done and s.n_recorder_waits == 2
    # the timeout counts from the last report that moved: a slow recorder keeps it waiting
    wall.now += REC_TIMEOUT - 1
    assert s.recorded(4 * DT, REC_ID) == [] and s.state is State.WAIT_REC
    wall.now += REC_TIMEOUT - 1
    assert s.poll() == [] and s.state is State.WAIT_REC
    assert _kinds(s.recorded(5 * DT, REC_ID)) == [Do.FINISH] and s.done
    assert s.n_recorder_timeouts == 0
    # a recorder that goes away while the end waits for it: the program ends at the next poll
    s2 = _paced(wall, present)
    s2.begin([(0, 2)], wait_s=0.0)
    _serve(s2, s2.kick())
    assert s2.state is State.WAIT_REC and s2.k_global == 2
    assert s2.poll() == []
    present.clear()
    wall.now += LOOKUP_NS                    # the graph is asked again
    out = s2.poll()
    assert _kinds(out) == [Do.WARN, Do.FINISH]
    assert "the recorder(s) present at the start have gone" in out[0].text
    assert s2.done and s2.n_recorder_timeouts == 1


def test_lockstep_without_a_recorder_runs_free_and_paces_from_a_late_ones_first_report():
    wall = Wall()
    on_graph: set[str] = set()
    s = _paced(wall, on_graph)
    s.begin([(0, 40)], wait_s=0.0)
    published = _serve(s, s.kick(), until_k=10)
    assert published == [(k, k * DT) for k in range(11)] and s.recorded_ns is None
    assert s.n_recorder_waits == 0
    on_graph.add(REC)
    wall.now += LOOKUP_NS                    # the graph is asked again
    published = _serve(s, s.recorded(8 * DT, REC_ID))  # a recorder that joined reports sample 8
    assert published == [(11, 11 * DT), (12, 12 * DT), (13, 13 * DT)]
    assert s.state is State.WAIT_REC and s.k == 14
    # recorder_lead 0: reports are ignored, the plant never waits for a recorder
    off = _paced(wall, recorder_present=True, lead=0)
    off.begin([(0, 40)], wait_s=0.0)
    assert off.recorded(0, REC_ID) == [] and off.recorded_ns is None
    published = _serve(off, off.kick())
    assert len(published) == 40 and off.done and off.n_recorder_waits == 0


def test_lockstep_paces_on_the_slower_of_two_recorders_and_drops_one_that_stalls_or_goes():
    wall = Wall()
    on_graph = {"/rec_a", "/rec_b"}
    s = _paced(wall, on_graph)
    s.begin([(0, 40)], wait_s=0.0)
    _serve(s, s.kick())
    assert s.state is State.WAIT_REC and s.k == 4        # both have taken nothing yet
    # a fast recorder's report does not release the plant while the slow one has nothing
    assert s.recorded(3 * DT, "/rec_a#1") == [] and s.state is State.WAIT_REC
    assert s.recorded_ns == -DT
    published = _serve(s, s.recorded(1 * DT, "/rec_b#2"))   # the slower has 0 and 1: to 5
    assert published == [(4, 4 * DT), (5, 5 * DT)] and s.k == 6
    assert s.recorded_ns == DT and s.state is State.WAIT_REC
    # the slow one stalls: past the timeout it alone is dropped, the plant paces on the other
    wall.now += REC_TIMEOUT + 1
    out = s.poll()
    assert out[0].do is Do.WARN and "the recorder /rec_b#2 sent no report" in out[0].text
    assert "pacing the program on the other recorder(s)" in out[0].text
    assert s.n_recorder_timeouts == 1 and s.recorded_ns == 3 * DT
    published = _serve(s, out)
    assert published == [(6, 6 * DT), (7, 7 * DT)] and s.k == 8   # 8 > 3 + 4: waits on /rec_a
    # the dropped one reports again: back in the pacing, and again the slower
    out = s.recorded(2 * DT, "/rec_b#2")
    assert _kinds(out) == [Do.INFO] and "/rec_b#2 reports again" in out[0].text
    assert s.recorded_ns == 2 * DT and s.state is State.WAIT_REC
    # one of the two leaves the graph while it holds the wait up: dropped at the next poll
    assert s.recorded(7 * DT, "/rec_a#1") == [] and s.state is State.WAIT_REC
    on_graph.discard("/rec_b")
    wall.now += LOOKUP_NS                    # the graph is asked again
    out = s.poll()
    assert out[0].do is Do.WARN and "the recorder /rec_b#2 has gone" in out[0].text
    assert s.recorded_ns == 7 * DT and s.n_recorder_timeouts == 2
    assert _published(out) == [(8, 8 * DT)] and s.state is State.WAIT_CMD


def test_lockstep_ends_on_the_moving_recorder_when_the_other_stalls_at_the_end():
    wall = Wall()
    s = _paced(wall, {"/rec_a", "/rec_b"})
    s.begin([(0, 6)], wait_s=0.0)
    _serve(s, s.kick())
    assert s.recorded(3 * DT, "/rec_a#1") == []
    assert _serve(s, s.recorded(3 * DT, "/rec_b#2")) == [(4, 4 * DT), (5, 5 * DT)]
    assert s.state is State.WAIT_REC and not s.done      # the end waits for stamp 5 dt
    # /rec_a stalls at 3 dt; /rec_b moves, slowly, just inside the timeout
    wall.now += REC_TIMEOUT - 1
    assert s.recorded(4 * DT, "/rec_b#2") == []
    wall.now += 2
    out = s.poll()                       # only the stalled one is dropped
    assert _kinds(out) == [Do.WARN] and "the recorder /rec_a#1 sent no report" in out[0].text
    assert "/rec_b" not in out[0].text and s.recorded_ns == 4 * DT and not s.done
    assert _kinds(s.recorded(5 * DT, "/rec_b#2")) == [Do.FINISH] and s.done
    assert s.n_recorder_timeouts == 1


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


def test_realtime_time_line_starts_at_the_nominal_time_of_the_tick_that_ends_discovery():
    """A timer's ticks run some time after their nominal times (its start + n periods): here the
    one that ends discovery 0.3 ms late, the later ones 0.05, 0.45 or 0.95 ms late. The time line
    starts at that tick's nominal time (`lateness`), so each later tick finds its own period's
    sample due: one each from the segment's first (after the lead of 10 control periods, as the
    plant node has it), stamped on the grid, none skipped, none doubled, nothing slipped.
    Anchored where the tick ran, every tick less late than 0.3 ms found nothing due and the next
    ran two."""
    s = RealtimeScheduler(DT, CE, command_timeout_ns=TIMEOUT, fallback="hold", wall=Wall(),
                          max_catchup=10, lead_periods=10, controller_present=lambda: True,
                          lateness=lambda: 300_000)
    s.begin([(0, 1000)], wait_s=0.0)
    nominal0 = 7 * DT
    assert [a.do for a in s.tick(nominal0 + 300_000)] == [Do.ANNOUNCE]
    lead = 10 * CE
    assert s.seg_start_ns == nominal0 + lead * DT
    s.ack(s.announced_ns, s.index)
    published = []
    for n in range(1, lead + 200):
        out = s.tick(nominal0 + n * DT + (50_000, 450_000, 950_000)[n % 3])
        assert _kinds(out) == ([Do.STEP] if n >= lead else []), (n, out)
        published += _published(out)
    assert published == [(k, nominal0 + (lead + k) * DT) for k in range(200)]
    assert s.n_missed == 0 and s.n_late_starts == 0


def test_timer_lateness_is_the_tick_s_delay_on_its_timer_s_grid():
    # rcl keeps a timer's next call on its grid (start + n periods), skipping the missed ones
    assert timer_lateness(700_000, DT) == 300_000           # 0.3 ms late
    assert timer_lateness(DT, DT) == 0                      # on time
    assert timer_lateness(200_000, DT) == 800_000           # 2.8 periods late: 0.8 on the grid
    assert timer_lateness(None, DT) == 0                    # a canceled timer: no answer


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
