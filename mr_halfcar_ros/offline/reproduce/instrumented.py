"""Instrumented runs of the mixed Skyhook/FxLMS controller: an instrumented copy of run_batch's
loop that records what the adaptive FIR sees and puts out next to the c_avg term, and the
linear-model steady state a leaky normalised LMS (eq. 19) can reach, for comparison."""
from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.control.fxlms import StateSpaceFilter, rear_secondary_path
from mr_halfcar_ros.control.laws import MixedFxLMS, c_avg_of
from mr_halfcar_ros.offline.batch import (
    PHASES,
    Scenario,
    prepare,
    sample_counts,
    sweep_scenarios,
)
from mr_halfcar_ros.offline.evaluation import SIGNALS, transmissibilities_from_sums
from mr_halfcar_ros.offline.reproduce.plans import Plan
from mr_halfcar_ros.params import ControllerParams, ModelParams
from mr_halfcar_ros.signals import GroundTruth

RECORDED = ("u", "y", "e", "F_r", "i_cmd_r", "F_plant_r")   # Instrumented's recorded fields

@dataclass
class Instrumented:
    scenarios: list[Scenario]
    T: dict[str, np.ndarray]
    # per scenario, at every control instant: the FIR's reference u (v_uf), its output y,
    # the error e (w_s) it adapts on, the rear desired force F_r = y + F_avg, the rear current
    # commanded at that instant and the plant's (lagged) rear damper force F* at that sample
    u: np.ndarray
    y: np.ndarray
    e: np.ndarray
    F_r: np.ndarray
    i_cmd_r: np.ndarray
    F_plant_r: np.ndarray
    h_final: np.ndarray


def run_instrumented(scenarios: Sequence[Scenario], mp: ModelParams, dwell: float,
                     eval_window: float) -> Instrumented:
    """run_batch's loop (same ordering, plant, runtimes), for mixed_fxlms scenarios only, that
    also records what each controller's FxLMS sees and puts out."""
    if any(s.controller.algorithm != "mixed_fxlms" for s in scenarios):
        raise ValueError("run_instrumented is for mixed_fxlms scenarios")
    n_samples, k_eval = sample_counts(mp, dwell, eval_window)
    order, ordered, plant, groups = prepare(scenarios, mp)
    N = len(ordered)
    n_ctrl = (n_samples + mp.timing.control_every - 1) // mp.timing.control_every
    rec = {k: np.zeros((n_ctrl, N)) for k in RECORDED}
    for sl, rt in groups:
        _instrument(rt.controller, rec, sl)
    sums = {name: np.zeros(N) for name in SIGNALS}
    currents = np.zeros((N, 2))
    counter = {"n": 0}
    for k in range(n_samples):
        readings, truth_m = plant.sample_arrays()
        truth = GroundTruth.from_matrix(truth_m)
        if k >= k_eval:
            for name in SIGNALS:
                sums[name] += np.square(getattr(truth, name))
        is_ctrl = k % mp.timing.control_every == 0
        if is_ctrl:
            for _, rt in groups:
                rt.controller._rec_row = counter["n"]
        for sl, rt in groups:
            out = rt.on_sample(k, readings[sl], truth.take(sl) if rt.cp.ideal_sensing else None)
            if out is not None:
                currents[sl] = out
        if is_ctrl:
            rec["i_cmd_r"][counter["n"]] = currents[:, 1]
            rec["F_plant_r"][counter["n"]] = truth.F_r
            counter["n"] += 1
        plant.apply_currents(currents)
        plant.advance()
    inverse = np.argsort(order)
    h_final = np.zeros((N, ordered[0].controller.fxlms_taps))
    for sl, rt in groups:
        h_final[sl] = rt.controller.fxlms.h
    T = {name: val[inverse] for name, val in transmissibilities_from_sums(sums).items()}
    return Instrumented(list(scenarios), T,
                        *(rec[k][:, inverse] for k in RECORDED),
                        h_final[inverse])


def _instrument(ctrl: MixedFxLMS, rec: dict[str, np.ndarray], sl: slice) -> None:
    """Wrap this controller object's FxLMS calls so that they also write into `rec`."""
    fx = ctrl.fxlms
    out0, upd0, des0 = fx.output, fx.update, ctrl.desired_forces
    ctrl._rec_row = 0

    def output(u):
        y = out0(u)
        rec["u"][ctrl._rec_row, sl] = u
        rec["y"][ctrl._rec_row, sl] = y
        return y

    def update(e):
        rec["e"][ctrl._rec_row, sl] = e
        return upd0(e)

    def desired(est):
        F_f, F_r = des0(est)
        rec["F_r"][ctrl._rec_row, sl] = F_r
        return F_f, F_r

    fx.output, fx.update, ctrl.desired_forces = output, update, desired


def _lagged(x: np.ndarray, M: int) -> np.ndarray:
    """(K, M) rows [x_n, x_{n-1}, ..., x_{n-M+1}], zeros before the start."""
    pad = np.concatenate([np.zeros(M - 1), x])
    return np.lib.stride_tricks.sliding_window_view(pad, M)[:, ::-1]


def lms_steady_state(u: np.ndarray, d: np.ndarray, cp: ControllerParams, mp: ModelParams,
                     n_eval: int) -> dict[str, float]:
    """Linear-model prediction for one scenario from a mu = 0 run (reference u = v_uf, error
    d = w_s at the control instants). With e = d + r'h and r = T_hat * u, the fixed point of
    eq. 19, h = gamma h - mu E[e r / r'r], is h_ss = -(R_w + (1-gamma)/mu I)^-1 p_w
    (R_w = E[r r'/r'r], p_w = E[d r/r'r]); the Wiener filter is h_W = argmin E[(d + r'h)^2].
    Returns the RMS of the forces U h and of the residual errors, over the last n_eval samples."""
    M = cp.fxlms_taps
    c_avg = c_avg_of(cp, mp)
    T_ctrl = 1.0 / mp.timing.control_rate_hz
    path = StateSpaceFilter(*rear_secondary_path(mp.vehicle, c_avg, T_ctrl), n=1,
                            kernels=kernels_for())
    r = np.array([path.step(np.array([v]))[0] for v in u])
    Rm, Um = _lagged(r, M)[-n_eval:], _lagged(u, M)[-n_eval:]
    dd = d[-n_eval:]
    w = 1.0 / (np.sum(Rm * Rm, axis=1) + cp.fxlms_zeta)
    R_w = (Rm * w[:, None]).T @ Rm / n_eval
    p_w = Rm.T @ (w * dd) / n_eval
    h_ss = -np.linalg.solve(R_w + (1.0 - cp.fxlms_leakage) / max(cp.fxlms_mu, 1e-300) * np.eye(M),
                            p_w)
    h_w = -np.linalg.lstsq(Rm, dd, rcond=1e-6)[0]
    rms = lambda a: float(np.sqrt(np.mean(np.square(a))))  # noqa: E731
    return {"rms_d": rms(dd), "rms_y_ss": rms(Um @ h_ss), "rms_y_w": rms(Um @ h_w),
            "rms_e_ss": rms(dd + Rm @ h_ss), "rms_e_w": rms(dd + Rm @ h_w)}


def fxlms_diagnostics(mp: ModelParams, mixed: Mapping[str, ControllerParams], plan: Plan,
                      log: Callable[[str], None]) -> list[dict[str, float | str]]:
    """Per sensing mode, phase and diagnostic frequency: how big the FIR output gets next to the
    c_avg term, and what the leaky NLMS and the Wiener filter would reach (linear model)."""
    scen = []
    for cfg in mixed.values():
        for c in (cfg, cfg.replace(fxlms_mu=0.0)):
            scen += sweep_scenarios([c], PHASES, plan.diag_freqs)
    log(f"FxLMS diagnostics: {len(scen)} instrumented scenarios of {plan.dwell:g} s")
    t0 = time.perf_counter()
    res = run_instrumented(scen, mp, plan.dwell, plan.eval_window)
    log(f"  {time.perf_counter() - t0:.1f} s")
    n_eval = int(round(plan.eval_window * mp.timing.control_rate_hz))
    rms = lambda a: float(np.sqrt(np.mean(np.square(a[-n_eval:]))))  # noqa: E731
    index = {(s.controller, s.phase, s.frequency_hz): j for j, s in enumerate(scen)}
    rows = []
    for mode, cfg in mixed.items():
        zero = cfg.replace(fxlms_mu=0.0)
        for p in PHASES:
            for fz in plan.diag_freqs:
                j, j0 = index[(cfg, p, float(fz))], index[(zero, p, float(fz))]
                y, F_avg = res.y[:, j], res.F_r[:, j] - res.y[:, j]
                th = lms_steady_state(res.u[:, j0], res.e[:, j0], cfg, mp, n_eval)
                i_r = res.i_cmd_r[-n_eval:, j]
                rows.append({"mode": mode, "phase": p, "f": float(fz),
                             "rms_fir": rms(y), "rms_avg": rms(F_avg),
                             "rms_F_des": rms(res.F_r[:, j]),
                             "rms_F_plant": rms(res.F_plant_r[:, j]),
                             "share_0A": float(np.mean(i_r <= 0.0)),
                             "share_imax": float(np.mean(i_r >= mp.bouc_wen.i_max)),
                             "share_0A_mu0": float(np.mean(res.i_cmd_r[-n_eval:, j0] <= 0.0)),
                             "rms_w": rms(res.e[:, j]), "rms_w_mu0": rms(res.e[:, j0]),
                             **th})
    return rows
