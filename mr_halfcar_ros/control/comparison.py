"""The literature's usual comparison laws, written on the public interface (interface.py) only,
as a user's law would be: Groundhook, hybrid Skyhook-Groundhook, on-off Skyhook and
acceleration-driven damping (ADD). Each acts at the front and the rear damper separately, with
the damper's own body point (v_sf, v_sr) and wheel (v_uf, v_ur).

Signs (docs/model.md): the axial damper force F acts on the body (on the wheel: -F), and the
damper dissipates when F v_mr < 0 (eq. 6: F = -(...) tanh(beta v_mr + ...) - c v_mr). A desired
force the damper cannot make (F_alg v_mr > 0) gives 0 A through eq. 7: that is the semi-active
clipping of the force laws. The defaults are the pattern-search optima of docs/controllers.md
(sensor-based estimator), except on-off Skyhook's textbook i_on = i_max: its optimum is 0 A,
i.e. it does not beat passive 0 A here.
"""
from __future__ import annotations

from collections.abc import Mapping
from types import ModuleType

import numpy as np

from mr_halfcar_ros.control.interface import Controller, LawParam
from mr_halfcar_ros.params import ControllerParams, LawValue, ModelParams
from mr_halfcar_ros.signals import Estimates


def _gain(name: str, default: float, doc: str) -> LawParam:
    return LawParam(name, float, default, doc + ", N s/m", lo=0.0, hi=1e5)


def _current(name: str, default: float, doc: str) -> LawParam:
    return LawParam(name, float, default, doc + ", A", lo=0.0, hi=1.33)


class Groundhook(Controller):
    """Groundhook: a damper from each wheel to the ground, F_alg = +g_u v_u on the body, i.e.
    -g_u v_u on the wheel, against the unsprung velocity; semi-actively clipped (eq. 7)."""
    name = "groundhook"
    parameters = (_gain("g_f", 900.0, "front groundhook gain g_u,f"),
                  _gain("g_r", 500.0, "rear groundhook gain g_u,r"))

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        """F_alg,f = g_f v_uf, F_alg,r = g_r v_ur."""
        return self.p["g_f"] * est.v_uf, self.p["g_r"] * est.v_ur


class HybridSkyhookGroundhook(Controller):
    """Hybrid Skyhook-Groundhook: F_alg = alpha (-g_sky v_s) + (1 - alpha) (g_ground v_u) at
    each damper (v_s the body point above it); alpha = 1 is quarter Skyhook (eq. 8) with
    g_f = g_r = g_sky, alpha = 0 is Groundhook with g_f = g_r = g_ground; clipped by eq. 7."""
    name = "hybrid"
    parameters = (LawParam("alpha", float, 0.95, "blend: 1 = Skyhook, 0 = Groundhook",
                           lo=0.0, hi=1.0),
                  _gain("g_sky", 1900.0, "Skyhook gain of the blend"),
                  _gain("g_ground", 800.0, "Groundhook gain of the blend"))

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        a, g_s, g_u = self.p["alpha"], self.p["g_sky"], self.p["g_ground"]
        return (a * (-g_s * est.v_sf) + (1.0 - a) * (g_u * est.v_uf),
                a * (-g_s * est.v_sr) + (1.0 - a) * (g_u * est.v_ur))


class OnOffSkyhook(Controller):
    """On-off Skyhook: i = i_on where v_s v_mr > 0 (the Skyhook force -g v_s is dissipative
    there), else i_off; v_s the body point above the damper. Two currents, no force model."""
    name = "skyhook_onoff"
    output = "current"
    parameters = (_current("i_on", 1.33, "current when the Skyhook force is dissipative"),
                  _current("i_off", 0.0, "current otherwise"))

    def currents(self, est: Estimates) -> np.ndarray:
        on = np.stack([est.v_sf * est.v_mr_f > 0.0, est.v_sr * est.v_mr_r > 0.0], axis=-1)
        return np.where(on, self.p["i_on"], self.p["i_off"])


class AccelerationDrivenDamping(Controller):
    """ADD (acceleration-driven damping): i = i_on where a_s v_mr > 0, else i_off. Raising the
    damping changes the body point's acceleration by -v_mr dc / m, which reduces |a_s| exactly
    when a_s v_mr > 0. The body-point acceleration is the backward difference of its velocity
    over the control period, a_s = (v_s[k] - v_s[k-1]) / T (0 at the first instant after
    `reset`, so the law starts off)."""
    name = "add"
    output = "current"
    parameters = (_current("i_on", 0.6, "current when a_s v_mr > 0"),
                  _current("i_off", 0.0, "current otherwise"))

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int,
                 kernels: ModuleType | None = None,
                 values: Mapping[str, LawValue] | None = None) -> None:
        super().__init__(cp, mp, n, kernels, values)
        self.v_prev = np.zeros((n, 2))
        self.fresh = np.ones(n, dtype=bool)      # no previous velocity yet

    def currents(self, est: Estimates) -> np.ndarray:
        v = np.stack([est.v_sf, est.v_sr], axis=-1)
        a = np.where(self.fresh[:, None], 0.0, (v - self.v_prev) / self.T)
        self.v_prev = v
        self.fresh[:] = False
        on = a * np.stack([est.v_mr_f, est.v_mr_r], axis=-1) > 0.0
        return np.where(on, self.p["i_on"], self.p["i_off"])

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None:
            self.fresh[:] = True
        else:
            self.fresh[np.asarray(mask, dtype=bool)] = True

    def adopt(self, old: Controller) -> None:
        """A new i_on/i_off keeps the velocity history (the acceleration does not restart)."""
        if isinstance(old, AccelerationDrivenDamping) and old.n == self.n:
            self.v_prev, self.fresh = old.v_prev.copy(), old.fresh.copy()


COMPARISON_LAWS: tuple[type[Controller], ...] = (Groundhook, HybridSkyhookGroundhook,
                                                  OnOffSkyhook, AccelerationDrivenDamping)
