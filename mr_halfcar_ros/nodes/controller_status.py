"""The controller's DiagnosticStatus: its key/values and its level (REP-107: 0 OK, 1 WARN,
2 ERROR), from the node's counters, its sensor watchdog, its QoS watch and its health thresholds
(nodes/health.py). A function of the node, so that controller_node.py stays about control."""
from __future__ import annotations

from typing import Any

from mr_halfcar_ros.nodes.controller_faults import segment_over, timeout_text
from mr_halfcar_ros.nodes.diagnostics import latency_summary


def controller_status(node, now: int) -> tuple[int, str, dict[str, Any]]:
    """(level, message, values) of one diagnostics window ending at wall time `now` (ns)."""
    n = node
    s = n.sample_stats.summary(now)
    cs = n.cmd_stats.summary(now)
    blind = n.watch.blind
    vals = {"node": n.get_fully_qualified_name(), "algorithm": n.cp.algorithm,
            "ideal_sensing": n.ideal, "trigger": n.trigger,
            "segment": n.seg_index,
            "sample_rate_hz": s["rate_hz"], "command_rate_hz": cs["rate_hz"],
            "command_period_p99_ms": cs["period_p99_ms"],
            "command_period_jitter_p99_ms": cs["jitter_p99_ms"],
            **latency_summary(n.lat_stamp, "stamp_to_command_latency"),
            **latency_summary(n.lat_proc, "processing_latency"),
            "samples": n.n_samples, "commands": n.n_cmds,
            "dropped_samples": n.n_dropped,
            "missed_periods": n.n_missed_periods,
            "saturated_commands": n.n_saturated,
            "rejected_samples": n.runtime.rejected,
            "unsafe_outputs": n.runtime.unsafe_outputs,
            "fxlms_weight_resets": n.runtime.weight_resets,
            "invalid_messages": n.n_invalid_msgs,
            "stamp_backwards": sum(g.backwards for g in n.stamp_gates.values()),
            "stamp_jumps": sum(g.jumps for g in n.stamp_gates.values()),
            "sensor_timeouts": n.n_sensor_timeouts,
            "sensor_timeout_active": blind and not n.program_ended,
            "program_ended": blind and n.program_ended,
            "simulation_paused": n.watch.paused(now),
            "blind_failsafe_commands": n.runtime.blind_commands,
            "all_samples_rejected": bool(n.runtime.blind.any()),
            "failsafe_commands": n.n_failsafe_cmds,
            "idle_commands": n.n_idle_cmds,
            "late_segment_announcements": n.n_late_segments,
            "new_programs": getattr(n, "n_new_programs", 0),
            **(n.invalid_input.values() if hasattr(n, "invalid_input") else {}),
            "incompatible_qos": bool(n.qos_watch.incompatible),
            "law_failures": n.runtime.law_failures,
            "law_failing": n._law_failing,
            "slow_law_calls": n.runtime.slow_calls,
            "law_call_max_ms": n.runtime.call_max_ns / 1e6}
    slow = n.runtime.slow_calls - n._slow_reported
    n._slow_reported = n.runtime.slow_calls
    # a rate has a target in real time only, and is judged over windows running at both ends
    steady = s["rate_hz"] > 0 and n._was_steady and not n.use_sim
    n._was_steady = s["rate_hz"] > 0 and not blind
    level, reasons = n.health.window(
        {"sample rate": (s["rate_hz"], 1.0 / n.mp.timing.dt),
         "command rate": (cs["rate_hz"], n.mp.timing.control_rate_hz)},
        {"dropped_samples": n.n_dropped, "missed_periods": n.n_missed_periods}, steady)
    if slow > 0 and not n.use_sim:          # lockstep: the plant waits, wall time is moot
        level = max(level, 1)
        reasons = [f"{slow} control law call(s) longer than the control period "
                   f"{n.runtime.period_ns / 1e6:g} ms (longest "
                   f"{n.runtime.call_max_ns / 1e6:.3f} ms)", *reasons]
    if n.stream_in is not None:             # per-sensor health (nodes/stream_input.py)
        s_level, s_msg, s_vals = n.stream_in.status()
        vals |= s_vals
        if s_level:
            level, reasons = max(level, s_level), [s_msg, *reasons]
    msg = "; ".join(reasons) or "ok"
    if n.qos_watch.incompatible:
        level, msg = 2, n.qos_watch.summary()
    elif blind and n.program_ended:
        level, msg = 0, f"program ended: idle at the fail-safe current {n.cp.failsafe_current:g} A"
    elif blind or n.runtime.blind.any():
        level, msg = 2, (f"{n.watch.reason or 'no plausible sensor data'} for more than "
                         f"{timeout_text(n)}: fail-safe current {n.cp.failsafe_current:g} A")
    elif n._law_failing:
        last = (n.runtime.law_error or "").rstrip().splitlines()[-1:] or [""]
        level, msg = 2, (f"control law {n.cp.algorithm!r} raised ({last[0]}): fail-safe "
                         f"current {n.cp.failsafe_current:g} A")
    elif n.n_samples == 0:
        level, msg = 1, "no sensor data yet"
    elif n.watch.paused(now):
        if segment_over(n) and not n.seg_starts:      # and no next segment is armed
            level, msg = 0, "program ended: the simulation stands still"
        else:
            level, msg = max(level, 1), (
                f"simulation paused: no /clock and no sample for more than "
                f"{n.watch.clock_timeout_ns * 1e-9:g} s (wall; the lockstep plant waits, e.g. "
                f"for a recorder, or has stopped)")
    return level, msg, vals
