"""What the recording lost, for the analysis: the recorder's own accounting (custom data
`mr_halfcar.recorder`, `loss`: per topic received / expected / lost, nodes/loss.py) and, per
segment, the current commands missing from its evaluation window (one per control period
expected). The ground truth of a window is never computed on with a gap (segments.py refuses
it); missing commands or sensor messages do not change the transmissibilities, which come from
the truth, but they flag the segment: the run was not the controller's as the bag shows it."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import yaml

from mr_halfcar_ros.offline.analyze.faults import Fault
from mr_halfcar_ros.offline.analyze.segments import Segment
from mr_halfcar_ros.offline.bagio import Bag

CUSTOM_RECORDER = "mr_halfcar.recorder"


def recorder_loss_faults(bag: Bag, segments: Sequence[Segment]) -> list[Fault]:
    """One fault per topic that the recorder counted as lost (attributed to every segment: the
    accounting is for the whole bag)."""
    try:
        doc = yaml.safe_load(bag.custom_data.get(CUSTOM_RECORDER, "") or "null")
    except yaml.YAMLError:
        return []
    loss = doc.get("loss") if isinstance(doc, dict) else None
    if not isinstance(loss, dict):
        return []
    out = []
    for key, r in sorted(loss.items()):
        try:
            lost, expected = int(r["lost"]), int(r["expected"])
        except (KeyError, TypeError, ValueError):
            continue
        if lost > 0:
            out.append(Fault("recorder", f"{key}: {lost} of {expected} messages lost "
                                         f"({100.0 * lost / max(expected, 1):.1f} %)",
                             [s.index for s in segments]))
    return out


def command_window_loss(bag: Bag, topic: str, names, segments: Sequence[Segment],
                        control_every: int, rate_hz: float, slow: bool = False) -> None:
    """Flag each segment whose evaluation window (the stamps of its first and last sample,
    Segment.window: a real-time plant's late start and slips move it) lacks current commands
    (stamps on the control grid: one per `control_every` plant samples)."""
    if topic not in bag.topics:
        return
    stamps = np.sort(bag.read_vectors(topic, names, slow=slow).stamp)
    dt_ns = 1e9 / rate_hz
    for s in segments:
        first, last = s.window
        n = int(np.searchsorted(stamps, last + dt_ns / 2)
                - np.searchsorted(stamps, first - dt_ns / 2))
        expected = -(-s.n_eval // control_every)
        if n < expected:
            s.faults.append(f"{topic}: {expected - n} of the {expected} current commands of its "
                            f"evaluation window missing")
