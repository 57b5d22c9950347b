"""What the recorder lost: per topic, the messages received against those expected.

Expected is the most that is known to have been published: the count reported by the
publishing node on /diagnostics (the plant's `published_samples`, one message per sample on each
sensor topic and on the ground truth; the controller's `commands`), and, for the topics that
carry one message per plant sample, the most received on any of them (a lost sensor message
shows against the truth that came through). The 1 ms grid alone cannot say it: a real-time
plant slips whole control periods and leaves a gap before each segment, on purpose.
Diagnostics are taken only from the recorder's own namespace (the `node` value of a status),
since /diagnostics is global and two cars share it.

While recording, a message is lost once it was expected at the previous status (a report
period, 1 s, ago) and has still not come: at any one moment some are in flight (a sample's
stroke and truth behind its accelerometers, a count reported before its messages arrive), and
a live count against the newest expectation reported them as lost, WARN, for a run whose bag
then held every one. Once the bag is closed, `report` and `status(settled=True)` count
against everything expected.
"""
from __future__ import annotations

from typing import Any

from mr_halfcar_ros.contract import SENSOR_TOPICS, namespace_of

PER_SAMPLE = (*SENSOR_TOPICS, "truth")
REPORTED = {"published_samples": PER_SAMPLE, "commands": ("current_cmd",)}


class LossAccount:
    def __init__(self, counts: dict[str, int], namespace: str) -> None:
        self.counts = counts                      # key -> received (the recorder's own dict)
        self.namespace = namespace
        self.reported: dict[str, int] = {}        # key -> count reported by its publisher
        self._before: dict[str, int] = {}         # key -> expected at the previous live status

    def on_diagnostics(self, msg) -> None:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if namespace_of(values.get("node", "/")) != self.namespace:
                continue
            for name, keys in REPORTED.items():
                try:
                    n = int(values[name])
                except (KeyError, ValueError):
                    continue
                for k in keys:
                    self.reported[k] = max(self.reported.get(k, 0), n)

    def report(self, due: dict[str, int] | None = None) -> dict[str, dict[str, Any]]:
        """key -> {received, expected, lost} for the topics that have an expectation; lost
        counts against `due` (key -> messages expected earlier) where given, else against all
        expected."""
        per_sample = max((self.counts.get(k, 0) for k in PER_SAMPLE if k in self.counts),
                         default=0)
        out = {}
        for key, received in self.counts.items():
            expected = max(received, self.reported.get(key, 0),
                           per_sample if key in PER_SAMPLE else 0)
            if key in PER_SAMPLE or key in self.reported:
                owed = expected if due is None else min(expected, due.get(key, 0))
                out[key] = {"received": received, "expected": expected,
                            "lost": max(0, owed - received)}
        return out

    def status(self, settled: bool = False) -> tuple[int, str, dict[str, Any]]:
        """(level, message, values) of the recorder's DiagnosticStatus: while recording, the
        messages expected at the previous call and not come (module docstring); `settled` (the
        bag closed): all expected and not come."""
        rep = self.report(None if settled else self._before)
        if not settled:
            self._before = {k: r["expected"] for k, r in rep.items()}
        lossy = {k: r for k, r in rep.items() if r["lost"] > 0}
        values: dict[str, Any] = {}
        for k, r in rep.items():
            values.update({f"{k}_received": r["received"], f"{k}_expected": r["expected"],
                           f"{k}_lost": r["lost"]})
        values["lost_messages"] = sum(r["lost"] for r in rep.values())
        if not lossy:
            return 0, "ok", values
        return 1, "lost: " + ", ".join(f"{k} {r['lost']} of {r['expected']}"
                                       for k, r in lossy.items()), values
