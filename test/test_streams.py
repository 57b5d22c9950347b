"""Sensor streams (model/streams.py): each option against its definition, seeding, the ideal
stream as the plant's samples, and refused values."""
import math

import numpy as np
import pytest

from mr_halfcar_ros.model.streams import STREAM_CHANNELS, SensorStreams
from mr_halfcar_ros.nodes.codec import SensorCodec
from mr_halfcar_ros.params import STREAM_NAMES, ParameterError, load_model_params

MP = load_model_params()
DT_NS = 1_000_000


def streams(**per_topic):
    return load_model_params(overrides={f"stream_{t}": o for t, o in per_topic.items()})


def run(mp, n_samples, n=1, ids=None, readings=None):
    """Every delivered message: (plant sample delivered at, topic, stamps, values, delivered)."""
    ss = SensorStreams(mp, n, ids)
    rng = np.random.default_rng(3)
    out = []
    for k in range(n_samples):
        r = rng.standard_normal((n, 7)) if readings is None else readings(k, n)
        for m in ss.step(k, r):
            out.append((k, STREAM_NAMES[m.stream], m.stamps.copy(), m.values.copy(),
                        m.delivered.copy(), r[:, STREAM_CHANNELS[STREAM_NAMES[m.stream]]]))
    return out


def ramp(k, n):
    return np.full((n, 7), float(k))


def test_the_channel_map_is_the_codecs():
    assert dict(SensorCodec().index) == STREAM_CHANNELS


def test_the_ideal_stream_is_every_plant_sample_at_once_with_its_stamp():
    msgs = run(MP, 50)
    assert len(msgs) == 50 * 5
    for k, _, stamps, values, delivered, truth in msgs:
        assert stamps[0] == k * DT_NS and delivered.all() and np.array_equal(values, truth)


def test_400_hz_takes_the_nearest_plant_sample_and_stamps_it():
    msgs = [m for m in run(streams(imu_body_front={"rate_hz": 400.0}), 101, readings=ramp)
            if m[1] == "imu_body_front"]
    ks = [m[0] for m in msgs]
    # nominal instants n * 2.5 ms, nearest 1 ms sample (ties up): 0, 3, 5, 8, 10, ...
    assert ks == [math.floor(n * 2.5 + 0.5) for n in range(len(ks))] and ks[-1] == 100
    for k, _, stamps, values, *_ in msgs:
        assert stamps[0] == k * DT_NS and values[0, 0] == k     # the value of that sample


def test_delay_and_offset_shift_delivery_and_stamp():
    mp = streams(accel_axle_rear={"delay": 0.002, "clock_offset": -0.25})
    msgs = [m for m in run(mp, 30, readings=ramp) if m[1] == "accel_axle_rear"]
    assert [m[0] for m in msgs] == list(range(2, 30))
    for k, _, stamps, values, *_ in msgs:
        assert values[0, 0] == k - 2 and stamps[0] == (k - 2) * DT_NS - 250_000_000


def test_jitter_is_white_with_the_stated_standard_deviation():
    mp = streams(imu_body_rear={"jitter": 2e-4})
    msgs = [m for m in run(mp, 4000, readings=ramp) if m[1] == "imu_body_rear"]
    err = np.array([m[2][0] - m[0] * DT_NS for m in msgs]) * 1e-9
    assert abs(err.std() / 2e-4 - 1.0) < 0.05 and abs(err.mean()) < 2e-4 * 5 / math.sqrt(4000)
    assert abs(np.corrcoef(err[1:], err[:-1])[0, 1]) < 0.06


def test_dropouts_lose_the_stated_fraction_and_bursts_lose_runs():
    mp = streams(damper_stroke={"dropout": 0.1},
                 accel_axle_front={"burst_rate": 2.0, "burst_length": 0.05})
    msgs = run(mp, 20000, n=2, readings=ramp)
    lost = np.array([~m[4] for m in msgs if m[1] == "damper_stroke"])
    p = lost.mean()
    assert abs(p - 0.1) < 4 * math.sqrt(0.1 * 0.9 / lost.size)
    b = np.array([~m[4][0] for m in msgs if m[1] == "accel_axle_front"])
    starts = np.flatnonzero(b[1:] & ~b[:-1]) + 1
    # about 2 bursts per second over 20 s, each exactly 50 ms of lost messages
    assert 20 <= len(starts) <= 65
    for s in starts[:-1]:
        assert b[s:s + 50].all()


def test_lsb_range_and_drift():
    mp = streams(accel_axle_front={"lsb": 0.25, "range": 1.5},
                 imu_body_front={"drift": 0.01, "gyro_range": 0.5})
    msgs = run(mp, 10000, n=40, ids=np.arange(40))
    q = np.concatenate([m[3] for m in msgs if m[1] == "accel_axle_front"])
    assert np.all(np.abs(q) <= 1.5) and np.array_equal(q, np.round(q / 0.25) * 0.25)
    imu = [m for m in msgs if m[1] == "imu_body_front"]
    assert max(np.abs(m[3][:, 1]).max() for m in imu) <= 0.5
    # random walk: the bias after t s has variance drift^2 t (over 40 scenarios, t = 10 s)
    bias = imu[-1][3][:, 0] - imu[-1][5][:, 0]
    assert 0.5 < np.sqrt(np.mean(bias ** 2)) / (0.01 * math.sqrt(10.0)) < 1.5


def test_a_scenario_sees_the_same_stream_in_any_batch_and_reset_repeats_it():
    mp = streams(imu_body_rear={"jitter": 1e-4, "dropout": 0.2})
    many = run(mp, 300, n=3, ids=np.array([4, 7, 9]), readings=ramp)
    one = run(mp, 300, n=1, ids=np.array([7]), readings=ramp)
    a = [(m[2][1], m[4][1]) for m in many if m[1] == "imu_body_rear"]
    b = [(m[2][0], m[4][0]) for m in one if m[1] == "imu_body_rear"]
    assert a == b
    ss = SensorStreams(mp, 1)
    first = [m.stamps[0] for k in range(100) for m in ss.step(k, ramp(k, 1))]
    ss.reset()
    assert first == [m.stamps[0] for k in range(100) for m in ss.step(k, ramp(k, 1))]


@pytest.mark.parametrize("section, value, reason", [
    ({"jitter": -1e-4}, None, "jitter = -0.0001: must be >= 0"),
    ({"dropout": 1.0}, None, "dropout = 1.0: must be in [0, 1)"),
    ({"dropout": -0.1}, None, "dropout = -0.1: must be >= 0"),
    ({"rate_hz": 1500.0}, None, "rate_hz = 1500.0: must be <= the plant rate 1000 Hz"),
    ({"burst_rate": 1.0}, None, "burst_rate and burst_length go together"),
    ({"gyro_lsb": 0.1}, None, "gyro_* options belong to imu_body_front"),
    ({"fail_channel": 2}, None, "the topic has 1 channel"),
])
def test_out_of_range_stream_parameters_are_refused_with_the_reason(section, value, reason):
    with pytest.raises(ParameterError, match="stream_imu_body_rear") as exc:
        streams(imu_body_rear=section)
    assert reason in str(exc.value)
