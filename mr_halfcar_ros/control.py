"""Semi-active control laws of Section 3 behind one small interface, and the controller runtime
that the controller node and the batch engine share.

Every law turns Estimates (one entry per scenario) into desired axial damper forces F_alg and then
currents through the inverse tanh model (eq. 7). All of them work on N scenarios at once;
`backend` (backend.py) picks the compiled kernels or numpy for the per-sample arithmetic.
"""
from __future__ import annotations

import numpy as np

from .backend import compiled_kernels
from .damper import average_damping_coefficient, inverse_tanh_current
from .fxlms import FxLMS, StateSpaceFilter, rear_secondary_path
from .lq import skyhook2d_gains
from .params import ALGORITHMS, ControllerParams, ModelParams
from .signals import Estimates, GroundTruth, SensorReadings
from .estimator import VelocityEstimator
from .safety import safe_currents


class Controller:
    """Estimates in, two currents (N, 2) out; `reset` forgets adaptive state."""
    name = "base"

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int, backend: str = "auto") -> None:
        self.cp, self.mp, self.n, self.backend = cp, mp, n, backend
        self.i_max = mp.bouc_wen.i_max
        self._kernels = compiled_kernels(backend)
        th = mp.tanh
        self._tanh = (th.alpha0, th.alpha1, th.beta, th.gamma, th.c, th.k)

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def step(self, est: Estimates) -> np.ndarray:
        F_f, F_r = self.desired_forces(est)
        if self._kernels is not None:
            return self._kernels.inverse_tanh_currents(
                np.ascontiguousarray(F_f, dtype=float), np.ascontiguousarray(F_r, dtype=float),
                est.z_mr_f, est.z_mr_r, est.v_mr_f, est.v_mr_r, self._tanh, self.i_max)
        th = self.mp.tanh
        return np.stack([inverse_tanh_current(F_f, est.z_mr_f, est.v_mr_f, th, self.i_max),
                         inverse_tanh_current(F_r, est.z_mr_r, est.v_mr_r, th, self.i_max)], axis=-1)

    def reset(self, mask: np.ndarray | None = None) -> None:
        pass


class Passive(Controller):
    """Constant current on both dampers (0 A: the soft reference of eq. 24-27)."""
    name = "passive"

    def step(self, est: Estimates) -> np.ndarray:
        return np.full((self.n, 2), self.cp.passive_current)


class Skyhook(Controller):
    """Quarter-car Skyhook, eq. 8: F_alg = -g_vs v_s at each body point."""
    name = "skyhook"

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        return -self.cp.g_f * est.v_sf, -self.cp.g_r * est.v_sr


class Skyhook2D(Controller):
    """2-D Skyhook (clipped LQ), eq. 18: F_alg = -g_vs v_s - g_ws w_s, gains from eq. 9-17."""

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int, variant: str,
                 backend: str = "auto") -> None:
        super().__init__(cp, mp, n, backend)
        self.name = f"skyhook2d_{variant}"
        self.gains = skyhook2d_gains(mp.vehicle, variant, cp.s_vs, cp.s_ws, cp.s_F)

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        (g_vs_f, g_ws_f), (g_vs_r, g_ws_r) = self.gains
        return (-g_vs_f * est.v_s - g_ws_f * est.w_s, -g_vs_r * est.v_s - g_ws_r * est.w_s)


def c_avg_of(cp: ControllerParams, mp: ModelParams) -> float:
    """The fictitious rear damper: the parameter, or (c_avg < 0) the tanh-model average."""
    if cp.c_avg >= 0.0:
        return cp.c_avg
    return average_damping_coefficient(mp.tanh, mp.bouc_wen.i_max, cp.c_avg_v_ref)


class MixedFxLMS(Controller):
    """Section 3.3: front quarter-car Skyhook; rear F_alg,r = h' v_uf + F_avg with the FIR h
    adapted by FxLMS (eq. 19) on the pitch rate w_s, F_avg = -c_avg v_mr,r."""
    name = "mixed_fxlms"

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int, backend: str = "auto") -> None:
        super().__init__(cp, mp, n, backend)
        self.c_avg = c_avg_of(cp, mp)
        T = 1.0 / mp.timing.control_rate_hz
        path = StateSpaceFilter(*rear_secondary_path(mp.vehicle, self.c_avg, T), n=n, backend=backend)
        self.fxlms = FxLMS(n, cp.fxlms_taps, cp.fxlms_mu, cp.fxlms_leakage, cp.fxlms_zeta, path,
                           cp.fxlms_weight_limit, backend)
        self.weight_resets = 0                # filters reset by the fxlms_weight_limit check

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        F_f = -self.cp.g_f * est.v_sf
        F_r = self.fxlms.output(est.v_uf) - self.c_avg * est.v_mr_r
        ok = self.fxlms.update(est.w_s)
        if not ok.all():                  # diverged (or fed garbage): start that filter afresh
            self.fxlms.reset(~ok)
            self.weight_resets += int((~ok).sum())
        return F_f, F_r

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.fxlms.reset(mask)

    def adopt(self, old: "MixedFxLMS") -> None:
        """Keep the learnt filter across a gain change when its length and path are unchanged."""
        if old.fxlms.taps == self.fxlms.taps and old.c_avg == self.c_avg and old.n == self.n:
            # copies: the kernels update these arrays in place
            self.fxlms.h, self.fxlms.u, self.fxlms.r = (old.fxlms.h.copy(), old.fxlms.u.copy(),
                                                        old.fxlms.r.copy())
            self.fxlms.path.x = old.fxlms.path.x.copy()
            self.weight_resets = old.weight_resets


def make_controller(cp: ControllerParams, mp: ModelParams, n: int,
                    previous: Controller | None = None, backend: str = "auto") -> Controller:
    """The controller for `cp.algorithm`. With `previous` of the same algorithm, learnt state
    (the FxLMS filter) carries over; any other switch starts that state from zero."""
    if cp.algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {cp.algorithm!r}; allowed: {', '.join(ALGORITHMS)}")
    if cp.algorithm == "passive":
        ctrl: Controller = Passive(cp, mp, n, backend)
    elif cp.algorithm == "skyhook":
        ctrl = Skyhook(cp, mp, n, backend)
    elif cp.algorithm.startswith("skyhook2d_"):
        ctrl = Skyhook2D(cp, mp, n, cp.algorithm.removeprefix("skyhook2d_"), backend)
    else:
        ctrl = MixedFxLMS(cp, mp, n, backend)
        if isinstance(previous, MixedFxLMS):
            ctrl.adopt(previous)
    return ctrl


class ControllerRuntime:
    """The embedded controller's loop: at every plant sample it updates the velocity estimator;
    at every control instant (each `control_every`-th sample) it runs the control law.

    Safety (safety.py): an implausible sample is rejected per scenario (counted in `rejected`,
    the estimator holds its last good state); every command is finite and in [0, i_max] (a
    non-finite one becomes cp.failsafe_current, counted in `unsafe_outputs`); a scenario whose
    samples were all rejected for longer than cp.sensor_timeout is blind and gets the fail-safe
    current (`blind_commands`); a diverged FxLMS filter is reset (MixedFxLMS.weight_resets).
    None of it changes a fault-free run."""

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int, backend: str = "auto") -> None:
        self.mp, self.n, self.backend = mp, n, backend
        self.control_every = mp.timing.control_every
        self.estimator = VelocityEstimator(mp, cp, n, backend)
        self.cp = cp
        self.controller = make_controller(cp, mp, n, backend=backend)
        self.i_max = mp.bouc_wen.i_max
        self.rejected = 0                     # scenario-samples rejected as implausible
        self.bad_run = np.zeros(n, dtype=np.int64)   # consecutive rejected samples per scenario
        self.blind_commands = 0               # commands replaced by the fail-safe current
        self.unsafe_outputs = 0               # commands that were not finite or out of range

    @property
    def weight_resets(self) -> int:
        return getattr(self.controller, "weight_resets", 0)

    def set_params(self, cp: ControllerParams) -> None:
        """Takes effect at the next control instant (see make_controller for adaptive state)."""
        self.estimator.set_params(cp)
        self.controller = make_controller(cp, self.mp, self.n, previous=self.controller,
                                          backend=self.backend)
        self.cp = cp

    def reset(self) -> None:
        """A new segment: estimator and adaptive state from rest."""
        self.estimator.reset()
        self.controller.reset()

    def on_sample(self, k: int, readings: SensorReadings | np.ndarray | None,
                  truth: GroundTruth | None = None) -> np.ndarray | None:
        """Sample k of the segment (readings: the record or (N, 7) in its field order); returns
        currents (N, 2) at control instants, else None."""
        if self.cp.ideal_sensing:
            if truth is None:
                raise ValueError("ideal_sensing needs the ground truth")
        else:
            self.update_estimates(readings)
        if k % self.control_every:
            return None
        est = Estimates.from_truth(truth) if self.cp.ideal_sensing else self.estimator.estimates
        return self.command(est)

    def update_estimates(self, readings: SensorReadings | np.ndarray) -> None:
        """The estimator's part of a sample (each one, control instant or not); rejected samples
        are counted and timed (`blind`)."""
        valid = self.estimator.update(readings)
        if not valid.all():
            self.rejected += int((~valid).sum())
            self.bad_run = np.where(valid, 0, self.bad_run + 1)
        elif self.rejected:
            self.bad_run[:] = 0

    def command(self, est: Estimates) -> np.ndarray:
        """The control law on `est`, through the output guard (safety.safe_currents)."""
        out = self.controller.step(est)
        safe = safe_currents(out, self.i_max, self.cp.failsafe_current)
        if safe is not out:
            self.unsafe_outputs += int(np.sum(~((out >= 0.0) & (out <= self.i_max))))
        if self.rejected:
            blind = self.blind
            if blind.any():               # only rejected samples for sensor_timeout: blind
                safe = np.where(blind[:, None], self.cp.failsafe_current, safe)
                self.blind_commands += int(blind.sum())
        return safe

    @property
    def blind(self) -> np.ndarray:
        """(N,) bool: every sample of the last `sensor_timeout` s was rejected; the estimates are
        stale and the commands are the fail-safe current until a good sample comes."""
        return self.bad_run * self.mp.timing.dt > self.cp.sensor_timeout


def warm_up(mp: ModelParams, cp: ControllerParams) -> None:
    """Load (or, on a fresh machine, compile) the kernels of a one-scenario controller before
    its first real sample, which otherwise pays for them: ~0.1 s from numba's disk cache, ~2 s
    without, longer than a plant's command timeout may allow. mixed_fxlms uses them all."""
    rt = ControllerRuntime(cp.replace(algorithm="mixed_fxlms", ideal_sensing=False), mp, 1)
    at_rest = np.zeros((1, 7))
    at_rest[0, [0, 1, 3, 4]] = mp.vehicle.g        # the accelerometers read +g at rest
    for k in range(mp.timing.control_every + 1):   # control instants and the samples between
        rt.on_sample(k, at_rest)
