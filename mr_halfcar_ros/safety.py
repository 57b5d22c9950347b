"""Safety checks of the embedded controller, shared by the batch engine and the controller node.

- `plausible(readings, cp)`: per scenario, whether a sensor sample may be used: every reading
  finite, |acceleration| <= max_acceleration (each of the four accelerometers, specific force),
  |pitch rate| <= max_pitch_rate, |stroke| <= damper_travel. A rejected sample is not fed to the
  estimator, which holds its last good state (VelocityEstimator.update(valid=...)).
- `safe_currents(out, i_max, failsafe)`: the last line before a command leaves the controller:
  a non-finite current becomes the fail-safe current, anything else is clipped to [0, i_max].
  Identity (bit for bit) on finite in-range currents, so fault-free runs are unchanged.
- `fxlms_weights_ok(h, limit)`: per scenario, whether an adaptive filter is still sane (finite,
  every |tap| <= limit); MixedFxLMS resets the others.
"""
from __future__ import annotations

import numpy as np

from .params import ControllerParams
from .signals import SensorReadings


def plausible(m: SensorReadings, cp: ControllerParams) -> np.ndarray:
    """(N,) bool: which scenarios' readings are usable (see the module doc). NaN compares False,
    so `abs(x) <= limit` is False for NaN and for +-inf. One comparison against a row of limits
    in SensorReadings field order (four accelerometers, gyro, two strokes), not one per field:
    this runs at every sample of every scenario."""
    a, w, z = cp.max_acceleration, cp.max_pitch_rate, cp.damper_travel
    limits = np.array([a, a, w, a, a, z, z])          # acc_body_f/r, gyro, acc_axle_f/r, strokes
    with np.errstate(invalid="ignore"):
        return np.all(np.abs(m.as_matrix()) <= limits, axis=-1)


def safe_currents(out: np.ndarray, i_max: float, failsafe: float) -> np.ndarray:
    """Commands that may leave the controller: finite and in [0, i_max] (see the module doc)."""
    out = np.asarray(out, dtype=float)
    if np.all((out >= 0.0) & (out <= i_max)):       # False for NaN: the common case costs one test
        return out
    return np.clip(np.where(np.isfinite(out), out, failsafe), 0.0, i_max)


def fxlms_weights_ok(h: np.ndarray, limit: float) -> np.ndarray:
    """(N,) bool: the filter h (N, taps) is finite with every |tap| <= limit."""
    with np.errstate(invalid="ignore"):
        return np.all(np.abs(h) <= limit, axis=1)
