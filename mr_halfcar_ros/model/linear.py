"""The linear half-car model of the clipped-LQ design and of the FxLMS secondary path,
eq. 11-15: passive suspension, damper forces as inputs, road displacement and velocity as
disturbances."""
from __future__ import annotations

import numpy as np

from mr_halfcar_ros.params import VehicleParams

LQ_STATE_NAMES = ("z_uf-z_rf", "v_uf", "z_ur-z_rr", "v_ur", "z_sf-z_uf", "z_sr-z_ur", "v_s", "w_s")
LQ_V_S, LQ_W_S = 6, 7


def linear_model(v: VehicleParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (8x8), B_F (8x2) and B_r (8x4) of eq. 12-15 for x of eq. 11 and u_r = [z_rf, v_rf,
    z_rr, v_rr]. The columns of A are a_1..a_8 as printed in eq. 14; B_r follows from eq. 1."""
    Lf, Lr, ms, I_sL = v.L_f, v.L_r, v.m_s, v.I_sL
    a1 = [0, -v.k_uf / v.m_uf, 0, 0, 0, 0, 0, 0]
    a2 = [1, -v.c_uf / v.m_uf - v.c_sf / v.m_uf, 0, 0, -1, 0, v.c_sf / ms, -Lf * v.c_sf / I_sL]
    a3 = [0, 0, 0, -v.k_ur / v.m_ur, 0, 0, 0, 0]
    a4 = [0, 0, 1, -v.c_ur / v.m_ur - v.c_sr / v.m_ur, 0, -1, v.c_sr / ms, Lr * v.c_sr / I_sL]
    a5 = [0, v.k_sf / v.m_uf, 0, 0, 0, 0, -v.k_sf / ms, Lf * v.k_sf / I_sL]
    a6 = [0, 0, 0, v.k_sr / v.m_ur, 0, 0, -v.k_sr / ms, -Lr * v.k_sr / I_sL]
    a7 = [0, v.c_sf / v.m_uf, 0, v.c_sr / v.m_ur, 1, 1, -v.c_sf / ms - v.c_sr / ms,
          Lf * v.c_sf / I_sL - Lr * v.c_sr / I_sL]
    a8 = [0, -Lf * v.c_sf / v.m_uf, 0, Lr * v.c_sr / v.m_ur, -Lf, Lr,
          Lf * v.c_sf / ms - Lr * v.c_sr / ms, -Lf ** 2 * v.c_sf / I_sL - Lr ** 2 * v.c_sr / I_sL]
    A = np.array([a1, a2, a3, a4, a5, a6, a7, a8], dtype=float).T
    sf, sr = v.sin_f, v.sin_r
    b1 = [0, -sf / v.m_uf, 0, 0, 0, 0, sf / ms, -Lf * sf / I_sL]
    b2 = [0, 0, 0, -sr / v.m_ur, 0, 0, sr / ms, Lr * sr / I_sL]
    B_F = np.array([b1, b2], dtype=float).T
    B_r = np.zeros((8, 4))
    B_r[0, 1] = -1.0                       # d(z_uf - z_rf)/dt = v_uf - v_rf
    B_r[1, 1] = v.c_uf / v.m_uf
    B_r[2, 3] = -1.0
    B_r[3, 3] = v.c_ur / v.m_ur
    return A, B_F, B_r
