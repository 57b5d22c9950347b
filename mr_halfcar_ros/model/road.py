"""Road excitation of Section 4: a train of (1 - cos) bumps, in phase or in antiphase."""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from mr_halfcar_ros.elementwise import Elem


def bump_profile(t: Elem, omega: Elem, amplitude: float) -> tuple[Elem, Elem, Elem]:
    """One wheel's road: z = (A/w)(1 - cos w t), v = A sin w t, a = A w cos w t for t >= 0, else 0.
    Plain arithmetic on scalars or arrays (the compiled plant kernel calls it too)."""
    on = 1.0 * (t >= 0.0)
    wt = omega * t
    return (on * (amplitude / omega) * (1.0 - np.cos(wt)), on * amplitude * np.sin(wt),
            on * amplitude * omega * np.cos(wt))


def road_inputs(t: float, omega: Elem, antiphase: Elem,
                amplitude: float) -> tuple[Elem, Elem, Elem, Elem]:
    """(z_rf, v_rf, z_rr, v_rr) at time t, what eq. 1 needs. The rear is the front delayed by half
    a period when in antiphase: from 1/(2f) on, its cos and sin are the front's with flipped
    signs, so one sin and one cos serve both wheels. Scalars or arrays (the compiled kernel calls
    it)."""
    wt = omega * t
    c, s = np.cos(wt), np.sin(wt)
    on_f = 1.0 * (t >= 0.0)
    on_r = 1.0 * (t >= antiphase * (np.pi / omega))
    sign_r = 1.0 - 2.0 * antiphase
    k = amplitude / omega
    return (on_f * k * (1.0 - c), on_f * amplitude * s,
            on_r * k * (1.0 - sign_r * c), on_r * sign_r * amplitude * s)


def road_accelerations(t: float, omega: Elem, antiphase: Elem,
                       amplitude: float) -> tuple[Elem, Elem]:
    """(a_rf, a_rr): the time derivatives of v_rf, v_rr of road_inputs (zero before each
    starts)."""
    c = np.cos(omega * t)
    on_f = 1.0 * (t >= 0.0)
    on_r = 1.0 * (t >= antiphase * (np.pi / omega))
    return on_f * amplitude * omega * c, on_r * (1.0 - 2.0 * antiphase) * amplitude * omega * c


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

    def __init__(self, frequency_hz: ArrayLike, antiphase: ArrayLike, amplitude: float) -> None:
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
        self.antiphase_f = self.antiphase.astype(float)

    @property
    def n(self) -> int:
        return self.frequency_hz.size

    @cached_property
    def kernel_args(self) -> tuple:
        """The plant formulas' road (model/roads.py): kind 0 (this formula) for every scenario,
        an unused one-point track. Built once: the plant reads it at every step."""
        n, flat = self.n, np.zeros((1, 2))
        return (np.zeros(n, dtype=np.int64), self.omega, self.antiphase_f, self.amplitude,
                np.zeros(n, dtype=np.int64), np.ones(n), np.ones(n), 1.0, flat, flat, 1.0)

    def profile(self, t: float) -> RoadSample:
        """Road at time t (s) since the start of the segment."""
        z_f, v_f, a_f = bump_profile(t, self.omega, self.amplitude)
        z_r, v_r, a_r = bump_profile(t - self.rear_delay, self.omega, self.amplitude)
        return RoadSample(z_f, v_f, a_f, z_r, v_r, a_r)
