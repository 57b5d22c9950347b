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
from types import ModuleType
from typing import NamedTuple

import numpy as np

from mr_halfcar_ros.control.safety import readings_plausible
from mr_halfcar_ros.elementwise import Elem, select
from mr_halfcar_ros.entry import compiled_entry
from mr_halfcar_ros.params import ControllerParams, ModelParams
from mr_halfcar_ros.signals import Estimates, SensorReadings

# Estimator state, one row per scenario (`started` is 0.0 before the first usable sample, 1.0
# after).
STATE_NAMES = ("v_s", "a_s_prev", "w_s", "z_hat_f", "z_hat_r", "v_hat_f", "v_hat_r",
               "a_rel_prev_f", "a_rel_prev_r", "stroke_f", "stroke_r", "started")
N_EST_STATE = len(STATE_NAMES)
N_ESTIMATES = len(Estimates.names())


class EstimatorConstants(NamedTuple):
    """Geometry, sample time, filter coefficients and plausibility limits as plain floats, for
    the functions below and their compiled versions (kernels.py)."""
    g: float
    L_f: float
    L_r: float
    sin_f: float
    sin_r: float
    dt: float
    leak: float          # leaky integrator pole, exp(-2 pi f_hp dt)
    l1: float            # observer gains: error poles at z = r, r
    l2: float
    a_max: float         # safety.readings_plausible limits
    w_max: float
    z_max: float


def estimator_constants(mp: ModelParams, cp: ControllerParams) -> EstimatorConstants:
    """The constants of the estimator (module doc) from the model and controller parameters."""
    v, dt = mp.vehicle, mp.timing.dt
    r = math.exp(-2.0 * math.pi * cp.estimator_f_obs * dt)
    return EstimatorConstants(v.g, v.L_f, v.L_r, v.sin_f, v.sin_r, dt,
                              math.exp(-2.0 * math.pi * cp.estimator_f_hp * dt),
                              1.0 - r * r, (1.0 - r) ** 2,
                              cp.max_acceleration, cp.max_pitch_rate, cp.damper_travel)


def estimator_update(e: np.ndarray, m: np.ndarray, valid: Elem, C: EstimatorConstants) -> None:
    """One sample m (SensorReadings field order) into the state e (STATE_NAMES order), in place.
    Entries are scalars (compiled kernel) or rows of N scenarios (numpy path), like
    halfcar.half_car_rhs. Where `valid` is False the state is left as it was: the sample never
    came (its values, possibly not finite, do not get in)."""
    dt = C.dt
    started = e[11] != 0.0
    a_sf, a_sr = m[0] - C.g, m[1] - C.g
    L = C.L_f + C.L_r
    a_s = (C.L_r * a_sf + C.L_f * a_sr) / L
    a_prev = select(started, e[1], a_s)
    v_s = C.leak * e[0] + 0.5 * dt * (a_s + a_prev)
    # stroke observers: predict with the relative acceleration (linear between samples), correct
    a_rel_f = (a_sf - (m[3] - C.g)) * C.sin_f
    a_rel_r = (a_sr - (m[4] - C.g)) * C.sin_r
    z_f, z_r = m[5], m[6]
    z_hat_f = select(started, e[3], z_f)          # the observer starts on the first stroke
    z_hat_r = select(started, e[4], z_r)
    a0_f = select(started, e[7], a_rel_f)
    a0_r = select(started, e[8], a_rel_r)
    z_pred_f = z_hat_f + dt * e[5] + (dt * dt / 6.0) * (2.0 * a0_f + a_rel_f)
    z_pred_r = z_hat_r + dt * e[6] + (dt * dt / 6.0) * (2.0 * a0_r + a_rel_r)
    v_pred_f = e[5] + (0.5 * dt) * (a0_f + a_rel_f)
    v_pred_r = e[6] + (0.5 * dt) * (a0_r + a_rel_r)
    innovation_f, innovation_r = z_f - z_pred_f, z_r - z_pred_r
    (e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8], e[9], e[10], e[11]) = (
        select(valid, v_s, e[0]), select(valid, a_s, e[1]), select(valid, m[2], e[2]),
        select(valid, z_pred_f + C.l1 * innovation_f, e[3]),
        select(valid, z_pred_r + C.l1 * innovation_r, e[4]),
        select(valid, v_pred_f + (C.l2 / dt) * innovation_f, e[5]),
        select(valid, v_pred_r + (C.l2 / dt) * innovation_r, e[6]),
        select(valid, a_rel_f, e[7]), select(valid, a_rel_r, e[8]),
        select(valid, z_f, e[9]), select(valid, z_r, e[10]), select(valid, 1.0, e[11]))


def estimates_of(e: np.ndarray, C: EstimatorConstants, out: np.ndarray) -> None:
    """The control laws' inputs (Estimates field order) from the state e; eq. 2 for the body
    points, v_u = v_s{f,r} - v_mr / sin(alpha) for the wheels. Scalars or rows, like above."""
    v_s, w_s, v_mr_f, v_mr_r = e[0], e[2], e[5], e[6]
    v_sf = v_s - C.L_f * w_s
    v_sr = v_s + C.L_r * w_s
    (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8], out[9]) = (
        v_s, w_s, v_sf, v_sr, v_sf - v_mr_f / C.sin_f, v_sr - v_mr_r / C.sin_r, e[9], e[10],
        v_mr_f, v_mr_r)


class VelocityEstimator:
    """Updated at every plant sample (1 kHz), read at every control instant. `backend` as for
    HalfCarModel: `kernels` (accel.backend.kernels_for) runs estimator_update compiled per
    scenario, None runs it with numpy on rows."""

    def __init__(self, params: ModelParams, cp: ControllerParams, n: int,
                 kernels: ModuleType | None = None) -> None:
        self.mp = params
        self.n = n
        self._kernels = kernels
        self.backend = "numba" if kernels is not None else "numpy"
        self.set_params(cp)
        self.reset()

    def set_params(self, cp: ControllerParams) -> None:
        """Integrator corner, observer bandwidth, plausibility limits; the estimates carry on."""
        self.C = estimator_constants(self.mp, cp)
        self._entry = None              # the compiled kernel for these types (update_checked)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget everything (mask: only those scenarios). The next sample starts from rest."""
        if mask is None:
            self.state = np.zeros((self.n, N_EST_STATE))
            self.est = np.zeros((self.n, N_ESTIMATES))
            self._valid = np.zeros(self.n, dtype=bool)
        else:
            self.state[mask] = 0.0
            self.est[mask] = 0.0

    def update(self, m: SensorReadings | np.ndarray) -> np.ndarray:
        """Eat one sample of readings, (N, 7) in SensorReadings field order (or the record).
        Returns (N,) bool, safety.readings_plausible: a scenario whose sample is not plausible
        keeps its last good state, as if the sample had not come."""
        if isinstance(m, SensorReadings):
            m = m.as_matrix()
        m = np.ascontiguousarray(m, dtype=float)
        if m.shape != (self.n, len(SensorReadings.names())):
            raise ValueError(f"readings of shape {m.shape}; expected ({self.n}, 7)")
        if self._kernels is not None:
            return self._kernels.estimator_step(self.state, self.est, m, self.C)
        return self._update_numpy(m)

    def update_checked(self, m: np.ndarray) -> np.ndarray:
        """`update` for readings already (N, 7) float64 and C-contiguous (the caller's own
        buffer; ControllerRuntime.on_values), without the conversions. The result is this
        object's own buffer, valid until the next call.

        Compiled: numba's per-call type dispatch costs more than this kernel does for one
        scenario (about 1.1 of 1.8 us), and the argument types never change here (`state`,
        `est` and `valid` are this object's own buffers, `C` changes only in set_params): the
        first call looks up the compiled entry of kernels.estimator_step_into for them
        (entry.py), the next ones call it directly; the same machine code."""
        if self._kernels is not None:
            entry = self._entry
            if entry is None:
                entry = self._entry = compiled_entry(
                    self._kernels.estimator_step_into, (self.state, self.est, m, self.C,
                                                        self._valid))
            entry(self.state, self.est, m, self.C, self._valid)
            return self._valid
        return self._update_numpy(m)

    def _update_numpy(self, m: np.ndarray) -> np.ndarray:
        C, e, r = self.C, self.state.T, m.T
        with np.errstate(invalid="ignore", over="ignore"):   # rejected samples may be inf/NaN
            valid = readings_plausible(r, C.a_max, C.w_max, C.z_max)
            estimator_update(e, r, valid, C)
        estimates_of(e, C, self.est.T)
        return valid

    @property
    def estimates(self) -> Estimates:
        """The latest estimates (a copy: later samples do not change it)."""
        if self.n == 1:             # the same (1,) fields, from one copy, without from_matrix
            return Estimates(*self.est.T.copy())
        return Estimates.from_matrix(self.est.copy())
