"""Parameters: the paper's defaults load, bad values are refused with a reason that names them."""
import dataclasses

import pytest

from mr_halfcar_ros.params import (
    ALGORITHMS,
    ControllerParams,
    ParameterError,
    describe,
    load_controller_params,
    load_model_params,
)


def test_defaults_are_the_papers_values():
    mp = load_model_params()
    v = mp.vehicle
    assert (v.m_s, v.I_sL, v.k_sf, v.c_sr) == (348.0, 175.2, 28000.0, 2464.0)
    assert mp.bouc_wen.alpha_poly == (93506.0, 888021.0, 27374.0, -294583.0)
    assert (mp.bouc_wen.t_mr, mp.bouc_wen.i_max, mp.tanh.alpha1) == (0.012, 1.33, 1215.0)
    assert (mp.timing.dt, mp.timing.control_every) == (0.001, 2)
    cp = load_controller_params()
    assert (cp.g_f, cp.g_r, cp.fxlms_taps, cp.fxlms_mu, cp.fxlms_leakage, cp.fxlms_zeta) == (
        1800.0, 1400.0, 128, 0.007, 0.997, 1e-15)


@pytest.mark.parametrize("override, message", [
    ({"vehicle": {"m_s": -1.0}}, "vehicle.m_s = -1.0: must be > 0"),
    ({"vehicle": {"m_s": "heavy"}}, "vehicle.m_s = 'heavy': must be a number"),
    ({"vehicle": {"mass": 3.0}}, "unknown parameter 'mass'"),
    ({"bouc_wen": {"alpha_poly": [1.0, 2.0]}}, "bouc_wen.alpha_poly"),
    ({"timing": {"control_rate_hz": 300.0}}, "whole multiple"),
    ({"timing": {"substeps": 0}}, "timing.substeps = 0: must be >= 1"),
    ({"vehicle": {"alpha_mr_f_deg": 95.0}}, "must be <= 90.0"),
])
def test_bad_model_values_name_the_parameter(override, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(".", r"\.")):
        load_model_params(overrides=override)


def test_controller_values_are_validated_on_replace():
    cp = load_controller_params()
    from mr_halfcar_ros.control import registry  # the algorithm: any registered name
    with pytest.raises(ParameterError, match="algorithm = 'lqg': unknown controller; known: "
                                             "passive, skyhook"):
        registry.check(cp.replace(algorithm="lqg"))
    with pytest.raises(ParameterError, match="g_f = -5.0: must be >= 0.0"):
        cp.replace(g_f=-5.0)
    with pytest.raises(ParameterError, match="fxlms_taps = 2.5: must be an integer"):
        cp.replace(fxlms_taps=2.5)
    # eq. 19 divides by r'r + zeta, and r = 0 from rest: zeta = 0 is refused, not a crash later
    with pytest.raises(ParameterError, match="fxlms_zeta = 0.0: must be > 0.0"):
        cp.replace(fxlms_zeta=0.0)
    assert cp.replace(g_f=1500).g_f == 1500.0
    assert set(ALGORITHMS) <= set(registry.known_names())
    assert "law_params" not in describe(ControllerParams)


def test_a_user_file_overrides_a_subset(tmp_path):
    f = tmp_path / "car.yaml"
    f.write_text("vehicle:\n  m_s: 400.0\n")
    assert load_model_params(f).vehicle.m_s == 400.0
    assert load_model_params(f).vehicle.I_sL == 175.2
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: [1, 2\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_model_params(bad)
    with pytest.raises(ParameterError, match="not found"):
        load_controller_params(tmp_path / "missing.yaml")
    assert dataclasses.is_dataclass(load_controller_params())
