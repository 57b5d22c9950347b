"""Road excitation of Section 4: a train of (1 - cos) bumps, in phase or in antiphase."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RoadSample:
    """Road displacement, velocity and acceleration under the front (f) and rear (r) tyres."""
    z_rf: np.ndarray
    v_rf: np.ndarray
    a_rf: np.ndarray
    z_rr: np.ndarray
    v_rr: np.ndarray
    a_rr: np.ndarray


class BumpTrain:
    """z_rf(t) = (A/w)(1 - cos w t) for t >= 0, so v_rf = A sin w t; the rear sees the same
    profile (in phase) or the profile delayed by 1/(2f) (antiphase: a front peak meets a rear
    valley), zero before it starts. Vectorised: one frequency and phase per scenario."""

    def __init__(self, frequency_hz: np.ndarray, antiphase: np.ndarray, amplitude: float) -> None:
        self.frequency_hz = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        self.antiphase = np.broadcast_to(np.atleast_1d(np.asarray(antiphase, dtype=bool)),
                                         self.frequency_hz.shape).copy()
        if np.any(self.frequency_hz <= 0) or not np.all(np.isfinite(self.frequency_hz)):
            raise ValueError("bump frequencies must be finite and > 0")
        if not amplitude > 0:
            raise ValueError("bump amplitude must be > 0")
        self.amplitude = float(amplitude)
        self.omega = 2.0 * np.pi * self.frequency_hz
        self.rear_delay = np.where(self.antiphase, 0.5 / self.frequency_hz, 0.0)

    def _wheel(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        wt = self.omega * t
        s, c = np.sin(wt), np.cos(wt)
        on = np.asarray(t) >= 0.0
        A = self.amplitude
        return (np.where(on, A / self.omega * (1.0 - c), 0.0), np.where(on, A * s, 0.0),
                np.where(on, A * self.omega * c, 0.0))

    def profile(self, t: float) -> RoadSample:
        """Road at time t (s) since the start of the segment."""
        z_f, v_f, a_f = self._wheel(t)
        z_r, v_r, a_r = self._wheel(t - self.rear_delay)
        return RoadSample(z_f, v_f, a_f, z_r, v_r, a_r)

    def displacement_velocity(self, t: float) -> tuple[np.ndarray, ...]:
        """(z_rf, v_rf, z_rr, v_rr): what the equations of motion need, eq. 1."""
        z_f, v_f, _ = self._wheel(t)
        z_r, v_r, _ = self._wheel(t - self.rear_delay)
        return z_f, v_f, z_r, v_r
