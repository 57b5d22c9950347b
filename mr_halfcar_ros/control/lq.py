"""Two-dimensional Skyhook as clipped LQ control, eq. 9-18."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from mr_halfcar_ros.model.linear import LQ_V_S, LQ_W_S, linear_model
from mr_halfcar_ros.params import VehicleParams


def lq_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray,
            R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """G = R^-1 B' P (eq. 17) with P from A'P + PA - P B R^-1 B' P + Q = 0 (eq. 16, the standard
    sign; the paper prints + before the quadratic term)."""
    from scipy.linalg import solve_continuous_are  # here: a command start need not load it
    P = solve_continuous_are(A, B, Q, R)
    G = np.linalg.solve(R, B.T @ P)
    return G, P


def care_residual(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                  P: np.ndarray) -> np.ndarray:
    """Left side of the CARE of eq. 16, A'P + PA - P B R^-1 B' P + Q (zero at the solution)."""
    return A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q


def bryson_weights(s_x: ArrayLike, s_F: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 10: Q = S_x^-2, R = S_F^-2; an infinite limit gives a zero weight."""
    return np.diag(1.0 / np.asarray(s_x, float) ** 2), np.diag(1.0 / np.asarray(s_F, float) ** 2)


def skyhook2d_gains(vehicle: VehicleParams, variant: str, s_vs: float, s_ws: float,
                    s_F: float) -> np.ndarray:
    """[[g_vs_f, g_ws_f], [g_vs_r, g_ws_r]] of eq. 18: the v_s and w_s columns of G.
    variant 'heave' weights v_s only, 'pitch' weights w_s only."""
    s_x = np.full(8, np.inf)
    if variant == "heave":
        s_x[LQ_V_S] = s_vs
    elif variant == "pitch":
        s_x[LQ_W_S] = s_ws
    else:
        raise ValueError(f"variant must be 'heave' or 'pitch', not {variant!r}")
    A, B_F, _ = linear_model(vehicle)
    Q, R = bryson_weights(s_x, [s_F, s_F])
    G, _ = lq_gain(A, B_F, Q, R)
    return G[:, [LQ_V_S, LQ_W_S]]
