"""Diagnostics of the nodes: period and latency statistics over a reporting window and the
diagnostic_msgs/DiagnosticArray they are published in (one DiagnosticStatus per node, REP-107
levels: 0 OK, 1 WARN, 2 ERROR)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from mr_halfcar_ros.nodes.codec import ns_to_time


class Stats:
    """Samples of one quantity (e.g. a period or a latency, ns) over a diagnostics window: the
    first `capacity`, then each new one over the oldest. A Python list, not an array: `add`
    runs for every message (~40 ns a store against ~100 ns into an ndarray), `values` once a
    report."""

    def __init__(self, capacity: int = 8192) -> None:
        self.buf: list[float] = [0.0] * capacity
        self.capacity = capacity
        self.n = 0

    def add(self, value: float) -> None:
        n = self.n
        self.buf[n % self.capacity] = value
        self.n = n + 1

    def values(self) -> np.ndarray:
        return np.array(self.buf[:min(self.n, self.capacity)], dtype=float)

    def pct(self, q: float) -> float:
        v = self.values()
        return float(np.percentile(v, q)) if v.size else math.nan

    def reset(self) -> None:
        self.n = 0


class PeriodStats:
    """Event times (ns) -> achieved rate and period jitter (|period - nominal|) over a window."""

    def __init__(self, nominal_s: float) -> None:
        self.nominal_ns = nominal_s * 1e9
        self.periods = Stats()
        self.last: int | None = None
        self.count = 0
        self.window_start: int | None = None

    def tick(self, t_ns: int) -> None:
        if self.last is not None:
            self.periods.add(t_ns - self.last)
        if self.window_start is None:
            self.window_start = t_ns
        self.last = t_ns
        self.count += 1

    def summary(self, now_ns: int) -> dict[str, float]:
        p = self.periods.values()
        span = (now_ns - self.window_start) if self.window_start is not None else 0
        rate = self.count / (span * 1e-9) if span > 0 else 0.0
        jitter = np.abs(p - self.nominal_ns) if p.size else p
        out = {"rate_hz": rate,
               "period_p50_ms": float(np.percentile(p, 50)) * 1e-6 if p.size else math.nan,
               "period_p99_ms": float(np.percentile(p, 99)) * 1e-6 if p.size else math.nan,
               "period_max_ms": float(p.max()) * 1e-6 if p.size else math.nan,
               "jitter_p99_ms": float(np.percentile(jitter, 99)) * 1e-6 if p.size else math.nan}
        self.periods.reset()
        self.count = 0
        self.window_start = now_ns
        return out


def latency_summary(stats: Stats, prefix: str) -> dict[str, float]:
    v = stats.values()
    out = {f"{prefix}_p50_ms": float(np.percentile(v, 50)) * 1e-6 if v.size else math.nan,
           f"{prefix}_p99_ms": float(np.percentile(v, 99)) * 1e-6 if v.size else math.nan,
           f"{prefix}_max_ms": float(v.max()) * 1e-6 if v.size else math.nan}
    stats.reset()
    return out


def diagnostic_array(stamp_ns_: int, name: str, hardware_id: str, level: int, message: str,
                     values: dict[str, Any]):
    """A DiagnosticArray with one DiagnosticStatus (level 0 OK, 1 WARN, 2 ERROR)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_time(stamp_ns_)
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                          hardware_id=hardware_id)
    st.values = [KeyValue(key=k, value=_fmt_value(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


def _fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.6g}"
    return str(v)
