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
    so `abs(x) <= limit` is False for NaN and for +-inf."""
    a = cp.max_acceleration
    with np.errstate(invalid="ignore"):
        ok = ((np.abs(m.acc_body_f) <= a) & (np.abs(m.acc_body_r) <= a)
              & (np.abs(m.acc_axle_f) <= a) & (np.abs(m.acc_axle_r) <= a)
              & (np.abs(m.gyro_pitch) <= cp.max_pitch_rate)
              & (np.abs(m.stroke_f) <= cp.damper_travel) & (np.abs(m.stroke_r) <= cp.damper_travel))
    return np.asarray(ok, dtype=bool)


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
