"""MR damper models: Bouc-Wen (eq. 3-5) and the tanh model with its inverse (eq. 6-7)."""
import numpy as np
import pytest

from mr_halfcar_ros.model.damper import (
    average_damping_coefficient,
    bouc_wen_coefficients,
    bouc_wen_force,
    bouc_wen_hysteresis_rate,
    hysteresis_bound,
    inverse_tanh_current,
    tanh_force,
)
from mr_halfcar_ros.params import load_model_params

MP = load_model_params()
BW, TH = MP.bouc_wen, MP.tanh


def integrate_p(v: np.ndarray, dt: float, p0: float = 0.0) -> np.ndarray:
    """p along a prescribed piston velocity history, RK4 with a fine step."""
    rate = lambda v_, p_: bouc_wen_hysteresis_rate(v_, p_, BW.gamma, BW.beta, BW.A, BW.n)
    p = np.empty_like(v)
    p_k = p0
    for k, v_k in enumerate(v):
        k1 = rate(v_k, p_k)
        k2 = rate(v_k, p_k + 0.5 * dt * k1)
        k3 = rate(v_k, p_k + 0.5 * dt * k2)
        k4 = rate(v_k, p_k + dt * k3)
        p_k = p_k + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        p[k] = p_k
    return p


def test_steady_sliding_p_reaches_the_closed_form_bound():
    # constant v > 0: p' = v (A - (beta + gamma) p^2), so p -> sqrt(A / (beta + gamma))
    p = integrate_p(np.full(20000, 0.2), 1e-6)
    assert p[-1] == pytest.approx(hysteresis_bound(BW), rel=1e-9)


def test_force_rises_with_current_at_fixed_stroke_velocity_up_to_the_polynomial_peak():
    # The paper's cubic alpha_bw(i) peaks at ~1.03 A: above ~0.86 A the fitted damper softens again
    # (documented in the README). Below that, more current is more force at every velocity here.
    i = np.linspace(0.0, 0.85, 86)
    alpha, c = bouc_wen_coefficients(i, BW)
    for v in (0.02, 0.1, 0.5):
        F = bouc_wen_force(v, 0.0, hysteresis_bound(BW), alpha, c, BW.k_bw)   # steady sliding
        assert np.all(np.diff(-F) > 0), v
    i_all = np.linspace(0.0, BW.i_max, 1331)
    assert 1.0 < i_all[np.argmax(bouc_wen_coefficients(i_all, BW)[0])] < 1.1


@pytest.mark.parametrize("i_mr", [0.0, 0.5, 1.33])
def test_each_hysteresis_loop_dissipates_energy(i_mr):
    f, Z, dt = 3.0, 0.01, 2e-6
    t = np.arange(0, 3 / f, dt)
    z = Z * np.sin(2 * np.pi * f * t)
    v = Z * 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    p = integrate_p(v, dt)
    alpha, c = bouc_wen_coefficients(np.array(i_mr), BW)
    F = bouc_wen_force(v, z, p, alpha, c, BW.k_bw)
    n_cycle = int(round(1 / f / dt))
    for cycle in (1, 2):                 # after the first (transient) cycle
        sl = slice(cycle * n_cycle, (cycle + 1) * n_cycle)
        dissipated = -np.sum(F[sl] * v[sl]) * dt      # work done on the damper per cycle
        hysteretic = np.sum(alpha * p[sl] * v[sl]) * dt          # its Bouc-Wen share
        assert dissipated > 0 and hysteretic > 0


def test_hysteretic_displacement_stays_below_its_bound_for_any_motion():
    rng = np.random.default_rng(7)
    v = np.repeat(rng.normal(0, 1.0, 400), 50)          # piecewise-constant random velocities
    p = integrate_p(v, 1e-5)
    assert np.max(np.abs(p)) <= hysteresis_bound(BW) * (1 + 1e-9)


def test_inverse_tanh_round_trips_wherever_the_force_is_achievable():
    rng = np.random.default_rng(3)
    z = rng.uniform(-0.05, 0.05, 5000)
    v = rng.uniform(-1.0, 1.0, 5000)
    i = rng.uniform(0.0, BW.i_max, 5000)
    F = tanh_force(i, z, v, TH)
    i_back = inverse_tanh_current(F, z, v, TH, BW.i_max)
    usable = np.abs(np.tanh(TH.beta * v + TH.gamma * np.sign(z))) > 1e-3
    assert np.allclose(tanh_force(i_back, z, v, TH)[usable], F[usable], rtol=1e-9, atol=1e-6)
    assert np.allclose(i_back[usable], i[usable], atol=1e-7)


def test_non_dissipative_or_too_soft_demand_gives_zero_current():
    z = np.array([0.01, -0.01, 0.02])
    v = np.array([0.3, -0.3, 0.05])
    # pushing along the piston's motion can't be done by a damper
    assert np.all(inverse_tanh_current(100.0 * np.sign(v), z, v, TH, BW.i_max) == 0.0)
    # softer than the 0 A force (on the damper's own side) needs "negative" current: 0 A
    F0 = tanh_force(np.zeros(3), z, v, TH)
    assert np.all(inverse_tanh_current(0.5 * F0, z, v, TH, BW.i_max) == 0.0)


def test_current_always_within_range_and_finite_for_any_input():
    rng = np.random.default_rng(5)
    F = np.concatenate([rng.normal(0, 1e4, 2000), [np.nan, np.inf, -np.inf, 1e300, 0.0]])
    z = np.concatenate([rng.normal(0, 0.05, 2000), [0.0, np.nan, 0.01, 0.0, 0.0]])
    v = np.concatenate([rng.normal(0, 1, 2000), [0.0, 0.1, np.inf, 1e-12, 0.0]])
    i = inverse_tanh_current(F, z, v, TH, BW.i_max)
    assert np.all(np.isfinite(i)) and np.all(i >= 0.0) and np.all(i <= BW.i_max)
    # a huge demand saturates at i_max where the damper has authority
    assert inverse_tanh_current(np.array([-1e6]), np.array([0.01]), np.array([0.5]), TH,
                                BW.i_max)[0] == BW.i_max


def test_c_avg_is_the_least_squares_slope_of_the_averaged_characteristic():
    c_avg = average_damping_coefficient(TH, BW.i_max, 0.5)
    # closed form for the tanh model at z = 0: mean sqrt(i) over [0, i_max] = (2/3) sqrt(i_max);
    # tanh(beta v) ~ sign(v) except in |v| < few/beta, so
    # slope ~ c + (alpha0 + alpha1 m) * 1.5/v_ref
    m = 2.0 / 3.0 * np.sqrt(BW.i_max)
    assert c_avg == pytest.approx(TH.c + (TH.alpha0 + TH.alpha1 * m) * 1.5 / 0.5, rel=0.02)
    assert average_damping_coefficient(TH, BW.i_max, 2.0) < c_avg    # wider range: flatter line


def test_compiled_inverse_tanh_agrees_with_numpy():
    # numpy's vectorised tanh and the C library's (compiled path) may differ in the last bit
    from mr_halfcar_ros.accel import kernels
    rng = np.random.default_rng(11)
    n = 5000
    F, z, v = rng.normal(0, 2000, n), rng.normal(0, 0.03, n), rng.normal(0, 0.5, n)
    F_r, z_r, v_r = rng.normal(0, 2000, n), rng.normal(0, 0.03, n), rng.normal(0, 0.5, n)
    th = (TH.alpha0, TH.alpha1, TH.beta, TH.gamma, TH.c, TH.k)
    compiled = kernels.inverse_tanh_currents(F, F_r, z, z_r, v, v_r, th, BW.i_max)
    reference = np.stack([inverse_tanh_current(F, z, v, TH, BW.i_max),
                          inverse_tanh_current(F_r, z_r, v_r, TH, BW.i_max)], axis=-1)
    assert np.allclose(compiled, reference, rtol=1e-12, atol=1e-12)
    assert 0.1 < np.mean(reference > 0) < 0.9          # both branches of eq. 7 are exercised
    # the |tanh| < 1e-9 guard and non-finite inputs: the same currents exactly
    edge = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-300, 1e308, -1e308, 5e-324, 1.0])
    with np.errstate(over="ignore"):                    # 1e308 * 1e3 = inf: wanted
        F, z, v = (g.ravel() for g in np.meshgrid(edge * 1e3, edge * 0.01, edge * 1e-10,
                                                  indexing="ij"))
    compiled = kernels.inverse_tanh_currents(F, F, z, z, v, v, th, BW.i_max)
    reference = inverse_tanh_current(F, z, v, TH, BW.i_max)
    assert np.array_equal(compiled[:, 0], reference) and np.array_equal(compiled[:, 1], reference)
