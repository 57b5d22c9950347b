"""Whether a segment's evaluation window of ground truth may be summed: the analysis applies to
the truth the plausibility idea the controller applies to its sensor samples
(control/safety.py ``readings_plausible``): every value finite; |a_s| and the road
accelerations |a_rf|, |a_rr| <= max_acceleration; |w_s| <= max_pitch_rate; the damper strokes
|z_mr_f|, |z_mr_r| <= damper_travel; the currents in [0, i_max]. The limits are the segment's
controller parameters (and the model's i_max). A single inf in the road velocity would
otherwise make T = sqrt(sum v_s^2 / sum v_rf^2) exactly 0, a plausible-looking, wrong number.
"""
from __future__ import annotations

import numpy as np

from mr_halfcar_ros.params import ControllerParams

_ACCEL = ("a_s", "a_rf", "a_rr")
_RATE = ("w_s",)
_STROKE = ("z_mr_f", "z_mr_r")
_CURRENT = ("i_f", "i_r")


def truth_problem(names: tuple[str, ...], rows: np.ndarray, stamps: np.ndarray,
                  params: ControllerParams, i_max: float) -> str | None:
    """The first implausible sample of the window `rows` (columns `names`, stamped `stamps`
    ns), described in one phrase, or None when every sample is plausible."""
    ok = np.isfinite(rows)
    col = {n: k for k, n in enumerate(names)}
    limits = [(_ACCEL, params.max_acceleration, "max_acceleration"),
              (_RATE, params.max_pitch_rate, "max_pitch_rate"),
              (_STROKE, params.damper_travel, "damper_travel")]
    why = np.full(rows.shape, "", dtype=object)
    for fields, limit, pname in limits:
        for f in fields:
            if f in col:
                bad = ~(np.abs(rows[:, col[f]]) <= limit)
                why[bad & ok[:, col[f]], col[f]] = f"|{f}| > {pname} = {limit:g}"
                ok[:, col[f]] &= ~bad
    for f in _CURRENT:
        if f in col:
            bad = ~((rows[:, col[f]] >= 0.0) & (rows[:, col[f]] <= i_max))
            why[bad & np.isfinite(rows[:, col[f]]), col[f]] = f"{f} outside [0, i_max = {i_max:g}]"
            ok[:, col[f]] &= ~bad
    if ok.all():
        return None
    r, c = np.argwhere(~ok)[0]
    n_bad = int((~ok.all(axis=1)).sum())
    value = float(rows[r, c])
    reason = why[r, c] or "not finite"
    return (f"implausible ground truth in its evaluation window: {names[c]} = {value:g} at "
            f"{int(stamps[r]) / 1e9:.6f} s ({reason}; {n_bad} implausible sample(s))")
