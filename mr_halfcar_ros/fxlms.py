"""Filtered-x LMS of Section 3.3 (eq. 19) and the secondary-path model it filters through."""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from .halfcar import LQ_V_S, LQ_W_S, linear_model
from .params import VehicleParams


class StateSpaceFilter:
    """A discrete SISO state-space filter run on N independent channels."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float, n: int) -> None:
        self.A, self.B = np.asarray(A, float), np.asarray(B, float).ravel()
        self.C, self.D = np.asarray(C, float).ravel(), float(np.asarray(D).ravel()[0])
        self.n = n
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None:
            self.x = np.zeros((self.n, self.A.shape[0]))
        else:
            self.x[mask] = 0.0

    def step(self, u: np.ndarray) -> np.ndarray:
        # row-wise products and sums (not BLAS): each channel's arithmetic is the same for any N,
        # so a batch of N reproduces N single runs bit for bit
        y = np.sum(self.x * self.C, axis=1) + self.D * u
        self.x = np.sum(self.x[:, None, :] * self.A, axis=2) + u[:, None] * self.B
        return y

    @classmethod
    def identity(cls, n: int) -> "StateSpaceFilter":
        return cls(np.zeros((1, 1)), np.zeros(1), np.zeros(1), 1.0, n)


def rear_secondary_path(vehicle: VehicleParams, c_avg: float, T: float) -> tuple[np.ndarray, ...]:
    """T_hat(z^-1): rear damper axial force -> pitch rate w_s of the linear model (eq. 12-15)
    with the fictitious damper c_avg added at the rear, zero-order-hold discretised at T."""
    A, B_F, _ = linear_model(vehicle)
    # F_avg = -c_avg v_mr,r, v_mr,r = sin(alpha_r) (v_s + L_r w_s - v_ur); state 3 is v_ur
    v_mr_r = np.zeros(8)
    v_mr_r[LQ_V_S], v_mr_r[LQ_W_S], v_mr_r[3] = vehicle.sin_r, vehicle.sin_r * vehicle.L_r, -vehicle.sin_r
    A_avg = A - c_avg * np.outer(B_F[:, 1], v_mr_r)
    C = np.zeros((1, 8))
    C[0, LQ_W_S] = 1.0
    return zoh(A_avg, B_F[:, [1]], C, np.zeros((1, 1)), T)


def zoh(A, B, C, D, T: float) -> tuple[np.ndarray, ...]:
    """Zero-order-hold discretisation: expm(T [[A, B], [0, 0]]) = [[Ad, Bd], [0, I]], the same
    arithmetic as scipy.signal.cont2discrete(method='zoh') (test_fxlms compares them), without
    importing scipy.signal (~1 s of the controller's start-up)."""
    n, m = A.shape[0], B.shape[1]
    em = np.vstack((np.hstack((A, B)), np.zeros((m, n + m))))
    ms = expm(T * em)[:n, :]
    return ms[:, :n], ms[:, n:], C, D


class FxLMS:
    """Adaptive FIR y(n) = h(n)' u(n) on the reference u, updated by eq. 19:
    h(n+1) = gamma h(n) - mu e(n) r(n) / (r(n)' r(n) + zeta), r = T_hat * u."""

    def __init__(self, n: int, taps: int, mu: float, leakage: float, zeta: float,
                 secondary_path: StateSpaceFilter) -> None:
        self.n, self.taps = n, taps
        self.mu, self.leakage, self.zeta = mu, leakage, zeta
        self.path = secondary_path
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None:
            self.h = np.zeros((self.n, self.taps))
            self.u = np.zeros((self.n, self.taps))     # newest sample first
            self.r = np.zeros((self.n, self.taps))
        else:
            for a in (self.h, self.u, self.r):
                a[mask] = 0.0
        self.path.reset(mask)

    def output(self, u: np.ndarray) -> np.ndarray:
        """Shift in the reference sample u(n) and return y(n) = h(n)' u(n)."""
        self.u[:, 1:] = self.u[:, :-1]
        self.u[:, 0] = u
        self.r[:, 1:] = self.r[:, :-1]
        self.r[:, 0] = self.path.step(u)
        return np.sum(self.h * self.u, axis=1)

    def update(self, e: np.ndarray) -> None:
        """Adapt with the error e(n) measured at this instant."""
        norm = np.sum(self.r * self.r, axis=1) + self.zeta
        self.h = self.leakage * self.h - (self.mu * e / norm)[:, None] * self.r
