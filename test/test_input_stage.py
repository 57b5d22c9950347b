"""The controller's input stage (control/input_stage.py) against the exact-stamp path, and its
degraded modes per dead sensor, in the batch engine."""
import numpy as np
import pytest

from mr_halfcar_ros.control.input_stage import InputStage
from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.model.streams import StreamMessage
from mr_halfcar_ros.offline.batch import Scenario, run_batch, sweep_scenarios
from mr_halfcar_ros.params import STREAM_NAMES, load_controller_params, load_model_params

MP = load_model_params()
CP = load_controller_params()
ALGOS = ("passive", "skyhook", "skyhook2d_heave", "skyhook2d_pitch", "mixed_fxlms")


def streams(**per_topic):
    """The model with stream options {topic: {option: value}}."""
    return load_model_params(overrides={f"stream_{t}": o for t, o in per_topic.items()})


def test_the_ideal_stream_through_the_input_stage_gives_todays_numbers_bit_for_bit():
    noisy = load_model_params(overrides={"sensors": {"accel_noise_std": 0.05,
                                                     "gyro_noise_std": 0.002,
                                                     "stroke_noise_std": 1e-4}})
    sc = sweep_scenarios([CP.replace(algorithm=a) for a in ALGOS], ["in", "anti"], [1.3, 6.0])
    old = run_batch(sc, noisy, dwell=1.0, eval_window=0.5, record=("i_f", "i_r", "v_s"))
    new = run_batch(sc, noisy, dwell=1.0, eval_window=0.5, record=("i_f", "i_r", "v_s"),
                    input_stage=True)
    for name in old.T:
        assert np.array_equal(old.T[name], new.T[name]), name
    for name in old.traces:
        assert np.array_equal(old.traces[name], new.traces[name]), name


@pytest.mark.parametrize("topic", STREAM_NAMES)
def test_each_sensor_dying_and_returning_in_batch(topic):
    # the topic falls silent from 0.4 s to 0.7 s: after sensor_timeout the stated mode, at once
    # back to full when it returns; a body sensor gives the fail-safe current meanwhile
    mp = streams(**{topic: {"fail_from": 0.4, "fail_until": 0.7}})
    cp = CP.replace(algorithm="skyhook")
    rt = ControllerRuntime(cp, mp, 1)
    stage = InputStage(rt, mp)
    from mr_halfcar_ros.model.streams import SensorStreams
    from mr_halfcar_ros.offline.batch import prepare
    _, _, plant, _ = prepare([Scenario(cp, "in", 2.0)], mp, 1.0)
    ss = SensorStreams(mp, 1)
    expect = {"imu_body_front": "failsafe", "imu_body_rear": "failsafe",
              "accel_axle_front": "no_axle_f", "accel_axle_rear": "no_axle_r",
              "damper_stroke": "no_stroke_f+no_stroke_r"}[topic]
    modes, cmds = [], []
    for k in range(1000):
        readings, _ = plant.sample_arrays()
        for m in ss.step(k, readings):
            stage.receive(m, k * 1_000_000)
        out = stage.tick(k, k * 1_000_000)
        if out is not None:
            plant.apply_currents(out)
            cmds.append(out[0].copy())
        modes.append(stage.mode())
        plant.advance()
    timeout_k = int(round(cp.sensor_timeout * 1000))
    assert set(modes[:400 + timeout_k]) == {"full"}
    assert set(modes[401 + timeout_k:700]) == {expect}
    assert set(modes[700:]) == {"full"}
    during = np.array(cmds[(401 + timeout_k) // 2 + 1:350])
    if expect == "failsafe":
        assert np.all(during == cp.failsafe_current)
    else:
        assert not np.all(during == cp.failsafe_current)
    assert not np.all(np.array(cmds[360:]) == cp.failsafe_current)


def test_without_strokes_the_damper_velocity_comes_from_the_accelerometers():
    # a dead stroke sensor (the front channel reads NaN, the topic still comes): the front damper
    # velocity, from the body and axle accelerometers alone, stays close to the truth (the
    # leaky relative-acceleration integral, corner f_hp = 0.1 Hz: < 10 % error at 2 Hz and up)
    mp = streams(damper_stroke={"fail_from": 0.001, "fail_channel": 1})
    cp = CP.replace(algorithm="skyhook")
    res = run_batch([Scenario(cp, "in", 4.0)], mp, dwell=3.0, eval_window=1.0,
                    record=("v_mr_f",))
    ref = run_batch([Scenario(cp, "in", 4.0)], MP, dwell=3.0, eval_window=1.0)
    assert abs(res.T["T_vs"][0] / ref.T["T_vs"][0] - 1.0) < 0.1


def test_stage_with_a_future_stamped_sample_keeps_using_the_stream():
    # issue 16 item 4: one sample stamped an hour ahead is rejected and counted; the following
    # samples keep coming in (before the fix every later sample was dropped as older)
    rt = ControllerRuntime(CP.replace(algorithm="skyhook"), MP, 1)
    stage = InputStage(rt, MP)
    row = np.array([[9.81, 9.81, 0.0, 9.81, 9.81, 0.0, 0.0]])
    for k in range(200):
        stamp = 3600 * 10**9 if k == 50 else k * 10**6
        for s, t in enumerate(STREAM_NAMES):
            from mr_halfcar_ros.model.streams import STREAM_CHANNELS
            stage.receive(StreamMessage(s, np.array([stamp]), row[:, STREAM_CHANNELS[t]],
                                        np.array([True])), k * 10**6)
        stage.tick(k, k * 10**6)
    assert all(j == (0, 1) for j in stage.stamp_rejects.values())
    assert np.all(stage.received == 199)
    assert stage.mode() == "full"
