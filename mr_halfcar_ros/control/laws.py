"""The paper's semi-active control laws of Section 3 on the public interface (interface.py;
the registry that names them is registry.py, the runtime that runs them runtime.py).

Every law turns Estimates (one entry per scenario) into desired axial damper forces F_alg and then
currents through the inverse tanh model (eq. 7). All of them work on N scenarios at once;
`kernels` (accel.backend.kernels_for: the compiled kernels, or None for numpy) runs the
per-sample arithmetic.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from types import ModuleType

import numpy as np

from mr_halfcar_ros.control.fxlms import FxLMS, StateSpaceFilter, rear_secondary_path
from mr_halfcar_ros.control.interface import Controller, RowLaw
from mr_halfcar_ros.control.lq import skyhook2d_gains
from mr_halfcar_ros.elementwise import Elem
from mr_halfcar_ros.entry import compiled_entry
from mr_halfcar_ros.model.damper import average_damping_coefficient
from mr_halfcar_ros.params import ControllerParams, LawValue, ModelParams
from mr_halfcar_ros.signals import Estimates

__all__ = ["Controller", "MixedFxLMS", "Passive", "Skyhook", "Skyhook2D", "Skyhook2DHeave",
           "Skyhook2DPitch", "c_avg_of"]


class Passive(Controller):
    """Constant current on both dampers, i_f = i_r = passive_current (0 A: the soft reference
    of eq. 24-27; the registry's name passive_<i>A sets passive_current = i)."""
    name = "passive"
    output = "current"

    def step(self, est: Estimates) -> np.ndarray:
        return np.full((self.n, 2), self.cp.passive_current)

    def compiled_rows(self) -> RowLaw | None:
        if (type(self).step is not Passive.step or "step" in vars(self)
                or self.kernels is None):
            return None
        return _row_law(self, LAW_PASSIVE, self.cp.passive_current)


# The linear laws' formulas, on rows of N scenarios here and compiled for one scenario in
# accel/kernels.py (law_currents_one, which the laws' compiled_step calls with their formula
# number and four gains); with the passive and the FxLMS laws, the formulas the batch engine's
# compiled closed loop runs per scenario (accel/closed_loop.py, compiled_rows).
LAW_SKYHOOK, LAW_SKYHOOK2D, LAW_PASSIVE, LAW_FXLMS = 0, 1, 2, 3


def _row_law(law: Controller, formula: int, *gains: float, fxlms: FxLMS | None = None,
             c_avg: float = 0.0) -> RowLaw:
    """compiled_rows' RowLaw of `law`: its formula, the gains padded to four."""
    g = np.zeros(4)
    g[:len(gains)] = gains
    return RowLaw(formula, g, law._tanh, fxlms, c_avg)
_EST_ROW = np.zeros((1, len(Estimates.names())))   # the type of the estimator's rows


def skyhook_forces(g_f: float, g_r: float, v_sf: Elem, v_sr: Elem) -> tuple[Elem, Elem]:
    """Eq. 8 at the front and rear body points: F_alg = -g v_s{f,r}."""
    return -g_f * v_sf, -g_r * v_sr


def skyhook2d_forces(g_vs_f: float, g_ws_f: float, g_vs_r: float, g_ws_r: float, v_s: Elem,
                     w_s: Elem) -> tuple[Elem, Elem]:
    """Eq. 18 for each damper: F_alg = -g_vs v_s - g_ws w_s."""
    return -g_vs_f * v_s - g_ws_f * w_s, -g_vs_r * v_s - g_ws_r * w_s


def _linear_step(law: Controller, formula: int,
                 gains: tuple[float, ...]) -> Callable[[np.ndarray], np.ndarray] | None:
    """compiled_step of a linear law: kernels.law_currents_one's compiled entry (entry.py) with
    the law's formula and gains bound."""
    kernels = law.kernels
    if kernels is None or law.n != 1:
        return None
    args = (formula, gains, law._tanh, law.i_max)
    entry = compiled_entry(kernels.law_currents_one, (_EST_ROW, *args))
    return lambda est: entry(est, *args)


class Skyhook(Controller):
    """Quarter-car Skyhook, eq. 8: F_alg = -g_vs v_s at each body point."""
    name = "skyhook"

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 8 at the front and rear body points."""
        return skyhook_forces(self.cp.g_f, self.cp.g_r, est.v_sf, est.v_sr)

    def compiled_step(self) -> Callable[[np.ndarray], np.ndarray] | None:
        if not self._is_own_formula(Skyhook):
            return None
        return _linear_step(self, LAW_SKYHOOK, (self.cp.g_f, self.cp.g_r, 0.0, 0.0))

    def compiled_rows(self) -> RowLaw | None:
        if not self._is_own_formula(Skyhook) or self.kernels is None:
            return None
        return _row_law(self, LAW_SKYHOOK, self.cp.g_f, self.cp.g_r)


class Skyhook2D(Controller):
    """2-D Skyhook (clipped LQ), eq. 18: F_alg = -g_vs v_s - g_ws w_s, gains from eq. 9-17."""
    variant = ""

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int,
                 kernels: ModuleType | None = None,
                 values: Mapping[str, LawValue] | None = None) -> None:
        super().__init__(cp, mp, n, kernels, values)
        variant = self.variant
        self.gains = skyhook2d_gains(mp.vehicle, variant, cp.s_vs, cp.s_ws, cp.s_F)

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 18 for each damper."""
        (g_vs_f, g_ws_f), (g_vs_r, g_ws_r) = self.gains
        return skyhook2d_forces(g_vs_f, g_ws_f, g_vs_r, g_ws_r, est.v_s, est.w_s)

    def compiled_step(self) -> Callable[[np.ndarray], np.ndarray] | None:
        if not self._is_own_formula(Skyhook2D):
            return None
        (g_vs_f, g_ws_f), (g_vs_r, g_ws_r) = self.gains
        return _linear_step(self, LAW_SKYHOOK2D,
                            (float(g_vs_f), float(g_ws_f), float(g_vs_r), float(g_ws_r)))

    def compiled_rows(self) -> RowLaw | None:
        if not self._is_own_formula(Skyhook2D) or self.kernels is None:
            return None
        (g_vs_f, g_ws_f), (g_vs_r, g_ws_r) = self.gains
        return _row_law(self, LAW_SKYHOOK2D, g_vs_f, g_ws_f, g_vs_r, g_ws_r)


class Skyhook2DHeave(Skyhook2D):
    """Eq. 18 with the heave LQ design (Bryson limit s_vs on v_s, eq. 10)."""
    name = "skyhook2d_heave"
    variant = "heave"


class Skyhook2DPitch(Skyhook2D):
    """Eq. 18 with the pitch LQ design (Bryson limit s_ws on w_s, eq. 10)."""
    name = "skyhook2d_pitch"
    variant = "pitch"


def c_avg_of(cp: ControllerParams, mp: ModelParams) -> float:
    """The fictitious rear damper: the parameter, or (c_avg < 0) the tanh-model average."""
    if cp.c_avg >= 0.0:
        return cp.c_avg
    return average_damping_coefficient(mp.tanh, mp.bouc_wen.i_max, cp.c_avg_v_ref)


class MixedFxLMS(Controller):
    """Section 3.3: front quarter-car Skyhook; rear F_alg,r = h' v_uf + F_avg with the FIR h
    adapted by FxLMS (eq. 19) on the pitch rate w_s, F_avg = -c_avg v_mr,r."""
    name = "mixed_fxlms"

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int,
                 kernels: ModuleType | None = None,
                 values: Mapping[str, LawValue] | None = None) -> None:
        super().__init__(cp, mp, n, kernels, values)
        self.c_avg = c_avg_of(cp, mp)
        T = 1.0 / mp.timing.control_rate_hz
        path = StateSpaceFilter(*rear_secondary_path(mp.vehicle, self.c_avg, T), n=n,
                                kernels=kernels)
        self.fxlms = FxLMS(n, cp.fxlms_taps, cp.fxlms_mu, cp.fxlms_leakage, cp.fxlms_zeta, path,
                           cp.fxlms_weight_limit, kernels)
        self.weight_resets = 0                # filters reset by the fxlms_weight_limit check

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        """Front eq. 8; rear FIR output plus F_avg, then one FxLMS update (eq. 19) on w_s."""
        F_f = -self.cp.g_f * est.v_sf
        F_r = self.fxlms.output(est.v_uf) - self.c_avg * est.v_mr_r
        ok = self.fxlms.update(est.w_s)
        if not ok.all():                  # diverged (or fed garbage): start that filter afresh
            self.fxlms.reset(~ok)
            self.weight_resets += int((~ok).sum())
        return F_f, F_r

    def compiled_step(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """desired_forces and eq. 7 in one call of kernels.fxlms_currents_one on this law's
        filter state (its arrays are looked up at each call: reset and adopt replace them)."""
        if not self._is_own_formula(MixedFxLMS) or self.kernels is None or self.n != 1:
            return None
        f, path = self.fxlms, self.fxlms.path
        entry = compiled_entry(self.kernels.fxlms_currents_one, (
            _EST_ROW, self.cp.g_f, self.c_avg, f.h, f.u, f.r, path.x, path.A, path.B, path.C,
            path.D, f.mu, f.leakage, f.zeta, f.weight_limit, self._tanh, self.i_max))
        one = np.ones(1, dtype=bool)

        def step(est: np.ndarray) -> np.ndarray:
            out, ok = entry(est, self.cp.g_f, self.c_avg, f.h, f.u, f.r, path.x, path.A,
                            path.B, path.C, path.D, f.mu, f.leakage, f.zeta, f.weight_limit,
                            self._tanh, self.i_max)
            if not ok:                    # diverged: as desired_forces, start it afresh
                f.reset(one)
                self.weight_resets += 1
            return out
        return step

    def compiled_rows(self) -> RowLaw | None:
        f = self.fxlms
        if (not self._is_own_formula(MixedFxLMS) or self.kernels is None
                or type(f) is not FxLMS or type(f.path) is not StateSpaceFilter):
            return None                      # (a filter of a class of its own: its own output)
        return _row_law(self, LAW_FXLMS, self.cp.g_f, fxlms=f, c_avg=self.c_avg)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.fxlms.reset(mask)

    def adopt(self, old: Controller) -> None:
        """Keep the learnt filter across a gain change when its length and path are unchanged."""
        if (isinstance(old, MixedFxLMS) and old.fxlms.taps == self.fxlms.taps
                and old.c_avg == self.c_avg and old.n == self.n):
            # copies: the kernels update these arrays in place
            self.fxlms.h, self.fxlms.u, self.fxlms.r = (old.fxlms.h.copy(), old.fxlms.u.copy(),
                                                        old.fxlms.r.copy())
            self.fxlms.path.x = old.fxlms.path.x.copy()
            self.weight_resets = old.weight_resets
