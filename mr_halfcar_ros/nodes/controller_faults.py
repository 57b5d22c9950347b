"""The controller node's faults (nodes/controller_node.py): its sensor watchdog's turns
(nodes/watchdog.py: no sample for `sensor_timeout` -> blind, the fail-safe current on both
dampers every 20 ms and ERROR on /diagnostics, unless the plant's program has simply ended; data
back -> the estimator restarts from it) and the watch on its control law (a law that raised: the
traceback logged once per failure episode, ERROR until it works again; calls longer than the
control period: WARN). Functions of the node, as nodes/controller_status.py, so that
controller_node.py stays about control."""
from __future__ import annotations

import time
from typing import Any


def sensor_watchdog(node: Any) -> None:
    if node.use_sim:
        became, ended = node.watch.check(time.monotonic_ns(), node.now_ns(),
                                         sources=lambda: _sources_present(node))
    else:
        became, ended = node.watch.check(time.monotonic_ns())
    if ended is not None:
        recover(node, 0)
    if became is not None:
        # the last announced segment is over (and the next, if armed, yet to come): the
        # plant's program ended or pauses, not a sensor fault (fail-safe current, no ERROR)
        node.program_ended = segment_over(node)
        if node.program_ended:
            node.get_logger().info(f"the plant's program ended: idle at the fail-safe "
                                   f"current {node.cp.failsafe_current:g} A")
        else:
            node.n_sensor_timeouts += 1
            node.get_logger().error(
                f"{became} for {timeout_text(node)}: commanding the fail-safe current "
                f"{node.cp.failsafe_current:g} A until data returns")
        node.publish_diagnostics()
    if not node.watch.blind:
        return
    i = float(node.cp.failsafe_current)
    node.send_cmd(node.cmd_codec.encode(node.now_ns(), [i, i]))
    if node.program_ended:       # idle after the program: not a fault (failsafe_commands is)
        node.n_idle_cmds += 1
    else:
        node.n_failsafe_cmds += 1


def segment_over(node: Any) -> bool:
    """The last sample of the last announced segment has come (the next, if armed, is yet to
    come)."""
    return (node.seg_end is not None and node.last_stamp is not None
            and node.last_stamp + node.dt_ns >= node.seg_end)


def _sources_present(node: Any) -> bool:
    """A publisher of the controller's inputs is still matched: the plant is there (a paused
    simulation, not a gone one)."""
    subs = [*node.inputs, *(node.stream_in.endpoints if node.stream_in is not None else ())]
    return any(s.get_publisher_count() > 0 for s in subs if hasattr(s, "get_publisher_count"))


def timeout_text(node: Any) -> str:
    if node.watch.reason == "no /clock":
        return f"{node.watch.clock_timeout_ns * 1e-9:g} s (wall, use_sim_time)"
    return f"{node.cp.sensor_timeout:g} s" + (" (sim time)" if node.use_sim else "")


def recover(node: Any, now: int) -> None:
    node.program_ended = False
    node.runtime.estimator.reset()            # stale state: restart from the fresh samples
    node.get_logger().info("sensor data is back: estimator restarted, control resumed")
    node.publish_diagnostics()


def watch_law(node: Any) -> None:
    """A law that raised: its traceback logged once per failure episode and ERROR on
    /diagnostics (the runtime commanded the fail-safe current); its recovery logged too.
    Calls longer than the control period: WARN on /diagnostics. A diverged FxLMS filter
    (reset to zero by the law, MixedFxLMS.weight_resets): a warning per reset."""
    rt = node.runtime
    if rt.weight_resets != node._resets_logged:
        node._resets_logged = rt.weight_resets
        node.get_logger().warning(f"FxLMS filter diverged (non-finite or a tap beyond "
                                  f"{node.cp.fxlms_weight_limit:g}): reset to zero "
                                  f"({node._resets_logged} resets so far)")
    if rt.law_failures != node._law_failures_seen:
        first = node._law_failures_seen == 0 or not node._law_failing
        node._law_failures_seen = rt.law_failures
        if first and rt.law_error is not None:
            node._law_failing = True
            node.get_logger().error(
                f"control law {node.cp.algorithm!r} raised: commanding the fail-safe "
                f"current {node.cp.failsafe_current:g} A until it works again\n"
                f"{rt.law_error.rstrip()}")
            node.publish_diagnostics()
    if node._law_failing and rt.law_error is None:
        node._law_failing = False
        node.get_logger().info(f"control law {node.cp.algorithm!r} works again "
                               f"({rt.law_failures} failed calls so far)")
        node.publish_diagnostics()
    if (rt.slow_calls != node._slow_reported and not node.use_sim
            and time.monotonic_ns() - node._last_diag_wall > 200_000_000):
        node.publish_diagnostics()            # at once, at most 5/s
