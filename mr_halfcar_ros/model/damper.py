"""MR damper models: Bouc-Wen (plant, eq. 3-5) and tanh with its inverse (controller, eq. 6-7).

All functions are elementwise over numpy arrays (any shape, typically the scenario axis).
Kinematics (docs/model.md, "Damper kinematics"): z_mr, v_mr are piston stroke and velocity
along the damper axis.
"""
from __future__ import annotations

import numpy as np

from mr_halfcar_ros.elementwise import Elem, select
from mr_halfcar_ros.params import BoucWenParams, TanhParams


def bouc_wen_coefficients(i_mr: np.ndarray, bw: BoucWenParams) -> tuple[np.ndarray, np.ndarray]:
    """alpha_bw(i), c_bw(i): the cubic polynomials of eq. 5."""
    return cubic(i_mr, bw.alpha_poly), cubic(i_mr, bw.c_poly)


def cubic(x: Elem, coeffs: tuple[float, ...]) -> Elem:
    """c0 + c1 x + c2 x^2 + c3 x^3 by Horner's rule (scalars or arrays); coeffs has 4 entries
    (eq. 5)."""
    c0, c1, c2, c3 = coeffs
    return c0 + x * (c1 + x * (c2 + x * c3))


def bouc_wen_force(v_mr: Elem, z_mr: Elem, p: Elem, alpha_bw: Elem, c_bw: Elem,
                   k_bw: float) -> Elem:
    """Eq. 3 about static equilibrium: F = -(c_bw v + k_bw z + alpha_bw p).

    The paper's term k_bw (z - x_bw) adds the constant k_bw x_bw, a static preload that the
    equilibrium carries (0.0015 N with the paper's values); the model is written about
    equilibrium (docs/model.md, "Coordinates and signs"), so only its deviation k_bw z acts
    here. Plain arithmetic: works on scalars (inside the compiled plant kernel) and on arrays
    alike."""
    return -(c_bw * v_mr + k_bw * z_mr + alpha_bw * p)


def bouc_wen_hysteresis_rate(v_mr: Elem, p: Elem, gamma: float, beta: float, A: float,
                             n: float) -> Elem:
    """Eq. 4: p' = -gamma |v| p |p|^(n-1) - beta v |p|^n + A v (scalars or arrays)."""
    abs_p = np.abs(p)
    if n == 2.0:
        p_abs_n1 = abs_p
        abs_pn = abs_p * abs_p
    else:
        p_abs_n1 = abs_p ** (n - 1.0)
        abs_pn = abs_p ** n
    return -gamma * np.abs(v_mr) * p * p_abs_n1 - beta * v_mr * abs_pn + A * v_mr


def hysteresis_bound(bw: BoucWenParams) -> float:
    """|p| never exceeds (A / (beta + gamma))^(1/n) when it starts inside."""
    return (bw.A / (bw.beta + bw.gamma)) ** (1.0 / bw.n)


def tanh_force(i_mr: np.ndarray, z_mr: np.ndarray, v_mr: np.ndarray, th: TanhParams) -> np.ndarray:
    """Eq. 6: F = -(alpha0 + alpha1 sqrt(i)) tanh(beta v + gamma sign(z)) - c v - k z."""
    i_mr = np.maximum(i_mr, 0.0)
    return (-(th.alpha0 + th.alpha1 * np.sqrt(i_mr))
            * np.tanh(th.beta * v_mr + th.gamma * np.sign(z_mr))
            - th.c * v_mr - th.k * z_mr)


TANH_GUARD = 1e-9


def inverse_tanh_current(F_alg: np.ndarray, z_mr: np.ndarray, v_mr: np.ndarray, th: TanhParams,
                         i_max: float) -> np.ndarray:
    """Eq. 7: the current for which the tanh model gives the axial force F_alg, in [0, i_max]
    (inverse_tanh on numpy arrays)."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        return inverse_tanh(F_alg, z_mr, v_mr, th.alpha0, th.alpha1, th.beta, th.gamma, th.c,
                            th.k, i_max)


def inverse_tanh(F_alg: Elem, z_mr: Elem, v_mr: Elem, alpha0: float, alpha1: float, beta: float,
                 gamma: float, c: float, k: float, i_max: float) -> Elem:
    """Eq. 7 inverted for the current: alpha1 sqrt(i) = (-F - c v - k z) / tanh(beta v +
    gamma sign(z)) - alpha0. Where that is negative the damper cannot make F (it would have to
    push along the motion, or be softer than at 0 A): the current is 0, never the square of a
    negative number. Where |tanh| < 1e-9 the current has no effect on the force, and 0 A is
    returned. Non-finite inputs give 0 A. Scalars (compiled kernel) or arrays."""
    tanh_arg = np.tanh(beta * v_mr + gamma * np.sign(z_mr))
    small = abs(tanh_arg) < TANH_GUARD
    safe = select(small, 1.0, tanh_arg)
    root = (-F_alg - c * v_mr - k * z_mr) / safe - alpha0     # = alpha1 sqrt(i)
    root = select(small | ~np.isfinite(root), 0.0, np.maximum(root, 0.0))
    return np.minimum((root / alpha1) ** 2, i_max)          # overflow -> inf -> i_max


def average_damping_coefficient(th: TanhParams, i_max: float, v_ref: float, n_v: int = 401,
                                n_i: int = 41) -> float:
    """c_avg: slope of the least-squares line through the origin fitted to the tanh model's
    force-velocity characteristic (eq. 6, z = 0) averaged over currents uniform in [0, i_max],
    for piston velocities uniform in [-v_ref, v_ref]. This is the "fictitious damper equivalent
    to the averaged velocity-force characteristics" of Section 3.3."""
    v = np.linspace(-v_ref, v_ref, n_v)
    i = np.linspace(0.0, i_max, n_i)
    F_mean = tanh_force(i[:, None], np.zeros_like(v)[None, :], v[None, :], th).mean(axis=0)
    return float(-(F_mean @ v) / (v @ v))
