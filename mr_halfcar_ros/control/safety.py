"""Safety checks of the embedded controller, shared by the batch engine and the controller node.

- `readings_plausible(m, a_max, w_max, z_max)`: per scenario, whether a sensor sample may be
  used: every reading finite, |acceleration| <= max_acceleration (each of the four
  accelerometers, specific force), |pitch rate| <= max_pitch_rate, |stroke| <= damper_travel.
  The estimator applies it to every sample; a rejected one leaves its state as it was.
- `safe_currents(out, i_max, failsafe)`: the last line before a command leaves the controller:
  a non-finite current becomes the fail-safe current, anything else is clipped to [0, i_max].
  Identity (bit for bit) on finite in-range currents, so fault-free runs are unchanged.
  `safe_current(v, i_max, failsafe)`: the same for one current, compiled for the batch
  engine's compiled loop (accel/closed_loop.py), with whether it was unsafe.
- The FxLMS update reports per scenario whether the filter is still sane (finite, every
  |tap| <= fxlms_weight_limit; fxlms.fxlms_update); MixedFxLMS resets the others.
"""
from __future__ import annotations

import math

import numpy as np

from mr_halfcar_ros.elementwise import Elem


def readings_plausible(m: np.ndarray, a_max: float, w_max: float, z_max: float) -> Elem:
    """Whether the sample m (SensorReadings field order: body accelerometers, gyro, axle
    accelerometers, strokes) is usable. NaN compares False, so `abs(x) <= limit` is False for
    NaN and for +-inf. Scalars (compiled kernel) or rows of N scenarios, like the estimator."""
    return ((abs(m[0]) <= a_max) & (abs(m[1]) <= a_max) & (abs(m[2]) <= w_max)
            & (abs(m[3]) <= a_max) & (abs(m[4]) <= a_max) & (abs(m[5]) <= z_max)
            & (abs(m[6]) <= z_max))


_SMALL = 8          # up to this many currents the range test runs on Python floats


def safe_currents(out: np.ndarray, i_max: float, failsafe: float) -> np.ndarray:
    """Commands that may leave the controller: finite and in [0, i_max] (see the module doc)."""
    out = np.asarray(out, dtype=float)
    if out.size <= _SMALL:                          # one scenario: plain floats, no ufuncs
        for v in out.ravel().tolist():
            if not 0.0 <= v <= i_max:               # False for NaN
                break
        else:
            return out
    elif np.all((out >= 0.0) & (out <= i_max)):     # False for NaN: the common case, one test
        return out
    return np.clip(np.where(np.isfinite(out), out, failsafe), 0.0, i_max)


def safe_current(v: float, i_max: float, failsafe: float) -> tuple[float, bool]:
    """safe_currents for one current: (the current that may leave, whether `v` was outside
    [0, i_max] or not finite)."""
    if 0.0 <= v <= i_max:                           # False for NaN
        return v, False
    if not math.isfinite(v):
        v = failsafe
    return min(max(v, 0.0), i_max), True
