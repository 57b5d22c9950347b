"""Clipped LQ / 2-D Skyhook, eq. 9-18."""
import numpy as np
import pytest

from mr_halfcar_ros.control.lq import bryson_weights, care_residual, lq_gain, skyhook2d_gains
from mr_halfcar_ros.model.linear import LQ_V_S, LQ_W_S, linear_model
from mr_halfcar_ros.offline.batch import run_batch, sweep_scenarios
from mr_halfcar_ros.offline.evaluation import quality_index
from mr_halfcar_ros.params import load_controller_params, load_model_params

MP = load_model_params()
CP = load_controller_params()


def test_scalar_integrator_closed_form():
    # x' = a x + b u, J = int q x^2 + r u^2: P = r (a + sqrt(a^2 + q b^2 / r)) / b^2
    for a, b, q, r in [(0.0, 1.0, 4.0, 1.0), (-2.0, 3.0, 1.0, 0.5), (1.5, 0.2, 10.0, 2.0)]:
        G, P = lq_gain(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
        P_exact = r * (a + np.sqrt(a * a + q * b * b / r)) / b ** 2
        assert P[0, 0] == pytest.approx(P_exact, rel=1e-10)
        assert G[0, 0] == pytest.approx(b * P_exact / r, rel=1e-10)


@pytest.mark.parametrize("variant", ["heave", "pitch"])
def test_care_residual_vanishes_and_the_full_state_loop_is_stable(variant):
    A, B, _ = linear_model(MP.vehicle)
    s_x = np.full(8, np.inf)
    s_x[LQ_V_S if variant == "heave" else LQ_W_S] = 0.25
    Q, R = bryson_weights(s_x, [CP.s_F, CP.s_F])
    G, P = lq_gain(A, B, Q, R)
    assert np.max(np.abs(care_residual(A, B, Q, R, P))) < 1e-9 * np.max(np.abs(P))
    assert np.allclose(P, P.T)
    assert np.max(np.linalg.eigvals(A - B @ G).real) < 0
    # more weight on the state than the open loop: the LQ loop damps that state's mode harder
    gains = skyhook2d_gains(MP.vehicle, variant, 0.25, 0.25, CP.s_F)
    assert np.array_equal(gains, G[:, [LQ_V_S, LQ_W_S]])


def test_gains_depend_only_on_the_ratio_of_brysons_limits():
    # Q and R scaled by the same factor scale P by it and leave G = R^-1 B' P unchanged
    g1 = skyhook2d_gains(MP.vehicle, "heave", 0.2, 1.0, 1000.0)
    g2 = skyhook2d_gains(MP.vehicle, "heave", 0.4, 1.0, 2000.0)
    assert np.allclose(g1, g2, rtol=1e-8)
    # a tighter limit on v_s (more weight) gives larger heave gains
    tighter = skyhook2d_gains(MP.vehicle, "heave", 0.1, 1.0, 1000.0)
    assert np.all(np.abs(tighter[:, 0]) > np.abs(g1[:, 0]))


def test_heave_variant_beats_pitch_variant_on_heave_and_vice_versa():
    freqs = np.round(np.arange(1.0, 7.01, 0.5), 1)
    ctrls = [CP.replace(algorithm=a, ideal_sensing=True)
             for a in ("passive", "skyhook2d_heave", "skyhook2d_pitch")]
    res = run_batch(sweep_scenarios(ctrls, ["in", "anti"], freqs), MP, dwell=5.0, eval_window=2.5)
    n = freqs.size
    T = {name: v.reshape(3, 2, n) for name, v in res.T.items()}       # controller, phase, freq
    J = lambda name, c, ph: quality_index(freqs, T[name][c, ph], T[name][0, ph], df=0.5)
    # heave (in phase): heave variant lowers J_vs more than the pitch variant does
    assert J("T_vs", 1, 0) < J("T_vs", 2, 0)
    # pitch (antiphase): pitch variant lowers J_ws more than the heave variant does
    assert J("T_ws", 2, 1) < J("T_ws", 1, 1)
