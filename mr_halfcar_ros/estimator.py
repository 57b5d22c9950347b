"""Velocity estimator of the embedded controller: from accelerometers, gyro and stroke sensors to
the velocities the control laws need (v_s, w_s, v_sf, v_sr, v_uf, v_ur, v_mr).

- Body heave velocity v_s: the body accelerometers (gravity removed) combined at the centre of
  gravity and integrated by a leaky trapezoidal integrator, i.e. an integrator behind a first-order
  high-pass with corner f_hp; it forgets sensor bias and drift instead of accumulating them.
- Pitch rate w_s: the gyro, as it is. Body-point velocities by eq. 2: v_sf = v_s - L_f w_s, ...
- Damper piston velocity v_mr: a stroke observer (alpha-beta filter) per damper driven by the
  relative acceleration (body point minus axle, projected on the damper axis; taken as linear
  between samples) and corrected by the stroke sensor; its two error poles sit at
  exp(-2 pi f_obs dt). Drift-free: the stroke anchors it. Using the newest acceleration sample
  alone would shift v_mr by half a sample, 9 % of the Bouc-Wen damper's ~30 Hz chatter.
- Wheel velocities: v_u = v_s{f,r} - v_mr / sin(alpha_mr).
"""
from __future__ import annotations

import math

import numpy as np

from .params import ControllerParams, ModelParams
from .signals import Estimates, SensorReadings


class VelocityEstimator:
    """Updated at every plant sample (1 kHz), read at every control instant."""

    def __init__(self, params: ModelParams, cp: ControllerParams, n: int) -> None:
        v = params.vehicle
        self.g, self.L_f, self.L_r = v.g, v.L_f, v.L_r
        self.sin_f, self.sin_r = v.sin_f, v.sin_r
        self.dt = params.timing.dt
        self.n = n
        self.set_bandwidths(cp)
        self.reset()

    def set_bandwidths(self, cp: ControllerParams) -> None:
        """Integrator corner and observer bandwidth; the estimates carry on."""
        self.leak = math.exp(-2.0 * math.pi * cp.estimator_f_hp * self.dt)
        r = math.exp(-2.0 * math.pi * cp.estimator_f_obs * self.dt)
        self.l1, self.l2 = 1.0 - r * r, (1.0 - r) ** 2   # observer error poles at z = r, r

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget everything (mask: only those scenarios). The next sample starts from rest."""
        if mask is None:
            self.v_s = np.zeros(self.n)
            self.a_s_prev = np.zeros(self.n)
            self.z_hat = np.zeros((self.n, 2))
            self.v_hat = np.zeros((self.n, 2))
            self.a_rel_prev = np.zeros((self.n, 2))
            self.w_s = np.zeros(self.n)
            self.stroke = np.zeros((self.n, 2))
            self.started = np.zeros(self.n, dtype=bool)
        else:
            for arr in (self.v_s, self.a_s_prev, self.z_hat, self.v_hat, self.a_rel_prev, self.w_s,
                        self.stroke):
                arr[mask] = 0.0
            self.started[mask] = False

    _STATE = ("v_s", "a_s_prev", "z_hat", "v_hat", "a_rel_prev", "w_s", "stroke", "started")

    def update(self, m: SensorReadings, valid: np.ndarray | None = None) -> None:
        """Eat one sample of readings (N,) per field. `valid` (N,) bool (safety.plausible): a
        scenario whose sample is not valid keeps its last good state, as if the sample had not
        come (the estimates hold; nothing non-finite gets in)."""
        if valid is None or valid.all():
            self._update(m)
            return
        bad = ~np.asarray(valid, dtype=bool)
        held = {name: getattr(self, name)[bad].copy() for name in self._STATE}
        clean = type(m)(*[np.where(bad, 0.0, np.asarray(v, dtype=float)) for v in
                          (getattr(m, n) for n in m.names())])
        self._update(clean)
        self.w_s = np.array(self.w_s, dtype=float)       # own array (it was the reading's)
        for name, value in held.items():
            getattr(self, name)[bad] = value

    def _update(self, m: SensorReadings) -> None:
        dt = self.dt
        a_sf, a_sr = m.acc_body_f - self.g, m.acc_body_r - self.g
        L = self.L_f + self.L_r
        a_s = (self.L_r * a_sf + self.L_f * a_sr) / L
        a_prev = np.where(self.started, self.a_s_prev, a_s)
        self.v_s = self.leak * self.v_s + 0.5 * dt * (a_s + a_prev)
        self.a_s_prev = a_s
        self.w_s = m.gyro_pitch
        # stroke observers, both dampers at once: predict with the relative acceleration, correct
        a_rel = np.stack([(a_sf - (m.acc_axle_f - self.g)) * self.sin_f,
                          (a_sr - (m.acc_axle_r - self.g)) * self.sin_r], axis=-1)
        z = np.stack([m.stroke_f, m.stroke_r], axis=-1)
        first = ~self.started
        if np.any(first):                  # start the observer on the first stroke reading
            self.z_hat[first] = z[first]
            self.a_rel_prev[first] = a_rel[first]
        a0 = self.a_rel_prev
        z_pred = self.z_hat + dt * self.v_hat + (dt * dt / 6.0) * (2.0 * a0 + a_rel)
        v_pred = self.v_hat + (0.5 * dt) * (a0 + a_rel)
        self.a_rel_prev = a_rel
        innovation = z - z_pred
        self.z_hat = z_pred + self.l1 * innovation
        self.v_hat = v_pred + (self.l2 / dt) * innovation
        self.stroke = z
        self.started[:] = True

    @property
    def estimates(self) -> Estimates:
        v_sf = self.v_s - self.L_f * self.w_s
        v_sr = self.v_s + self.L_r * self.w_s
        v_mr_f, v_mr_r = self.v_hat[:, 0], self.v_hat[:, 1]
        return Estimates(self.v_s, self.w_s, v_sf, v_sr, v_sf - v_mr_f / self.sin_f,
                         v_sr - v_mr_r / self.sin_r, self.stroke[:, 0], self.stroke[:, 1],
                         v_mr_f, v_mr_r)
