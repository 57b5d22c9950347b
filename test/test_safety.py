"""Safety of the pure core (control/safety.py and its use in estimator and control):
implausible samples rejected with the estimator holding its last good state, commands always
finite and in [0, i_max], diverged FxLMS filters reset; property-based (hypothesis) checks of the
inverse tanh model, the estimator and the message codecs."""
import math
import struct

import numpy as np
import pytest
from helpers import plant_readings
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.control.estimator import VelocityEstimator
from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.control.safety import safe_current, safe_currents
from mr_halfcar_ros.model.damper import inverse_tanh_current
from mr_halfcar_ros.nodes import codec
from mr_halfcar_ros.params import load_controller_params, load_model_params
from mr_halfcar_ros.signals import SensorReadings

MP = load_model_params()
CP = load_controller_params()
I_MAX = MP.bouc_wen.i_max
PROP = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
any_float = st.floats(allow_nan=True, allow_infinity=True)
# readings a healthy sensor set can give, and anything at all
plausible_row = st.tuples(*[st.floats(-400.0, 400.0)] * 2, st.floats(-30.0, 30.0),
                          *[st.floats(-400.0, 400.0)] * 2, *[st.floats(-0.099, 0.099)] * 2)
any_row = st.tuples(*[any_float] * 7)


def _readings(row):
    return SensorReadings.from_matrix(np.array([row], dtype=float))


GOOD = plant_readings(300)


@pytest.mark.parametrize("field,value", [("acc_body_f", math.nan), ("gyro_pitch", math.inf),
                                         ("acc_axle_r", 51 * 9.81), ("stroke_f", 0.11),
                                         ("stroke_r", -math.inf)])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_implausible_sample_rejected_estimator_holds(field, value, backend):
    rt = ControllerRuntime(CP, MP, 1, kernels_for(backend))
    for k, row in enumerate(GOOD[:200]):
        rt.on_sample(k, _readings(row))
    before = rt.estimator.state.copy()
    est_before = rt.estimator.estimates.as_matrix()
    bad = dict(zip(SensorReadings.names(), GOOD[200]))
    bad[field] = value
    out = rt.on_sample(200, _readings([bad[n] for n in SensorReadings.names()]))
    assert rt.rejected == 1
    assert np.array_equal(rt.estimator.state, before)   # held: exactly the last good state
    assert np.array_equal(rt.estimator.estimates.as_matrix(), est_before)
    assert out is not None and np.all(np.isfinite(out)) and np.all((out >= 0) & (out <= I_MAX))
    # and it carries on with the next good sample
    rt.on_sample(201, _readings(GOOD[201]))
    assert np.all(np.isfinite(rt.estimator.estimates.as_matrix()))


def test_rejection_is_per_scenario_and_fault_free_runs_are_unchanged():
    cp = CP
    a, b = ControllerRuntime(cp, MP, 2), ControllerRuntime(cp, MP, 1)
    for k, row in enumerate(GOOD[:100]):
        m2 = np.array([row, row])
        if k == 50:
            m2[1, 0] = math.nan                      # scenario 1 glitches, scenario 0 does not
        oa = a.on_sample(k, SensorReadings.from_matrix(m2))
        ob = b.on_sample(k, _readings(row))
        if ob is not None:
            assert np.array_equal(oa[0], ob[0])      # bit for bit: untouched by the other's fault
    assert a.rejected == 1 and b.rejected == 0


def test_plausibility_limits_come_from_the_parameters():
    row = list(GOOD[10])
    row[SensorReadings.names().index("stroke_f")] = 0.05
    assert VelocityEstimator(MP, CP, 1).update(_readings(row))[0]
    assert not VelocityEstimator(MP, CP.replace(damper_travel=0.04), 1).update(_readings(row))[0]


def test_output_guard_failsafe_on_nan_and_clip():
    assert np.array_equal(safe_currents(np.array([[math.nan, 2.0]]), I_MAX, 0.5), [[0.5, I_MAX]])
    x = np.array([[0.0, 1.2]])
    assert safe_currents(x, I_MAX, 0.5) is x


def test_the_guard_for_one_current_is_the_guard_for_many_bit_for_bit():
    # safe_current (the compiled loop's, accel/closed_loop.py) against safe_currents, on every
    # kind of value, a fail-safe current inside and one outside the range; also compiled
    i_max = I_MAX
    values = [math.nan, math.inf, -math.inf, -0.0, 0.0, -1e-9, 0.5, i_max, i_max + 1e-9, 7.0]
    kn = kernels_for("numba")
    for failsafe in (0.3, i_max + 1.0):
        many = safe_currents(np.array(values), i_max, failsafe)
        for fn in (safe_current, kn.safe_current):
            one = [fn(v, i_max, failsafe) for v in values]
            assert struct.pack(f"{len(values)}d", *(v for v, _ in one)) == many.tobytes()
            assert [bad for _, bad in one] == [not (0.0 <= v <= i_max) for v in values]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_diverged_fxlms_weights_are_reset_and_control_goes_on(backend):
    cp = CP.replace(algorithm="mixed_fxlms")
    rt = ControllerRuntime(cp, MP, 1, kernels_for(backend))
    for k, row in enumerate(GOOD[:100]):
        rt.on_sample(k, _readings(row))
    f = rt.controller.fxlms
    f.h[:] = math.nan
    out = rt.on_sample(100, _readings(GOOD[100]))
    assert rt.weight_resets == 1 and np.all(np.isfinite(f.h)) and not f.h.any()
    assert np.all(np.isfinite(out)) and np.all((out >= 0) & (out <= I_MAX))
    f.h[0, 3] = 2 * cp.fxlms_weight_limit             # finite but beyond the bound
    rt.on_sample(102, _readings(GOOD[102]))
    assert rt.weight_resets == 2 and np.abs(f.h).max() <= cp.fxlms_weight_limit
    for k in range(103, 200):
        out = rt.on_sample(k, _readings(GOOD[k]))
    assert np.all(np.isfinite(f.h))


# ---------------------------------------------------------------- property-based

@PROP
@given(F=any_float, z=any_float, v=any_float)
def test_inverse_tanh_current_is_finite_and_in_range(F, z, v):
    i = inverse_tanh_current(np.array([F]), np.array([z]), np.array([v]), MP.tanh, I_MAX)
    assert np.all(np.isfinite(i)) and np.all((i >= 0.0) & (i <= I_MAX))


@PROP
@given(rows=st.lists(plausible_row, min_size=1, max_size=40))
def test_estimator_stays_finite_on_any_plausible_readings(rows):
    est = VelocityEstimator(MP, CP, 1)
    for row in rows:
        est.update(_readings(row))
        assert np.all(np.isfinite(est.estimates.as_matrix()))


@PROP
@given(rows=st.lists(st.one_of(plausible_row, any_row), min_size=1, max_size=30),
       algorithm=st.sampled_from(["skyhook", "skyhook2d_heave", "mixed_fxlms", "passive"]))
def test_runtime_commands_finite_and_in_range_on_any_readings(rows, algorithm):
    rt = ControllerRuntime(CP.replace(algorithm=algorithm), MP, 1)
    for k, row in enumerate(rows):
        out = rt.on_sample(2 * k, _readings(row))
        assert np.all(np.isfinite(out)) and np.all((out >= 0.0) & (out <= I_MAX)), (row, out)
        assert np.all(np.isfinite(rt.estimator.estimates.as_matrix()))


STAMPS = st.integers(min_value=0, max_value=(2**31 - 1) * 10**9 + 999_999_999)


@PROP
@given(stamp=STAMPS, data=st.data())
def test_codecs_round_trip_any_values_bit_for_bit(stamp, data):
    for key in ("current_cmd", "truth", "imu_body_front", "damper_stroke"):
        c = codec.codec(key)
        values = data.draw(st.lists(any_float, min_size=c.n, max_size=c.n))
        s, back = c.decode(c.encode(stamp, values))
        assert s == stamp
        assert struct.pack(f"<{c.n}d", *back) == struct.pack(f"<{c.n}d", *values)
        s2, back2 = c.decode_msg(c.to_msg(stamp, values))        # the slow path agrees
        assert s2 == stamp and struct.pack(f"<{c.n}d", *back2) == struct.pack(f"<{c.n}d", *values)


@PROP
@given(names=st.lists(st.sampled_from(["i_f", "i_r", "x", ""]), max_size=4),
       pos=st.lists(any_float, max_size=4))
def test_command_decoding_of_foreign_messages_is_a_value_error_or_a_full_vector(names, pos):
    c = codec.codec("current_cmd")
    msg = c.cls()
    msg.name, msg.position = names, pos
    try:
        stamp, values = c.decode_msg(msg)
    except ValueError:
        return
    assert len(values) == c.n


@PROP
@given(row=any_row)
def test_sensor_codec_then_runtime_never_commands_nan(row):
    sc = codec.SensorCodec()
    back = np.full(7, np.nan)
    for key, data in sc.encode(5_000_000, list(row)).items():
        sc.decode_into(key, data, back)
    rt = ControllerRuntime(CP, MP, 1)
    out = rt.on_sample(0, SensorReadings.from_matrix(back[None, :]))
    assert np.all(np.isfinite(out)) and np.all((out >= 0.0) & (out <= I_MAX))


def test_only_rejected_samples_for_the_sensor_timeout_give_the_failsafe_current():
    cp = CP.replace(sensor_timeout=0.02, failsafe_current=0.5)
    rt = ControllerRuntime(cp, MP, 1)
    for k, row in enumerate(GOOD[:100]):
        rt.on_sample(k, _readings(row))
    broken = [list(r) for r in GOOD[100:160]]
    for r in broken:
        r[SensorReadings.names().index("stroke_r")] = 0.3      # the stroke sensor is broken
    outs = [rt.on_sample(100 + j, _readings(r)) for j, r in enumerate(broken)]
    cmds = [o for o in outs if o is not None]
    n_limit = round(0.02 / MP.timing.dt)
    assert not np.array_equal(cmds[0], [[0.5, 0.5]])           # within the timeout: held estimate
    assert all(np.array_equal(o, [[0.5, 0.5]]) for o in outs[n_limit + 2::][::2] if o is not None)
    assert rt.blind.all() and rt.blind_commands > 0
    rt.on_sample(160, _readings(GOOD[160]))                    # a good sample: control again
    assert not rt.blind.any()
