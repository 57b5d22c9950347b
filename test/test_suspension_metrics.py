"""Road holding and working space (offline/metrics/road_holding.py, working_space.py)."""
import math

import numpy as np
import pytest

from mr_halfcar_ros.accel.backend import make_plant
from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.offline.metrics.road_holding import (
    dynamic_tyre_loads,
    road_holding,
    static_tyre_loads,
)
from mr_halfcar_ros.offline.metrics.working_space import working_space
from mr_halfcar_ros.params import load_model_params
from mr_halfcar_ros.signals import GroundTruth

MP = load_model_params()
V = MP.vehicle


def test_static_loads_carry_the_whole_car_and_balance_its_moment():
    f, r = static_tyre_loads(V)
    assert f + r == pytest.approx(V.g * (V.m_s + V.m_uf + V.m_ur), rel=1e-12)
    # moments of the sprung weight's share about the CG cancel
    assert (f - V.g * V.m_uf) * V.L_f == pytest.approx((r - V.g * V.m_ur) * V.L_r, rel=1e-12)


def test_dynamic_tyre_loads_are_newtons_law_for_the_whole_car():
    """The suspension forces are internal: F_dyn,f + F_dyn,r = m_s a_s + m_uf a_uf + m_ur a_ur
    at every sample, with a_s from the truth and the wheel accelerations from the (noise-free)
    axle accelerometers, which read a_u + g (eq. 1 evaluated by the plant)."""
    plant = make_plant(MP, BumpTrain([3.0, 7.0], [True, False], MP.road.amplitude))
    worst, scale = 0.0, 0.0
    for k in range(800):
        readings, truth_m = plant.sample_arrays()
        tr = GroundTruth.from_matrix(truth_m)
        f_f, f_r = dynamic_tyre_loads(V, tr.z_s, tr.phi_s, tr.z_mr_f, tr.z_mr_r, tr.v_uf,
                                      tr.v_ur, tr.z_rf, tr.v_rf, tr.z_rr, tr.v_rr)
        a_uf, a_ur = readings[:, 3] - V.g, readings[:, 4] - V.g
        newton = V.m_s * tr.a_s + V.m_uf * a_uf + V.m_ur * a_ur
        worst = max(worst, float(np.max(np.abs(f_f + f_r - newton))))
        scale = max(scale, float(np.max(np.abs(f_f + f_r))))
        plant.apply_currents(np.full((2, 2), 0.3 + 0.3 * (k // 100 % 2)))
        plant.advance()
    assert scale > 100.0 and worst < 1e-9 * scale


def test_road_holding_ratio_and_lift_off_from_a_constructed_wheel_motion():
    """Front wheel 1 mm above the road for half the samples, then as far above it as lifts the
    tyre off (F_dyn = -1.5 F_stat); the rear on the road: closed forms."""
    n = 1000
    f_stat, _ = static_tyre_loads(V)
    gap = np.where(np.arange(n) < n // 2, 1e-3, 1.5 * f_stat / V.k_uf)
    zeros = np.zeros(n)
    # the wheel's height follows from the stroke: z_uf = z_s - L_f phi - z_mr / sin
    truth = GroundTruth(**{name: zeros for name in GroundTruth.names()} | {
        "z_mr_f": -gap * V.sin_f})
    rh = road_holding(V, truth)
    expected = math.sqrt(np.mean((V.k_uf * gap) ** 2)) / f_stat
    assert rh.rms_ratio[0] == pytest.approx(expected, rel=1e-12)
    assert rh.lift_off[0] == 0.5 and rh.rms_ratio[1] == 0.0 and rh.lift_off[1] == 0.0


def test_working_space_of_a_sine_stroke():
    amp, travel = 0.08, 0.05
    t = np.arange(100_000) / 100_000
    ws = working_space(amp * np.sin(2 * np.pi * 5 * t)[:, None] * [1.0, 0.5], travel)
    assert ws.rms[0] == pytest.approx(amp / math.sqrt(2), rel=1e-6)
    assert ws.peak[0] == pytest.approx(amp, rel=1e-6)
    # |sin| > tau/A for a fraction 1 - (2/pi) asin(tau/A) of the time
    assert ws.beyond[0] == pytest.approx(1 - 2 / math.pi * math.asin(travel / amp), abs=1e-4)
    assert ws.beyond[1] == 0.0                        # 0.04 m peak never exceeds 0.05 m


def test_working_space_refuses_a_travel_that_is_not_positive():
    with pytest.raises(ValueError, match="travel"):
        working_space(np.zeros(3), 0.0)
