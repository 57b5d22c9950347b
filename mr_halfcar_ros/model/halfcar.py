"""The 4-DOF half car with Bouc-Wen MR dampers (eq. 1-5) and its fixed-step integrator. Pitch
phi_s is positive nose-down. The linear model of the clipped-LQ design is in linear.py."""
from __future__ import annotations

from types import ModuleType
from typing import NamedTuple

import numpy as np

from mr_halfcar_ros.elementwise import Elem
from mr_halfcar_ros.entry import c_contiguous_2d
from mr_halfcar_ros.model.damper import (
    bouc_wen_coefficients,
    bouc_wen_force,
    bouc_wen_hysteresis_rate,
)
from mr_halfcar_ros.model.roads import (
    PlantRoad,
    wheel_accelerations,
    wheel_inputs,
    wheel_points,
)
from mr_halfcar_ros.params import ModelParams
from mr_halfcar_ros.signals import GroundTruth, SensorReadings

# Plant state, one row per scenario: displacements, velocities, Bouc-Wen p, lagged forces F*.
STATE_NAMES = ("z_s", "phi_s", "z_uf", "z_ur", "v_s", "w_s", "v_uf", "v_ur",
               "p_f", "p_r", "F_f", "F_r")
(Z_S, PHI_S, Z_UF, Z_UR, V_S, W_S, V_UF, V_UR, P_F, P_R, FS_F, FS_R) = range(len(STATE_NAMES))
N_STATE = len(STATE_NAMES)


# Where sample_signals writes each truth field: looked up by name in the one list of fields,
# signals.GroundTruth, so its order lives there alone (numba reads these ints as constants).
N_TRUTH, N_READINGS = len(GroundTruth.names()), len(SensorReadings.names())
(T_Z_S, T_PHI_S, T_V_S, T_W_S, T_A_S, T_EPS_S, T_V_SF, T_V_SR, T_V_UF, T_V_UR, T_Z_MR_F,
 T_Z_MR_R, T_V_MR_F, T_V_MR_R, T_Z_RF, T_V_RF, T_A_RF, T_Z_RR, T_V_RR, T_A_RR, T_I_F, T_I_R,
 T_F_F, T_F_R) = TRUTH_INDEX = tuple(GroundTruth.names().index(name) for name in (
    "z_s", "phi_s", "v_s", "w_s", "a_s", "eps_s", "v_sf", "v_sr", "v_uf", "v_ur", "z_mr_f",
    "z_mr_r", "v_mr_f", "v_mr_r", "z_rf", "v_rf", "a_rf", "z_rr", "v_rr", "a_rr", "i_f", "i_r",
    "F_f", "F_r"))


class PlantConstants(NamedTuple):
    """The model's constants as plain floats, for the equations below and the compiled kernel."""
    L_f: float
    L_r: float
    m_s: float
    I_sL: float
    k_sf: float
    k_sr: float
    c_sf: float
    c_sr: float
    m_uf: float
    m_ur: float
    k_uf: float
    k_ur: float
    c_uf: float
    c_ur: float
    sin_f: float
    sin_r: float
    k_bw: float
    gamma: float
    beta: float
    A: float
    n: float
    t_mr: float


def plant_constants(mp: ModelParams) -> PlantConstants:
    """The constants of eq. 1-5 from the parameters (damper inclinations as sines)."""
    v, bw = mp.vehicle, mp.bouc_wen
    return PlantConstants(v.L_f, v.L_r, v.m_s, v.I_sL, v.k_sf, v.k_sr, v.c_sf, v.c_sr,
                          v.m_uf, v.m_ur, v.k_uf, v.k_ur, v.c_uf, v.c_ur, v.sin_f, v.sin_r,
                          bw.k_bw, bw.gamma, bw.beta, bw.A, float(bw.n), bw.t_mr)


def half_car_rhs(s: np.ndarray, z_rf: Elem, v_rf: Elem, z_rr: Elem, v_rr: Elem, alpha_f: Elem,
                 c_f: Elem, alpha_r: Elem, c_r: Elem, P: PlantConstants, out: np.ndarray) -> None:
    """Eq. 1-5: writes ds/dt into `out`. `s` holds the 12 states in STATE_NAMES order: s[i] is a
    scalar (compiled kernel) or a row of N scenarios (numpy path); the same source serves both."""
    z_s, phi, z_uf, z_ur, v_s, w_s, v_uf, v_ur = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]
    p_f, p_r, F_f, F_r = s[8], s[9], s[10], s[11]
    # eq. 2: body points above the axles
    z_sf, z_sr = z_s - P.L_f * phi, z_s + P.L_r * phi
    v_sf, v_sr = v_s - P.L_f * w_s, v_s + P.L_r * w_s
    # vertical force of each suspension on the body; the lagged damper force F* acts through
    # sin(alpha)
    F_susp_f = -P.k_sf * (z_sf - z_uf) - P.c_sf * (v_sf - v_uf) + F_f * P.sin_f
    F_susp_r = -P.k_sr * (z_sr - z_ur) - P.c_sr * (v_sr - v_ur) + F_r * P.sin_r
    # eq. 1
    out[0], out[1], out[2], out[3] = v_s, w_s, v_uf, v_ur
    out[4] = (F_susp_f + F_susp_r) / P.m_s
    out[5] = (P.L_r * F_susp_r - P.L_f * F_susp_f) / P.I_sL
    out[6] = (-P.k_uf * (z_uf - z_rf) - P.c_uf * (v_uf - v_rf) - F_susp_f) / P.m_uf
    out[7] = (-P.k_ur * (z_ur - z_rr) - P.c_ur * (v_ur - v_rr) - F_susp_r) / P.m_ur
    # eq. 3-4 along the inclined damper axes, then the first-order lag F -> F* (t_mr)
    v_mr_f, v_mr_r = (v_sf - v_uf) * P.sin_f, (v_sr - v_ur) * P.sin_r
    out[8] = bouc_wen_hysteresis_rate(v_mr_f, p_f, P.gamma, P.beta, P.A, P.n)
    out[9] = bouc_wen_hysteresis_rate(v_mr_r, p_r, P.gamma, P.beta, P.A, P.n)
    out[10] = (bouc_wen_force(v_mr_f, (z_sf - z_uf) * P.sin_f, p_f, alpha_f, c_f, P.k_bw)
               - F_f) / P.t_mr
    out[11] = (bouc_wen_force(v_mr_r, (z_sr - z_ur) * P.sin_r, p_r, alpha_r, c_r, P.k_bw)
               - F_r) / P.t_mr


def rk4_times(t: float, dt: float, substeps: int, out: np.ndarray) -> None:
    """The times at which rk4_step reads the road, into out[0 .. 2 substeps]: t, then per
    substep j (h = dt / substeps) its midpoint t + (j + 1/2) h and its end t + (j + 1) h."""
    h = dt / substeps
    out[0] = t
    for j in range(substeps):
        out[2 * j + 1] = t + (j + 0.5) * h
        out[2 * j + 2] = t + (j + 1) * h


def rk4_step(s: np.ndarray, dt: float, substeps: int, w: np.ndarray, alpha_f: Elem,
             c_f: Elem, alpha_r: Elem, c_r: Elem, P: PlantConstants, k1: np.ndarray,
             k2: np.ndarray, k3: np.ndarray, k4: np.ndarray, tmp: np.ndarray) -> None:
    """Classical RK4, `substeps` steps of dt / substeps, currents held (their Bouc-Wen
    coefficients given); updates s in place. The road is evaluated before, outside the
    derivative: w[m] = (z_rf, v_rf, z_rr, v_rr) at the times of rk4_times (roads.wheel_points),
    so the substeps read four numbers instead of calling the road's formula (9 times a step at
    4 substeps). k1..k4, tmp are work arrays shaped like s. The element loops keep the compiled
    kernel free of temporary arrays (4x faster there)."""
    h = dt / substeps
    for j in range(substeps):
        m = 2 * j
        half_car_rhs(s, w[m, 0], w[m, 1], w[m, 2], w[m, 3], alpha_f, c_f, alpha_r, c_r, P, k1)
        for i in range(N_STATE):
            tmp[i] = s[i] + (0.5 * h) * k1[i]
        half_car_rhs(tmp, w[m + 1, 0], w[m + 1, 1], w[m + 1, 2], w[m + 1, 3], alpha_f, c_f,
                     alpha_r, c_r, P, k2)
        for i in range(N_STATE):
            tmp[i] = s[i] + (0.5 * h) * k2[i]
        half_car_rhs(tmp, w[m + 1, 0], w[m + 1, 1], w[m + 1, 2], w[m + 1, 3], alpha_f, c_f,
                     alpha_r, c_r, P, k3)
        for i in range(N_STATE):
            tmp[i] = s[i] + h * k3[i]
        half_car_rhs(tmp, w[m + 2, 0], w[m + 2, 1], w[m + 2, 2], w[m + 2, 3], alpha_f, c_f,
                     alpha_r, c_r, P, k4)
        for i in range(N_STATE):
            s[i] = s[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


def sample_signals(s: np.ndarray, z_rf: Elem, v_rf: Elem, z_rr: Elem, v_rr: Elem, a_rf: Elem,
                   a_rr: Elem, i_f: Elem, i_r: Elem, P: PlantConstants, g: float,
                   ds: np.ndarray, truth: np.ndarray, clean: np.ndarray) -> None:
    """What a plant sample shows at state s on the road (z, v, a under each wheel at the sample's
    time: roads.wheel_inputs, wheel_accelerations): the truth (GroundTruth field order) and the
    sensors' noise-free readings (SensorReadings order: specific force = acceleration + g at
    the body points above the axles (eq. 2) and at the wheels, gyro w_s, strokes z_mr). The
    accelerations come from eq. 1 at s and depend on the lagged forces F* only, not on the
    current, so the Bouc-Wen coefficients passed to half_car_rhs do not matter here.
    Scalars (compiled kernel) or rows of N scenarios, like half_car_rhs."""
    half_car_rhs(s, z_rf, v_rf, z_rr, v_rr, 0.0, 0.0, 0.0, 0.0, P, ds)
    z_s, phi, z_uf, z_ur, v_s, w_s, v_uf, v_ur = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]
    a_s, eps_s = ds[4], ds[5]
    v_sf, v_sr = v_s - P.L_f * w_s, v_s + P.L_r * w_s
    z_mr_f, z_mr_r = (z_s - P.L_f * phi - z_uf) * P.sin_f, (z_s + P.L_r * phi - z_ur) * P.sin_r
    truth[T_Z_S], truth[T_PHI_S], truth[T_V_S], truth[T_W_S] = z_s, phi, v_s, w_s
    truth[T_A_S], truth[T_EPS_S], truth[T_V_SF], truth[T_V_SR] = a_s, eps_s, v_sf, v_sr
    truth[T_V_UF], truth[T_V_UR], truth[T_Z_MR_F], truth[T_Z_MR_R] = v_uf, v_ur, z_mr_f, z_mr_r
    truth[T_V_MR_F] = (v_sf - v_uf) * P.sin_f
    truth[T_V_MR_R] = (v_sr - v_ur) * P.sin_r
    truth[T_Z_RF], truth[T_V_RF], truth[T_A_RF] = z_rf, v_rf, a_rf
    truth[T_Z_RR], truth[T_V_RR], truth[T_A_RR] = z_rr, v_rr, a_rr
    truth[T_I_F], truth[T_I_R], truth[T_F_F], truth[T_F_R] = i_f, i_r, s[10], s[11]
    (clean[0], clean[1], clean[2], clean[3], clean[4], clean[5], clean[6]) = (
        a_s - P.L_f * eps_s + g, a_s + P.L_r * eps_s + g, w_s, ds[6] + g, ds[7] + g, z_mr_f,
        z_mr_r)


class HalfCarModel:
    """The half car for N scenarios at once. With `kernels` (accel.backend.kernels_for) the RK4
    loop runs compiled, one scenario after the other (large batches in chunks on numba's threads);
    with None the same source runs on numpy arrays, the reference path."""

    def __init__(self, params: ModelParams, kernels: ModuleType | None = None) -> None:
        self.params = params
        self.P = plant_constants(params)
        self.g = params.vehicle.g
        self.bw = params.bouc_wen
        self._polys = np.array([self.bw.alpha_poly, self.bw.c_poly], dtype=float)   # (2, 4)
        self._kernels = (kernels.step, kernels.sample) if kernels is not None else None
        self._pin = kernels.pinned_plant if kernels is not None else None
        self._pinned: tuple = (None, 0, None)      # (road tuple, N, kernels.pinned_plant's)
        self.backend = "numba" if kernels is not None else "numpy"

    def _entries(self, x: np.ndarray, road_args: tuple, currents: np.ndarray,
                 own: bool) -> tuple | None:
        """The compiled entries of the kernels' step, sample and step_sample
        (kernels.pinned_plant) for this road tuple and N, looked up again when the road or N
        changes; None on numpy, for a chunked batch, or for arrays that are not 2-D
        C-contiguous (which an entry point would misread; the dispatcher handles them).
        `own`: the caller vouches for x and currents (PlantSimulator's own arrays), so they are
        not checked."""
        if not (own or c_contiguous_2d(x, currents)):
            return None
        pinned = self._pinned
        if pinned[0] is not road_args or pinned[1] != x.shape[0]:
            if self._pin is None:
                return None
            pinned = self._pinned = (road_args, x.shape[0],
                                     self._pin(x, 0.0, 1e-3, 1, road_args, currents, self._polys,
                                               self.P, self.g))
        return pinned[2]

    def step(self, x: np.ndarray, t: float, dt: float, substeps: int, road: PlantRoad,
             currents: np.ndarray, own: bool = False) -> np.ndarray:
        """Advance x (N, 12) from t to t + dt with fixed RK4 substeps, currents (N, 2) held.
        `own`: x and currents are the caller's own 2-D C-contiguous float64 arrays (no check;
        see _entries)."""
        if self._kernels is not None:
            road_args = road.kernel_args
            entries = self._entries(x, road_args, currents, own)
            if entries is not None and type(dt) is float and type(substeps) is int:
                return entries[0](x, float(t), dt, substeps, road_args, currents, self._polys,
                                  self.P)
            return self._kernels[0](x, t, dt, substeps, road_args, currents, self._polys, self.P)
        alpha_bw, c_bw = bouc_wen_coefficients(currents, self.bw)
        s = x.T.copy()
        work = [np.empty_like(s) for _ in range(5)]
        times = np.empty(2 * substeps + 1)
        rk4_times(t, dt, substeps, times)
        w = np.empty((times.size, 4, x.shape[0]))
        wheel_points(times, road.kernel_args, w)
        rk4_step(s, dt, substeps, w, alpha_bw[:, 0], c_bw[:, 0], alpha_bw[:, 1], c_bw[:, 1],
                 self.P, *work)
        return np.ascontiguousarray(s.T)

    def step_sample_entry(self, road: PlantRoad, x: np.ndarray,
                          currents: np.ndarray) -> tuple | None:
        """step followed by sample as one compiled call, for a caller that makes every call
        with its own arrays of the kind of x and currents (PlantSimulator): `(f, road_args,
        polys, P, g)`, called as `f(x, t, dt, substeps, road_args, currents, polys, P, g,
        t_next, x_out, truth, clean)` with t, dt and t_next floats, substeps an int and the
        three outputs (N, 12), (N, 24) and (N, 7) C-contiguous float64 arrays of the caller's
        (x_out not x), writes x at t + dt, the truth and the clean readings at t_next into
        them: the very numbers of step() then sample(). Looked up once per road, so that a
        plant period pays no checks; None where there is no such call (numpy, a batch in
        chunks, arrays that are not the entries' kind): then call the two."""
        if self._kernels is None:
            return None
        road_args = road.kernel_args
        entries = self._entries(x, road_args, currents, own=False)
        return None if entries is None else (entries[2], road_args, self._polys, self.P, self.g)

    def sample(self, x: np.ndarray, t: float, road: PlantRoad, currents: np.ndarray,
               own: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Truth (N, 24) and noise-free sensor readings (N, 7) at state x, time t
        (sample_signals); `own` as for step."""
        if self._kernels is not None:
            road_args = road.kernel_args
            entries = self._entries(x, road_args, currents, own)
            if entries is not None:
                return entries[1](x, float(t), road_args, currents, self.P, self.g)
            return self._kernels[1](x, t, road_args, currents, self.P, self.g)
        n = x.shape[0]
        truth, clean = np.empty((N_TRUTH, n)), np.empty((N_READINGS, n))
        r = road.kernel_args
        sample_signals(x.T, *wheel_inputs(t, r), *wheel_accelerations(t, r), currents[:, 0],
                       currents[:, 1], self.P, self.g, np.empty((N_STATE, n)), truth, clean)
        return truth.T, clean.T


