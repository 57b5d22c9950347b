"""Road holding: the dynamic tyre load of each axle against its static load.

The tyre is the linear spring-damper of eq. 1 between the wheel and the road. About static
equilibrium its load (the compression force the road carries, positive) is

    F_t = F_stat - k_u (z_u - z_r) - c_u (v_u - v_r),

with F_stat,f = g (m_s L_r / (L_f + L_r) + m_uf) and F_stat,r = g (m_s L_f / (L_f + L_r) + m_ur).
The dynamic load F_dyn = F_t - F_stat is reported as RMS(F_dyn) / F_stat per axle (0: a perfectly
constant contact force). Where F_dyn < -F_stat the real tyre would leave the road; the linear
tyre of eq. 1 instead pulls the wheel down (a negative load), so the model is no longer the car
there: the fraction of such samples is reported beside the RMS, not corrected.

The wheel displacement is not a truth field; it follows from the stroke (eq. 2 and the damper
kinematics): z_u = z_s -/+ L phi_s - z_mr / sin(alpha_mr).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mr_halfcar_ros.params import VehicleParams


def static_tyre_loads(v: VehicleParams) -> tuple[float, float]:
    """(front, rear) static tyre loads, N: the sprung weight shared by the lever rule plus the
    unsprung weight."""
    wheelbase = v.L_f + v.L_r
    return (v.g * (v.m_s * v.L_r / wheelbase + v.m_uf),
            v.g * (v.m_s * v.L_f / wheelbase + v.m_ur))


def dynamic_tyre_loads(v: VehicleParams, z_s, phi_s, z_mr_f, z_mr_r, v_uf, v_ur,
                       z_rf, v_rf, z_rr, v_rr) -> tuple[np.ndarray, np.ndarray]:
    """(front, rear) F_dyn, N, from the truth fields of the same names (any equal shapes)."""
    z_uf = z_s - v.L_f * phi_s - z_mr_f / v.sin_f
    z_ur = z_s + v.L_r * phi_s - z_mr_r / v.sin_r
    return (-v.k_uf * (z_uf - z_rf) - v.c_uf * (v_uf - v_rf),
            -v.k_ur * (z_ur - z_rr) - v.c_ur * (v_ur - v_rr))


@dataclass(frozen=True)
class RoadHolding:
    """Per axle (front, rear): RMS(F_dyn) / F_stat and the fraction of samples in lift-off."""
    rms_ratio: tuple[np.ndarray, np.ndarray]
    lift_off: tuple[np.ndarray, np.ndarray]


def road_holding(v: VehicleParams, truth) -> RoadHolding:
    """From a GroundTruth record whose fields are (n_samples, ...) arrays, along axis 0."""
    f_dyn = dynamic_tyre_loads(v, truth.z_s, truth.phi_s, truth.z_mr_f, truth.z_mr_r,
                               truth.v_uf, truth.v_ur, truth.z_rf, truth.v_rf, truth.z_rr,
                               truth.v_rr)
    f_stat = static_tyre_loads(v)
    rms = tuple(np.sqrt(np.mean(np.square(f), axis=0)) / s for f, s in zip(f_dyn, f_stat))
    lift = tuple(np.mean(f < -s, axis=0) for f, s in zip(f_dyn, f_stat))
    return RoadHolding(rms, lift)  # type: ignore[arg-type]
