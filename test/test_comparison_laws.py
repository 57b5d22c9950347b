"""The comparison laws (control/comparison.py) and the registry: properties that follow from each
law's equation in closed form, on both backends."""
import numpy as np
import pytest

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.control import registry
from mr_halfcar_ros.control.comparison import AccelerationDrivenDamping
from mr_halfcar_ros.model.damper import tanh_force
from mr_halfcar_ros.offline.results import controller_label
from mr_halfcar_ros.params import ParameterError, load_controller_params, load_model_params
from mr_halfcar_ros.signals import Estimates

MP = load_model_params()
CP = load_controller_params()
N = 400


def _est(seed=0, n=N):
    rng = np.random.default_rng(seed)
    m = rng.normal(0.0, 0.3, (n, len(Estimates.names())))
    m[:, 6:8] *= 0.05                                  # strokes z_mr of a few cm
    return Estimates.from_matrix(m)


def _law(algorithm, backend="numba", n=N, **values):
    cp = CP.replace(algorithm=algorithm, **{f"{algorithm}.{k}": v for k, v in values.items()})
    return registry.make_controller(cp, MP, n, kernels=kernels_for(backend))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_groundhook_is_the_semi_actively_clipped_inverse_of_g_v_u(backend):
    """Eq. 6 makes F(i) = F(0) - alpha1 sqrt(i) tanh(beta v + gamma sign z): the forces reachable
    with i >= 0 lie on one side of F(0). The command is 0 A exactly where g v_u is not, i_max
    where it is beyond F(i_max), and in between eq. 6 at the command gives g v_u back."""
    est = _est(1)
    i = _law("groundhook", backend, g_f=1500.0, g_r=900.0).step(est)
    th, i_max = MP.tanh, MP.bouc_wen.i_max
    for j, (g, v_u, z, v) in enumerate([(1500.0, est.v_uf, est.z_mr_f, est.v_mr_f),
                                        (900.0, est.v_ur, est.z_mr_r, est.v_mr_r)]):
        F = g * v_u                                    # force on the body; -F on the wheel
        side = np.sign(np.tanh(th.beta * v + th.gamma * np.sign(z)))
        F0, F_max = (tanh_force(np.full_like(v, c), z, v, th) for c in (0.0, i_max))
        unreachable = (F0 - F) * side < 0.0
        beyond = (F_max - F) * side > 0.0
        assert unreachable.sum() > 20 and beyond.sum() >= 1
        assert np.all(i[unreachable, j] == 0.0)
        assert np.all(i[beyond, j] == i_max)
        inside = ~unreachable & ~beyond
        assert inside.sum() > 20
        np.testing.assert_allclose(tanh_force(i[inside, j], z[inside], v[inside], th),
                                   F[inside], rtol=1e-9, atol=1e-6)


def test_hybrid_alpha_one_is_skyhook_and_zero_is_groundhook():
    est = _est(2)
    sky = registry.make_controller(CP.replace(algorithm="skyhook", g_f=1700.0, g_r=1700.0), MP, N,
                                   kernels=kernels_for("numba")).step(est)
    ground = _law("groundhook", g_f=1100.0, g_r=1100.0).step(est)
    assert np.array_equal(_law("hybrid", alpha=1.0, g_sky=1700.0, g_ground=1100.0).step(est), sky)
    assert np.array_equal(_law("hybrid", alpha=0.0, g_sky=1700.0, g_ground=1100.0).step(est),
                          ground)
    # in between, the desired force is the blend of the two (linear in alpha)
    h = _law("hybrid", alpha=0.3, g_sky=1700.0, g_ground=1100.0)
    F_f, _ = h.desired_forces(est)
    np.testing.assert_allclose(F_f, 0.3 * (-1700.0 * est.v_sf) + 0.7 * (1100.0 * est.v_uf))
    assert not np.array_equal(h.step(est), sky) and not np.array_equal(h.step(est), ground)


def test_on_off_skyhook_gives_two_currents_by_the_sign_of_v_s_v_mr():
    est = _est(3)
    i = _law("skyhook_onoff", i_on=1.1, i_off=0.2).step(est)
    on = np.stack([est.v_sf * est.v_mr_f > 0, est.v_sr * est.v_mr_r > 0], axis=-1)
    assert np.array_equal(i, np.where(on, 1.1, 0.2))
    assert 0.3 < on.mean() < 0.7


def test_add_switches_on_where_acceleration_and_damper_velocity_agree():
    law = _law("add", n=N, i_on=1.33, i_off=0.0)
    rng = np.random.default_rng(4)
    a = rng.normal(0.0, 2.0, (N, 2))                   # constant body-point accelerations
    m = rng.normal(0.0, 0.3, (N, len(Estimates.names())))
    currents = []
    for k in range(3):
        m[:, 2], m[:, 3] = a[:, 0] * k * law.T, a[:, 1] * k * law.T   # v_sf, v_sr ramps
        currents.append(law.step(Estimates.from_matrix(m)))
    assert np.all(currents[0] == 0.0)                  # no previous velocity: off
    v_mr = np.stack([m[:, 8], m[:, 9]], axis=-1)
    assert np.array_equal(currents[2], np.where(a * v_mr > 0.0, 1.33, 0.0))
    mask = np.zeros(N, dtype=bool)
    mask[:10] = True
    law.reset(mask)                                    # those rows forget their history
    m[:, 2], m[:, 3] = a[:, 0] * 3 * law.T, a[:, 1] * 3 * law.T
    after = law.step(Estimates.from_matrix(m))
    assert np.all(after[:10] == 0.0)
    assert np.array_equal(after[10:], currents[2][10:])
    # a new i_on keeps the history (adopt): the next call is not "fresh"
    new = registry.make_controller(CP.replace(algorithm="add", **{"add.i_on": 0.9}), MP, N,
                                   previous=law)
    assert isinstance(new, AccelerationDrivenDamping) and not new.fresh.any()


def test_passive_at_any_current_is_one_name_everywhere():
    est = _est(5, 3)
    for name, i in (("passive_0A", 0.0), ("passive_0.5A", 0.5), ("passive_1.33A", 1.33)):
        cp = CP.replace(algorithm=name)
        assert np.all(registry.make_controller(cp, MP, 3).step(est) == i)
        assert controller_label(cp.algorithm, cp.passive_current) == name
    assert controller_label("passive", 0.5) == "passive_0.5A"
    with pytest.raises(ParameterError, match="passive_current = 2.0: must be <= 1.33"):
        registry.check(CP.replace(algorithm="passive_2A"))


@pytest.mark.parametrize("change, message", [
    ({"algorithm": "lqr"}, "algorithm = 'lqr': unknown controller"),
    ({"algorithm": "os.path:join"}, "is not a controller"),
    ({"algorithm": "no_such_module_xyz:Law"}, "cannot load 'no_such_module_xyz:Law': "
                                              "ModuleNotFoundError"),
    ({"hybrid.alpha": 1.5}, r"hybrid.alpha = 1.5: must be in \[0, 1\]"),
    ({"groundhook.g_f": "x"}, "groundhook.g_f = 'x': must be a number"),
    ({"groundhook.gain": 1.0}, "groundhook: unknown parameter"),
    ({"nolaw.k": 1.0}, "no controller 'nolaw'"),
])
def test_bad_controllers_and_law_parameters_are_refused_with_the_reason(change, message):
    with pytest.raises(ParameterError, match=message):
        registry.check(CP.replace(**change))


def test_law_parameters_from_a_file_nested_or_dotted(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("algorithm: hybrid\nhybrid:\n  alpha: 0.25\ngroundhook.g_r: 700.0\n")
    cp = load_controller_params(f, overrides={"hybrid.g_sky": 2000.0})
    assert dict(cp.law_params) == {"hybrid.alpha": 0.25, "groundhook.g_r": 700.0,
                                   "hybrid.g_sky": 2000.0}
    law = registry.make_controller(cp, MP, 1)
    assert dict(law.p) == {"alpha": 0.25, "g_sky": 2000.0, "g_ground": 800.0}
    assert load_controller_params(overrides=cp.flat()) == cp
