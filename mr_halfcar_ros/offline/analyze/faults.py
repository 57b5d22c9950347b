"""Faults seen while a bag was recorded, attributed to the segments they touch: what the nodes
reported on /diagnostics (diagnostic_msgs/DiagnosticArray: a status above OK, a fault counter
that grew, a fault flag that is true) and current commands outside the damper's range
[0, i_max] (the plant clips them, so the run was not the controller's)."""
from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mr_halfcar_ros.contract import namespace_of
from mr_halfcar_ros.offline.analyze.segments import Segment
from mr_halfcar_ros.offline.analyze.timeline import Timeline
from mr_halfcar_ros.offline.bagio import Bag


@dataclass
class Fault:
    source: str            # e.g. "/diagnostics controller" or "current_cmd"
    what: str
    segments: list[int]


# keys of diagnostics values that count faults (whole words of the key): a non-zero increase,
# or "true", during a segment is reported for that segment. Not "saturated": a semi-active
# command at 0 A or i_max is normal operation, not a fault.
_FAULT_WORDS = {"clip", "clips", "clipped", "clipping", "miss", "missed", "misses", "overrun",
                "overruns", "fallback", "fallbacks", "drop", "drops", "dropped", "late", "timeout",
                "timeouts", "lost", "error", "errors", "fault", "faults", "stale", "skipped",
                "nan", "invalid", "rejected", "resets", "unsafe", "failsafe"}
# diagnostic_msgs/DiagnosticStatus levels
_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def _fault_key(key: str) -> bool:
    return any(tok in _FAULT_WORDS for tok in re.split(r"[^a-z0-9]+", key.lower()) if tok)


def _level(v: Any) -> int:
    """A status level, given as a byte (rosbags) or an int."""
    if isinstance(v, (bytes, bytearray)):
        return v[0] if v else 0
    return int(v)


def diagnostic_faults(bag: Bag, topic: str, tl: Timeline,
                      namespace: str | None = None) -> list[Fault]:
    """Faults reported on /diagnostics: any status above OK, any fault counter that grew (or a
    fault flag that is true), attributed to the segments overlapping the interval since the
    previous diagnostics message of the same status. A status logged before the program (at or
    before the first segment's start, Timeline.before_program) touches no segment: its
    counters are where the next status counts from. With `namespace` (the bag's car), a status
    whose "node" value is in another namespace is another car's (/diagnostics is global: a
    recorder records every car's) and is left out."""
    if topic not in bag.topics:
        return []
    faults: dict[tuple[str, str], Fault] = {}
    last: dict[tuple[str, str], float] = {}
    prev_t: dict[str, int] = {}
    for t_log, msg in bag.read_messages(topic):
        t = tl.sample_time(t_log)
        early = tl.before_program(t)
        for st in getattr(msg, "status", []):
            if namespace is not None and _other_car(st, namespace):
                continue
            name = str(st.name)
            level = _level(st.level)
            segs = [] if early else tl.overlapping(prev_t.get(name, -(2 ** 62)), t)
            prev_t[name] = t
            if level >= 1:
                key = (name, f"level {_LEVELS.get(level, level)}: {st.message}")
                f = faults.setdefault(key, Fault(f"/diagnostics {name}", key[1], []))
                f.segments += [s for s in segs if s not in f.segments]
            for kv in st.values:
                k, v = str(kv.key), str(kv.value).strip()
                if not _fault_key(k):
                    continue
                if v.lower() in ("true", "yes"):
                    inc = 1.0
                else:
                    try:
                        x = float(v)
                    except ValueError:
                        continue
                    if not math.isfinite(x):
                        continue
                    before = last.get((name, k), 0.0)
                    inc = x - before if x >= before else x        # a counter, or a reset one
                    last[(name, k)] = x
                if inc > 0:
                    f = faults.setdefault((name, k), Fault(f"/diagnostics {name}", k, []))
                    f.segments += [s for s in segs if s not in f.segments]
    out = []
    for (name, k), f in faults.items():
        if (name, k) in last:
            f.what = f"{k} = {last[(name, k)]:g} at the end of the recording"
        elif not f.what.startswith("level"):
            f.what = f"{k} was true"
        out.append(f)
    return out


def _other_car(st: Any, namespace: str) -> bool:
    node = next((str(kv.value) for kv in st.values if str(kv.key) == "node"), None)
    return node is not None and namespace_of(node) != namespace


def command_faults(bag: Bag, topic: str, names: Sequence[str] | None, i_max: float, tl: Timeline,
                   slow: bool = False) -> list[Fault]:
    """Current commands outside [0, i_max] A or not finite, as one fault (none if the bag has
    no command topic or every command was in range)."""
    if topic not in bag.topics:
        return []
    cmd = bag.read_vectors(topic, names, slow=slow)
    v = cmd.values
    bad = ~np.isfinite(v) | (v < 0.0) | (v > i_max)
    rows = np.flatnonzero(bad.any(axis=1))
    if not rows.size:
        return []
    segs = sorted({i for r in rows for i in tl.overlapping(int(cmd.stamp[r]) - 1,
                                                           int(cmd.stamp[r]))})
    return [Fault(topic, f"{int(bad.sum())} current commands outside [0, {i_max:g}] A or not "
                         f"finite (the plant clips them)", segs)]


def attach(faults: list[Fault], segments: list[Segment]) -> None:
    """Note each fault on the segments it touched."""
    for f in faults:
        for s in segments:
            if s.index in f.segments:
                s.faults.append(f"{f.source}: {f.what}")
