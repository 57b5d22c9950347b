"""The body's undamped natural frequencies from the linear half-car model (eq. 12-15): the
reference the report puts next to the measured heave resonance (claim C1)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from mr_halfcar_ros.model.linear import LQ_V_S, LQ_W_S, linear_model


def body_modes(vehicle) -> dict[str, float]:
    """Undamped natural frequencies (Hz) of the linear model (eq. 12-15 with all c = 0, no MR
    damper) whose mode shapes are mostly body heave or body pitch."""
    v0 = dataclasses.replace(vehicle, c_sf=0.0, c_sr=0.0, c_uf=0.0, c_ur=0.0)
    A, _, _ = linear_model(v0)
    lam, vec = np.linalg.eig(A)
    L = 0.5 * (vehicle.L_f + vehicle.L_r)
    out: dict[str, float] = {}
    for k in np.argsort(np.abs(lam)):
        if lam[k].imag <= 0:
            continue
        heave, pitch = abs(vec[LQ_V_S, k]), abs(vec[LQ_W_S, k]) * L
        # body motion against the wheels' (states 1, 3: v_uf, v_ur in LQ_STATE_NAMES)
        body = max(heave, pitch) / max(np.max(np.abs(vec[[1, 3], k])), 1e-30)
        if body < 1.0:          # a wheel-hop mode
            continue
        out.setdefault("heave" if heave >= pitch else "pitch", float(lam[k].imag / (2 * math.pi)))
    return out

