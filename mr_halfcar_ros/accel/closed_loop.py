"""The batch engine's whole closed loop compiled, scenario rows at a time: the estimator, the
control law and the output guard of control/runtime.py, then the plant period of rows.py,
sample after sample for a chunk of one controller group's rows, the chunks on numba's threads
(offline/compiled_loop.py drives it).

Scenarios are independent, so a chunk can run many samples without waiting for any other row:
the whole batch step is parallel, the controllers' part included, with no hand-over per sample.
Each row's arithmetic is that of the serial loop (offline/batch.py) in its order, from the same
functions: safety.readings_plausible, estimator.estimator_update and estimates_of, the laws'
force formulas (laws.skyhook_forces, skyhook2d_forces, MixedFxLMS.desired_forces on
fxlms.state_space_step, fir_output, fxlms_update), the inverse tanh model (damper.inverse_tanh,
eq. 7), safety.safe_current (safe_currents for one current), the runtime's blind check, the
sensor model's noise and bias added as SensorModel.read adds them; so the numbers are bit for
bit those of the serial loop on any chunking and thread count (test_batch_compiled.py).
"""
from __future__ import annotations

import numba
import numpy as np

from mr_halfcar_ros.accel import kernels as kn
from mr_halfcar_ros.accel.rows import period_rows
from mr_halfcar_ros.control.laws import LAW_PASSIVE, LAW_SKYHOOK, LAW_SKYHOOK2D

_V_S, _W_S, _V_SF, _V_SR, _V_UF, _Z_F, _Z_R, _V_F, _V_R = kn._EST

# control_rows' per-group counters, one row per scenario (ControllerRuntime's totals)
COUNT_REJECTED, COUNT_BLIND, COUNT_UNSAFE, COUNT_RESETS = 0, 1, 2, 3
N_COUNTS = 4


@kn._leaf
def control_rows(a, b, off, k, every, law, ideal, from_truth, truth, clean, commands, state,
                 est, C, bad_run, counts, gains, th, i_max, failsafe, timeout, h, u_buf, r_buf,
                 px, A, B, Cp, D, fx, work, noisy, noise, k0, biased, bias, m_row):
    """ControllerRuntime.on_sample of sample k for rows a..b of the batch (rows off.. of the
    group's arrays: state, est, bad_run, counts and the FxLMS filter h, u_buf, r_buf with its
    secondary path's states px): the estimator at every sample (or the true states,
    `ideal`: from_truth their places in the truth row), the law `law` at every `every`-th,
    its currents through the guard into `commands`. fx = (mu, leakage, zeta, weight limit,
    c_avg) of the FxLMS law; th = the tanh model's (alpha0, alpha1, beta, gamma, c, k). The
    readings: the clean values, then (SensorModel.read) plus noise[k - k0] where `noisy`, plus
    `bias` where `biased`, in m_row."""
    a0, a1, beta, gamma, c, kk = th
    for j in range(a, b):
        g = j - off
        e = est[g]
        if ideal:
            if k % every:
                continue
            for i in range(from_truth.shape[0]):
                e[i] = truth[j, from_truth[i]]
        else:
            m = clean[j]
            if noisy or biased:
                for i in range(m_row.shape[0]):
                    v = m[i]
                    if noisy:
                        v = v + noise[k - k0, j, i]
                    if biased:
                        v = v + bias[i]
                    m_row[i] = v
                m = m_row
            valid = kn.readings_plausible(m, C.a_max, C.w_max, C.z_max)
            kn.estimator_update(state[g], m, valid, C)
            kn.estimates_of(state[g], C, e)
            if valid:
                bad_run[g] = 0
            else:
                counts[g, COUNT_REJECTED] += 1
                bad_run[g] += 1
            if k % every:
                continue
        if law == LAW_PASSIVE:
            i_f = i_r = gains[0]
        else:
            if law == LAW_SKYHOOK:
                F_f, F_r = kn.skyhook_forces(gains[0], gains[1], e[_V_SF], e[_V_SR])
            elif law == LAW_SKYHOOK2D:
                F_f, F_r = kn.skyhook2d_forces(gains[0], gains[1], gains[2], gains[3], e[_V_S],
                                               e[_W_S])
            else:                                   # LAW_FXLMS: MixedFxLMS.desired_forces
                mu, leakage, zeta, limit, c_avg = fx
                F_f = -gains[0] * e[_V_SF]
                r = kn.state_space_step(px[g], A, B, Cp, D, e[_V_UF], work)
                F_r = kn.fir_output(h[g], u_buf[g], r_buf[g], e[_V_UF], r) - c_avg * e[_V_R]
                if not kn.fxlms_update(h[g], r_buf[g], e[_W_S], mu, leakage, zeta, limit):
                    h[g, :] = 0.0                   # FxLMS.reset of this row
                    u_buf[g, :] = 0.0
                    r_buf[g, :] = 0.0
                    px[g, :] = 0.0
                    counts[g, COUNT_RESETS] += 1
            i_f = kn.inverse_tanh(F_f, e[_Z_F], e[_V_F], a0, a1, beta, gamma, c, kk, i_max)
            i_r = kn.inverse_tanh(F_r, e[_Z_R], e[_V_R], a0, a1, beta, gamma, c, kk, i_max)
        i_f, bad_f = kn.safe_current(i_f, i_max, failsafe)
        i_r, bad_r = kn.safe_current(i_r, i_max, failsafe)
        counts[g, COUNT_UNSAFE] += int(bad_f) + int(bad_r)
        if bad_run[g] * C.dt > timeout:            # ControllerRuntime.blind
            i_f = i_r = failsafe
            counts[g, COUNT_BLIND] += 1
        commands[j, 0] = i_f
        commands[j, 1] = i_r


@kn._jit_parallel
def run_group(n_chunks, lo, hi, k0, k1, every, law, ideal, from_truth, state, est, C, bad_run,
              counts, gains, th, failsafe, timeout, h, u_buf, r_buf, px, A, B, Cp, D, fx,
              noisy, noise, biased, bias, x, dt, substeps, n_samples, k_eval, road, commands,
              currents, clipped, i_max, polys, P, g, truth, clean, sums, sig, traces, rec):
    """Samples k0..k1 of the group on rows lo..hi of the batch, in n_chunks chunks on numba's
    threads: in each, sample k's controllers (control_rows; noise: the sensor noise of samples
    k0..k1) then its plant period (rows.period_rows: hold, RK4, sample k + 1 into `truth` and
    `clean`, its records)."""
    for ch in numba.prange(n_chunks):
        a = lo + ch * (hi - lo) // n_chunks
        b = lo + (ch + 1) * (hi - lo) // n_chunks
        times, w, kw = kn._step_work(0.0, dt, substeps, x.shape[1])
        ds = np.empty(x.shape[1])
        work = np.empty(px.shape[1])
        m_row = np.empty(clean.shape[1])
        for k in range(k0, k1):
            control_rows(a, b, lo, k, every, law, ideal, from_truth, truth, clean, commands,
                         state, est, C, bad_run, counts, gains, th, i_max, failsafe, timeout,
                         h, u_buf, r_buf, px, A, B, Cp, D, fx, work, noisy, noise, k0, biased,
                         bias, m_row)
            kn.rk4_times(k * dt, dt, substeps, times)
            period_rows(x, a, b, k, dt, substeps, n_samples, k_eval, road, commands, currents,
                        clipped, i_max, polys, P, g, truth, clean, sums, sig, traces, rec, times,
                        w, kw, ds)
