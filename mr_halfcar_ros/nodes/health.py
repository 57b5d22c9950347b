"""Honest diagnostics levels: the thresholds (ROS parameters with descriptors, the same four on
the plant and the controller) and the rule that turns one diagnostics window into a level.

- WARN when an achieved rate is off its target by more than `diag_rate_warn` (a fraction), or
  when missed periods or dropped samples grew by at least `diag_missed_warn` in the last window;
  ERROR beyond `diag_rate_error` / `diag_missed_error`.
- A rate is judged only over a steady window (running at both its ends: the windows in which a
  program starts or ends are partly idle) and only where there is a target (real time; a
  lockstep plant runs as fast as it can).
- The messages name the quantity and the threshold, not the value (the values are in the
  status's key/values), so that mr-halfcar-analyze lists one fault per kind for the segments it
  touches (offline/analyze/faults.py: any status above OK).
"""
from __future__ import annotations

from collections.abc import Mapping

from mr_halfcar_ros.nodes.parameters import Param

TABLE = (
    Param("diag_rate_warn", 0.05, "/diagnostics WARN when an achieved rate is off its target "
          "by more than this fraction (real time, steady windows)", lo=0.0, hi=1.0),
    Param("diag_rate_error", 0.2, "/diagnostics ERROR when an achieved rate is off its target "
          "by more than this fraction", lo=0.0, hi=1.0),
    Param("diag_missed_warn", 1, "/diagnostics WARN when missed periods or dropped samples grew "
          "by at least this many in the last window (1 s)", lo=1, hi=1_000_000),
    Param("diag_missed_error", 100, "/diagnostics ERROR when missed periods or dropped samples "
          "grew by at least this many in the last window (1 s)", lo=1, hi=1_000_000),
)
NAMES = tuple(p.name for p in TABLE)


class Health:
    """One node's levels, window after window; `thresholds` name -> value (TABLE's names)."""

    def __init__(self, thresholds: Mapping[str, float]) -> None:
        self.t = dict(thresholds)
        self.last: dict[str, float] = {}

    def update(self, name: str, value) -> None:
        if name in self.t:
            self.t[name] = value

    def window(self, rates: Mapping[str, tuple[float, float]],
               counters: Mapping[str, int], steady: bool) -> tuple[int, list[str]]:
        """(level, reasons) of a window: `rates` name -> (achieved, target) Hz, `counters`
        name -> running total (its growth since the last window is judged)."""
        level, reasons = 0, []
        if steady:
            for name, (achieved, target) in rates.items():
                off = abs(achieved - target) / target if target > 0 else 0.0
                for lv, key in ((2, "diag_rate_error"), (1, "diag_rate_warn")):
                    if off > self.t[key]:
                        reasons.append(f"{name} off its {target:g} Hz target by more than "
                                       f"{100 * self.t[key]:g} %")
                        level = max(level, lv)
                        break
        for name, total in counters.items():
            grew = total - self.last.get(name, 0)
            self.last[name] = total
            for lv, key in ((2, "diag_missed_error"), (1, "diag_missed_warn")):
                if grew >= self.t[key]:
                    reasons.append(f"{name} grew by {self.t[key]:g} or more in the last window")
                    level = max(level, lv)
                    break
        return level, reasons
