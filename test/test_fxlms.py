"""FxLMS (eq. 19) and its secondary-path model (Section 3.3)."""
import numpy as np
import pytest

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.control.fxlms import FxLMS, StateSpaceFilter, rear_secondary_path
from mr_halfcar_ros.control.laws import MixedFxLMS
from mr_halfcar_ros.model.linear import LQ_W_S, linear_model
from mr_halfcar_ros.params import load_controller_params, load_model_params
from mr_halfcar_ros.signals import Estimates

MP = load_model_params()


def delay_lag_path(n: int) -> StateSpaceFilter:
    """A secondary path 0.5 z^-4 / (1 - 0.6 z^-1): a first-order lag behind a 3-sample delay line
    and the state update's own sample, realised with states [lag, d1, d2, d3]."""
    A = np.array([[0.6, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], float)
    B = np.array([1.0, 0, 0, 0])
    C = np.array([0, 0, 0, 0.5])
    return StateSpaceFilter(A, B, C, 0.0, n)


def run_anc(model_path: StateSpaceFilter, n_steps=6000, w=0.5, mu=0.05) -> np.ndarray:
    """Cancel a tone d(n) = sin(w n + 1) at the error e = d + S y, reference x = sin(w n)."""
    true_path = delay_lag_path(1)
    f = FxLMS(1, taps=16, mu=mu, leakage=1.0, zeta=1e-15, secondary_path=model_path)
    e_hist = np.empty(n_steps)
    for k in range(n_steps):
        x = np.array([np.sin(w * k)])
        y = f.output(x)
        e = np.sin(w * k + 1.0) + true_path.step(y)
        f.update(e)
        e_hist[k] = e[0]
    return e_hist


def test_fxlms_cancels_a_tone_through_a_known_secondary_path():
    e = run_anc(delay_lag_path(1))
    before, after = np.mean(e[:200] ** 2), np.mean(e[-1000:] ** 2)
    d_power = 0.5                                        # power of the uncontrolled tone
    assert 10 * np.log10(d_power / after) > 20
    assert before > after


def test_without_the_filtered_reference_it_fails_to_cancel():
    # the 4-sample delay alone turns the tone by 2 rad (> 90 deg): plain LMS climbs the wrong way
    e = run_anc(StateSpaceFilter.identity(1))
    assert 10 * np.log10(0.5 / np.mean(e[-1000:] ** 2)) < 3


def test_all_zero_reference_gives_no_nan():
    f = FxLMS(3, taps=128, mu=0.007, leakage=0.997, zeta=1e-15,
              secondary_path=StateSpaceFilter.identity(3))
    for _ in range(50):
        y = f.output(np.zeros(3))
        f.update(np.array([1.0, -1.0, 0.0]))
        assert np.all(y == 0) and np.all(np.isfinite(f.h))


def test_leakage_keeps_the_weights_bounded_when_the_error_cannot_be_reduced():
    # an error that no output affects: with leakage the weights settle below
    # mu max|e| max|r|/(r'r) / (1 - gamma); without leakage they drift away
    rng = np.random.default_rng(0)
    def final_norm(leak):
        f = FxLMS(1, taps=8, mu=0.007, leakage=leak, zeta=1e-15,
                  secondary_path=StateSpaceFilter.identity(1))
        for _ in range(20000):
            f.output(np.array([1.0 + 0.1 * rng.standard_normal()]))   # biased reference
            f.update(np.array([1.0]))
        return np.max(np.abs(f.h))
    bound = 0.007 * 1.0 * 1.0 / (1 - 0.997)     # |r_j| / (r'r) <= 1 / |r| < 1 for |r| > 1
    assert final_norm(0.997) < bound
    assert final_norm(1.0) > 10 * final_norm(0.997)


def test_secondary_path_is_the_linear_model_with_c_avg_at_the_rear():
    c_avg, T = 2000.0, 0.002
    Ad, Bd, Cd, Dd = rear_secondary_path(MP.vehicle, c_avg, T)
    # DC gain of the discrete path equals the continuous one: -C (A_avg)^-1 B
    A, B_F, _ = linear_model(MP.vehicle)
    v = MP.vehicle
    row = np.zeros(8)
    row[6], row[7], row[3] = v.sin_r, v.sin_r * v.L_r, -v.sin_r
    A_avg = A - c_avg * np.outer(B_F[:, 1], row)
    dc_cont = -(np.eye(8)[LQ_W_S] @ np.linalg.solve(A_avg, B_F[:, 1]))
    dc_disc = (Cd @ np.linalg.solve(np.eye(8) - Ad, Bd)).item() + Dd.item()
    assert dc_disc == pytest.approx(dc_cont, rel=1e-9)
    # a rear force pushing the body up makes the nose go down first: w_s > 0 (positive pitch)
    f = StateSpaceFilter(Ad, Bd, Cd, Dd, 1)
    assert f.step(np.array([1.0]))[0] == 0.0 and f.step(np.array([1.0]))[0] > 0.0
    assert np.max(np.abs(np.linalg.eigvals(Ad))) < 1


def test_zoh_is_scipy_cont2discrete_bit_for_bit():
    from scipy.signal import cont2discrete

    from mr_halfcar_ros.control.fxlms import zoh
    A, B_F, _ = linear_model(MP.vehicle)
    C, D = np.eye(8)[[LQ_W_S]], np.zeros((1, 1))
    ours = zoh(A, B_F[:, [1]], C, D, 0.002)
    ref = cont2discrete((A, B_F[:, [1]], C, D), 0.002, method="zoh")[:4]
    assert all(np.array_equal(a, b) for a, b in zip(ours, ref))


def test_mixed_controller_front_is_skyhook_and_rear_starts_as_the_fictitious_damper():
    cp = load_controller_params(overrides={"algorithm": "mixed_fxlms", "c_avg": 1500.0})
    ctrl = MixedFxLMS(cp, MP, 2)
    est = Estimates(*(np.array([0.1, -0.2]) for _ in Estimates.names()))
    F_f, F_r = ctrl.desired_forces(est)
    assert np.allclose(F_f, -cp.g_f * est.v_sf)
    assert np.allclose(F_r, -1500.0 * est.v_mr_r)          # h = 0 before any update


def test_compiled_and_numpy_fxlms_agree_bit_for_bit():
    # eq. 19 and the secondary path on rows (numpy) and compiled per channel: sums in tap order
    # in both, so the filters and outputs must be identical; and a channel does not depend on N
    cp = load_controller_params()
    mixed = {b: MixedFxLMS(cp, MP, 3, kernels_for(b)) for b in ("numba", "numpy")}
    alone = MixedFxLMS(cp, MP, 1, kernels_for("numba"))
    rng = np.random.default_rng(4)
    for _ in range(400):
        est = Estimates.from_matrix(rng.normal(0.0, 0.2, (3, len(Estimates.names()))))
        out = {b: ctrl.desired_forces(est) for b, ctrl in mixed.items()}
        one = alone.desired_forces(est.take(slice(2, 3)))
        assert np.array_equal(out["numba"][1], out["numpy"][1])
        assert out["numba"][1][2] == one[1][0]
    assert np.array_equal(mixed["numba"].fxlms.h, mixed["numpy"].fxlms.h)
    assert np.array_equal(mixed["numba"].fxlms.path.x, mixed["numpy"].fxlms.path.x)
    assert np.abs(mixed["numba"].fxlms.h).max() > 0          # it did adapt
