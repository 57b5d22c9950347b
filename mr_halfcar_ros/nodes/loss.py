"""What the recorder lost: per topic, the messages received against those expected.

Expected is the most that is known to have been published: the count reported by the
publishing node on /diagnostics (the plant's `published_samples`, one message per sample on each
sensor topic and on the ground truth; the controller's `commands`), and, for the topics that
carry one message per plant sample, the most received on any of them (a lost sensor message
shows against the truth that came through). The 1 ms grid alone cannot say it: a real-time
plant slips whole control periods and leaves a gap before each segment, on purpose.
Diagnostics are taken only from the recorder's own namespace (the `node` value of a status),
since /diagnostics is global and two cars share it.
"""
from __future__ import annotations

from typing import Any

from mr_halfcar_ros.contract import SENSOR_TOPICS

PER_SAMPLE = (*SENSOR_TOPICS, "truth")
REPORTED = {"published_samples": PER_SAMPLE, "commands": ("current_cmd",)}


def _namespace(fqn: str) -> str:
    ns = fqn.rsplit("/", 1)[0]
    return ns or "/"


class LossAccount:
    def __init__(self, counts: dict[str, int], namespace: str) -> None:
        self.counts = counts                      # key -> received (the recorder's own dict)
        self.namespace = namespace
        self.reported: dict[str, int] = {}        # key -> count reported by its publisher

    def on_diagnostics(self, msg) -> None:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if _namespace(values.get("node", "/")) != self.namespace:
                continue
            for name, keys in REPORTED.items():
                try:
                    n = int(values[name])
                except (KeyError, ValueError):
                    continue
                for k in keys:
                    self.reported[k] = max(self.reported.get(k, 0), n)

    def report(self) -> dict[str, dict[str, Any]]:
        """key -> {received, expected, lost} for the topics that have an expectation."""
        per_sample = max((self.counts.get(k, 0) for k in PER_SAMPLE if k in self.counts),
                         default=0)
        out = {}
        for key, received in self.counts.items():
            expected = max(received, self.reported.get(key, 0),
                           per_sample if key in PER_SAMPLE else 0)
            if key in PER_SAMPLE or key in self.reported:
                out[key] = {"received": received, "expected": expected,
                            "lost": expected - received}
        return out

    def status(self) -> tuple[int, str, dict[str, Any]]:
        """(level, message, values) of the recorder's DiagnosticStatus."""
        rep = self.report()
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
