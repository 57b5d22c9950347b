"""Filtered-x LMS of Section 3.3 (eq. 19) and the secondary-path model it filters through.

The per-sample arithmetic is written once (state_space_step, fir_output, fxlms_update) for one
channel's scalars or for rows of N channels, and compiled per channel in kernels.py. Sums run
in tap order in an explicit loop, so a channel's numbers do not depend on N or on the backend."""
from __future__ import annotations

from types import ModuleType

import numpy as np

from mr_halfcar_ros.elementwise import Elem
from mr_halfcar_ros.model.linear import LQ_V_S, LQ_W_S, linear_model
from mr_halfcar_ros.params import VehicleParams


def state_space_step(x: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float,
                     u: Elem, work: np.ndarray) -> Elem:
    """y = C x + D u, then x <- A x + B u, for one channel (x[i] scalars) or N (x[i] rows)."""
    n = A.shape[0]
    y = C[0] * x[0]
    for i in range(1, n):
        y = y + C[i] * x[i]
    y = y + D * u
    for i in range(n):
        acc = A[i, 0] * x[0]
        for j in range(1, n):
            acc = acc + A[i, j] * x[j]
        work[i] = acc + B[i] * u
    for i in range(n):
        x[i] = work[i]
    return y


def fir_output(h: np.ndarray, u_buf: np.ndarray, r_buf: np.ndarray, u: Elem, r: Elem) -> Elem:
    """Shift the reference u and its filtered version r into the delay lines (newest first) and
    return y = h' u_buf."""
    for i in range(u_buf.shape[0] - 1, 0, -1):
        u_buf[i] = u_buf[i - 1]
        r_buf[i] = r_buf[i - 1]
    u_buf[0] = u
    r_buf[0] = r
    y = h[0] * u_buf[0]
    for i in range(1, h.shape[0]):
        y = y + h[i] * u_buf[i]
    return y


def fxlms_update(h: np.ndarray, r_buf: np.ndarray, e: Elem, mu: float, leakage: float,
                 zeta: float, limit: float) -> Elem:
    """Eq. 19 in place: h <- gamma h - mu e r / (r'r + zeta). Returns whether the filter is still
    sane: finite with every |tap| <= limit (NaN compares False)."""
    norm = r_buf[0] * r_buf[0]
    for i in range(1, r_buf.shape[0]):
        norm = norm + r_buf[i] * r_buf[i]
    step = mu * e / (norm + zeta)
    ok = True
    for i in range(h.shape[0]):
        h[i] = leakage * h[i] - step * r_buf[i]
        ok = ok & (abs(h[i]) <= limit)
    return ok


class StateSpaceFilter:
    """A discrete SISO state-space filter run on N independent channels."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float | np.ndarray, n: int,
                 kernels: ModuleType | None = None) -> None:
        self.A, self.B = np.ascontiguousarray(A, float), np.asarray(B, float).ravel().copy()
        self.C, self.D = np.asarray(C, float).ravel().copy(), float(np.asarray(D).ravel()[0])
        self.n = n
        self._kernels = kernels
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None:
            self.x = np.zeros((self.n, self.A.shape[0]))
        else:
            self.x[mask] = 0.0

    def step(self, u: np.ndarray) -> np.ndarray:
        """y(n) for the inputs u(n) (N,); the state moves on."""
        u = np.ascontiguousarray(u, dtype=float)
        if self._kernels is not None:
            return self._kernels.state_space_steps(self.x, self.A, self.B, self.C, self.D, u)
        x = self.x.T
        return state_space_step(x, self.A, self.B, self.C, self.D, u, np.empty_like(x))

    @classmethod
    def identity(cls, n: int, kernels: ModuleType | None = None) -> StateSpaceFilter:
        return cls(np.zeros((1, 1)), np.zeros(1), np.zeros(1), 1.0, n, kernels)


def rear_secondary_path(vehicle: VehicleParams, c_avg: float,
                        T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """T_hat(z^-1): rear damper axial force -> pitch rate w_s of the linear model (eq. 12-15)
    with the fictitious damper c_avg added at the rear, zero-order-hold discretised at T."""
    A, B_F, _ = linear_model(vehicle)
    # F_avg = -c_avg v_mr,r, v_mr,r = sin(alpha_r) (v_s + L_r w_s - v_ur); state 3 is v_ur
    v_mr_r = np.zeros(8)
    v_mr_r[LQ_V_S], v_mr_r[LQ_W_S], v_mr_r[3] = (vehicle.sin_r, vehicle.sin_r * vehicle.L_r,
                                                 -vehicle.sin_r)
    A_avg = A - c_avg * np.outer(B_F[:, 1], v_mr_r)
    C = np.zeros((1, 8))
    C[0, LQ_W_S] = 1.0
    return zoh(A_avg, B_F[:, [1]], C, np.zeros((1, 1)), T)


def zoh(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
        T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: expm(T [[A, B], [0, 0]]) = [[Ad, Bd], [0, I]], the same
    arithmetic as scipy.signal.cont2discrete(method='zoh') (test_fxlms compares them), without
    importing scipy.signal (~1 s of the controller's start-up)."""
    n, m = A.shape[0], B.shape[1]
    em = np.vstack((np.hstack((A, B)), np.zeros((m, n + m))))
    from scipy.linalg import expm  # here: scipy.linalg costs a command start ~0.2 s
    ms = expm(T * em)[:n, :]
    return ms[:, :n], ms[:, n:], C, D


class FxLMS:
    """Adaptive FIR y(n) = h(n)' u(n) on the reference u, updated by eq. 19:
    h(n+1) = gamma h(n) - mu e(n) r(n) / (r(n)' r(n) + zeta), r = T_hat * u."""

    def __init__(self, n: int, taps: int, mu: float, leakage: float, zeta: float,
                 secondary_path: StateSpaceFilter, weight_limit: float = np.inf,
                 kernels: ModuleType | None = None) -> None:
        self.n, self.taps = n, taps
        self.mu, self.leakage, self.zeta = mu, leakage, zeta
        self.weight_limit = weight_limit
        self.path = secondary_path
        self._kernels = kernels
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
        u = np.ascontiguousarray(u, dtype=float)
        r = self.path.step(u)
        if self._kernels is not None:
            return self._kernels.fir_outputs(self.h, self.u, self.r, u, r)
        return fir_output(self.h.T, self.u.T, self.r.T, u, r)

    def update(self, e: np.ndarray) -> np.ndarray:
        """Adapt with the error e(n) measured at this instant. Returns (N,) bool: which filters
        are still sane (finite, every |tap| <= weight_limit)."""
        e = np.ascontiguousarray(e, dtype=float)
        if self._kernels is not None:
            return self._kernels.fxlms_updates(self.h, self.r, e, self.mu, self.leakage,
                                               self.zeta, self.weight_limit)
        with np.errstate(invalid="ignore", over="ignore"):
            h = self.h.T
            return np.broadcast_to(fxlms_update(h, self.r.T, e, self.mu, self.leakage, self.zeta,
                                                self.weight_limit), (self.n,)).copy()
