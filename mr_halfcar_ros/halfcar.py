"""The 4-DOF half car with Bouc-Wen MR dampers (eq. 1-5), its fixed-step integrator, and the
linear model of the clipped-LQ design (eq. 12-15). Pitch phi_s is positive nose-down."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .damper import bouc_wen_coefficients, bouc_wen_force, bouc_wen_hysteresis_rate
from .params import ModelParams, VehicleParams
from .road import BumpTrain

# Plant state, one row per scenario: displacements, velocities, Bouc-Wen p, lagged forces F*.
STATE_NAMES = ("z_s", "phi_s", "z_uf", "z_ur", "v_s", "w_s", "v_uf", "v_ur",
               "p_f", "p_r", "F_f", "F_r")
(Z_S, PHI_S, Z_UF, Z_UR, V_S, W_S, V_UF, V_UR, P_F, P_R, FS_F, FS_R) = range(len(STATE_NAMES))
N_STATE = len(STATE_NAMES)


@dataclass
class Kinematics:
    """Body-point, damper and acceleration quantities derived from a state (eq. 1-2)."""
    z_sf: np.ndarray
    z_sr: np.ndarray
    v_sf: np.ndarray
    v_sr: np.ndarray
    z_mr_f: np.ndarray
    z_mr_r: np.ndarray
    v_mr_f: np.ndarray
    v_mr_r: np.ndarray
    a_s: np.ndarray
    eps_s: np.ndarray
    a_uf: np.ndarray
    a_ur: np.ndarray


class HalfCarModel:
    """Equations of motion of the half car for N scenarios at once."""

    def __init__(self, params: ModelParams) -> None:
        self.params = params
        self.v = params.vehicle
        self.bw = params.bouc_wen
        self.sin_f = self.v.sin_f
        self.sin_r = self.v.sin_r

    def derivative(self, x: np.ndarray, road: tuple[np.ndarray, ...], alpha_bw: np.ndarray,
                   c_bw: np.ndarray) -> tuple[np.ndarray, Kinematics]:
        """dx/dt for states x (N, 12), road (z_rf, v_rf, z_rr, v_rr) and the Bouc-Wen
        coefficients of the applied currents (N, 2), with the kinematics on the side."""
        v = self.v
        z_s, phi, z_uf, z_ur, v_s, w_s, v_uf, v_ur, p_f, p_r, F_f, F_r = x.T
        z_rf, v_rf, z_rr, v_rr = road
        # eq. 2
        z_sf, z_sr = z_s - v.L_f * phi, z_s + v.L_r * phi
        v_sf, v_sr = v_s - v.L_f * w_s, v_s + v.L_r * w_s
        # vertical forces of each suspension on the body; F* acts with its vertical component
        F_susp_f = -v.k_sf * (z_sf - z_uf) - v.c_sf * (v_sf - v_uf) + F_f * self.sin_f
        F_susp_r = -v.k_sr * (z_sr - z_ur) - v.c_sr * (v_sr - v_ur) + F_r * self.sin_r
        # eq. 1
        a_s = (F_susp_f + F_susp_r) / v.m_s
        eps_s = (v.L_r * F_susp_r - v.L_f * F_susp_f) / v.I_sL
        a_uf = (-v.k_uf * (z_uf - z_rf) - v.c_uf * (v_uf - v_rf) - F_susp_f) / v.m_uf
        a_ur = (-v.k_ur * (z_ur - z_rr) - v.c_ur * (v_ur - v_rr) - F_susp_r) / v.m_ur
        # damper kinematics along the inclined axis, eq. 3-4 and the force lag
        z_mr_f, z_mr_r = (z_sf - z_uf) * self.sin_f, (z_sr - z_ur) * self.sin_r
        v_mr_f, v_mr_r = (v_sf - v_uf) * self.sin_f, (v_sr - v_ur) * self.sin_r
        F_bw_f = bouc_wen_force(v_mr_f, z_mr_f, p_f, alpha_bw[:, 0], c_bw[:, 0], self.bw)
        F_bw_r = bouc_wen_force(v_mr_r, z_mr_r, p_r, alpha_bw[:, 1], c_bw[:, 1], self.bw)
        dx = np.empty_like(x)
        dx[:, Z_S], dx[:, PHI_S], dx[:, Z_UF], dx[:, Z_UR] = v_s, w_s, v_uf, v_ur
        dx[:, V_S], dx[:, W_S], dx[:, V_UF], dx[:, V_UR] = a_s, eps_s, a_uf, a_ur
        dx[:, P_F] = bouc_wen_hysteresis_rate(v_mr_f, p_f, self.bw)
        dx[:, P_R] = bouc_wen_hysteresis_rate(v_mr_r, p_r, self.bw)
        dx[:, FS_F] = (F_bw_f - F_f) / self.bw.t_mr
        dx[:, FS_R] = (F_bw_r - F_r) / self.bw.t_mr
        kin = Kinematics(z_sf, z_sr, v_sf, v_sr, z_mr_f, z_mr_r, v_mr_f, v_mr_r,
                         a_s, eps_s, a_uf, a_ur)
        return dx, kin

    def step(self, x: np.ndarray, t: float, dt: float, substeps: int, road: BumpTrain,
             currents: np.ndarray) -> np.ndarray:
        """Advance x from t to t + dt with `substeps` classical RK4 steps, currents (N, 2) held."""
        alpha_bw, c_bw = bouc_wen_coefficients(currents, self.bw)
        h = dt / substeps
        for j in range(substeps):
            t0 = t + j * h
            k1, _ = self.derivative(x, road.displacement_velocity(t0), alpha_bw, c_bw)
            mid = road.displacement_velocity(t0 + 0.5 * h)
            k2, _ = self.derivative(x + (0.5 * h) * k1, mid, alpha_bw, c_bw)
            k3, _ = self.derivative(x + (0.5 * h) * k2, mid, alpha_bw, c_bw)
            k4, _ = self.derivative(x + h * k3, road.displacement_velocity(t0 + h), alpha_bw, c_bw)
            x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        return x

    def kinematics(self, x: np.ndarray, t: float, road: BumpTrain, currents: np.ndarray) -> Kinematics:
        """Accelerations and damper kinematics at state x, time t. The accelerations depend on
        the lagged forces F* (states) only, not on the current command."""
        alpha_bw, c_bw = bouc_wen_coefficients(currents, self.bw)
        return self.derivative(x, road.displacement_velocity(t), alpha_bw, c_bw)[1]


# ---------------------------------------------------------------------------------------------
# Linear model for the clipped-LQ design, eq. 11-15.
LQ_STATE_NAMES = ("z_uf-z_rf", "v_uf", "z_ur-z_rr", "v_ur", "z_sf-z_uf", "z_sr-z_ur", "v_s", "w_s")
LQ_V_S, LQ_W_S = 6, 7


def linear_model(v: VehicleParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (8x8), B_F (8x2) and B_r (8x4) of eq. 12-15 for x of eq. 11 and u_r = [z_rf, v_rf,
    z_rr, v_rr]. The columns of A are a_1..a_8 as printed in eq. 14; B_r follows from eq. 1."""
    Lf, Lr, ms, I = v.L_f, v.L_r, v.m_s, v.I_sL
    a1 = [0, -v.k_uf / v.m_uf, 0, 0, 0, 0, 0, 0]
    a2 = [1, -v.c_uf / v.m_uf - v.c_sf / v.m_uf, 0, 0, -1, 0, v.c_sf / ms, -Lf * v.c_sf / I]
    a3 = [0, 0, 0, -v.k_ur / v.m_ur, 0, 0, 0, 0]
    a4 = [0, 0, 1, -v.c_ur / v.m_ur - v.c_sr / v.m_ur, 0, -1, v.c_sr / ms, Lr * v.c_sr / I]
    a5 = [0, v.k_sf / v.m_uf, 0, 0, 0, 0, -v.k_sf / ms, Lf * v.k_sf / I]
    a6 = [0, 0, 0, v.k_sr / v.m_ur, 0, 0, -v.k_sr / ms, -Lr * v.k_sr / I]
    a7 = [0, v.c_sf / v.m_uf, 0, v.c_sr / v.m_ur, 1, 1, -v.c_sf / ms - v.c_sr / ms,
          Lf * v.c_sf / I - Lr * v.c_sr / I]
    a8 = [0, -Lf * v.c_sf / v.m_uf, 0, Lr * v.c_sr / v.m_ur, -Lf, Lr,
          Lf * v.c_sf / ms - Lr * v.c_sr / ms, -Lf ** 2 * v.c_sf / I - Lr ** 2 * v.c_sr / I]
    A = np.array([a1, a2, a3, a4, a5, a6, a7, a8], dtype=float).T
    sf, sr = v.sin_f, v.sin_r
    b1 = [0, -sf / v.m_uf, 0, 0, 0, 0, sf / ms, -Lf * sf / I]
    b2 = [0, 0, 0, -sr / v.m_ur, 0, 0, sr / ms, Lr * sr / I]
    B_F = np.array([b1, b2], dtype=float).T
    B_r = np.zeros((8, 4))
    B_r[0, 1] = -1.0                       # d(z_uf - z_rf)/dt = v_uf - v_rf
    B_r[1, 1] = v.c_uf / v.m_uf
    B_r[2, 3] = -1.0
    B_r[3, 3] = v.c_ur / v.m_ur
    return A, B_F, B_r
