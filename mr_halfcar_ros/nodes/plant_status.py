"""The plant's DiagnosticStatus: its key/values and its level (REP-107: 0 OK, 1 WARN,
2 ERROR), from its scheduler's counters (nodes/lockstep_scheduler.py, realtime_scheduler.py),
its step statistics, its QoS watch and its health thresholds (nodes/health.py). A function of
the node, as nodes/controller_status.py is for the controller, so that plant_node.py stays
about the plant."""
from __future__ import annotations

from typing import Any

from mr_halfcar_ros.nodes.diagnostics import latency_summary


def plant_status(node: Any, now: int) -> tuple[int, str, dict[str, Any]]:
    """(level, message, values) of one diagnostics window ending at wall time `now` (ns)."""
    s = node.step_stats.summary(now)
    sched = node.sched
    vals = {"node": node.get_fully_qualified_name(), "mode": node.mode,
            "state": sched.state.value, "segment": sched.index,
            "plant_time_s": sched.k_global * node.dt,
            "steps": sched.k_global,
            "step_rate_hz": s["rate_hz"],
            "realtime_factor": s["rate_hz"] * node.dt,
            "period_p50_ms": s["period_p50_ms"], "period_p99_ms": s["period_p99_ms"],
            "period_max_ms": s["period_max_ms"],
            "period_jitter_p99_ms": s["jitter_p99_ms"],
            **latency_summary(node.cmd_latency_run if node.done else node.cmd_latency,
                              "command_latency"),
            "commands": node.n_cmds,
            "command_timeouts": sched.n_timeouts,
            "missed_periods": getattr(sched, "n_missed", 0),
            "late_commands": getattr(sched, "n_late", 0),
            "late_segment_starts": getattr(sched, "n_late_starts", 0),
            "recorder_waits": getattr(sched, "n_recorder_waits", 0),
            "recorder_timeouts": getattr(sched, "n_recorder_timeouts", 0),
            "recorder_reports_refused": (sched.pacing.refused if hasattr(sched, "pacing")
                                         else 0),
            "clipped_commands": int(node.sim.clipped.sum()),
            "invalid_commands": node.n_invalid_cmds,
            "command_publishers": node.sub_cmd.get_publisher_count(),
            **node.invalid_input.values(),
            "fallback_active": node.fallback_active,
            "published_samples": node.published["sensors"],
            "incompatible_qos": bool(node.qos_watch.incompatible)}
    running = sched.state.value == "run" and not node.lockstep
    level, reasons = node.health.window({"step rate": (s["rate_hz"], 1.0 / node.dt)},
                                        {"missed_periods": vals["missed_periods"]},
                                        running and node._was_running)
    node._was_running = running
    if node.fallback_active:
        level, reasons = max(level, 1), ["fallback active", *reasons]
    if node.qos_watch.incompatible:
        level, reasons = 2, [node.qos_watch.summary()]
    return level, "; ".join(reasons) or "ok", vals
