"""ISO 8608 random road profiles (model/iso8608.py): the class PSDs, the generated spectra, the
consistency of elevation and velocity, and the wheelbase delay."""
import numpy as np
import pytest
from scipy import signal

from mr_halfcar_ros.model.iso8608 import (
    N0,
    ROAD_CLASSES,
    displacement_psd,
    gd_n0,
    hermite,
    iso8608_profile,
    wheel_inputs,
)
from mr_halfcar_ros.params import load_model_params

VEHICLE = load_model_params().vehicle
WHEELBASE = VEHICLE.L_f + VEHICLE.L_r


def test_class_means_are_the_standards_table():
    table = [16, 64, 256, 1024, 4096, 16384, 65536, 262144]
    assert [gd_n0(c) for c in ROAD_CLASSES] == pytest.approx([g * 1e-6 for g in table])
    assert displacement_psd(2 * N0, "C") == pytest.approx(256e-6 / 4)     # (n/n0)^-2


def octave_bands(lo, hi):
    edges = lo * 2.0 ** np.arange(0, np.log2(hi / lo) + 1e-9)
    return list(zip(edges[:-1], edges[1:]))


@pytest.mark.parametrize("road_class", ["B", "D"])
def test_spatial_psd_is_within_10_percent_of_the_class_in_every_octave(road_class):
    """Welch with segments of 2^17 points (2.6 km: 29 bins in the lowest octave, so that the
    window's leakage across the band's lower edge stays small), averaged over 10 seeds."""
    dx, seeds = 0.02, range(10)
    est = []
    for seed in seeds:
        p = iso8608_profile(road_class, 8000.0, seed, dx=dx)
        n, g = signal.welch(p.z[int(20 / dx):], fs=1 / dx, nperseg=2 ** 17)
        est.append(g)
    g = np.mean(est, axis=0)
    for lo, hi in octave_bands(0.011, 2.83):
        band = (n >= lo) & (n < hi)
        ratio = np.mean(g[band]) / np.mean(displacement_psd(n[band], road_class))
        assert abs(ratio - 1.0) < 0.10, (lo, hi, ratio)


@pytest.mark.parametrize("speed", [10.0, 30.0])
def test_temporal_psd_at_speed_is_the_spatial_one_scaled(speed):
    """At speed v, f = n v and G(f) = Gd(f / v) / v: checked in every octave of the band that
    lies below 200 Hz, on the front wheel's elevation sampled at 250 Hz (10 m/s) or 1 kHz
    (30 m/s), Welch segments of 30 bins per lowest octave or more, 6 seeds."""
    fs = 250.0 if speed < 20.0 else 1000.0
    duration = 8000.0 / speed
    nperseg = 2 ** int(np.ceil(np.log2(30 * fs / (0.011 * speed))))
    t = np.arange(int(duration * fs)) / fs
    est = []
    for seed in range(6):
        p = iso8608_profile("C", speed * duration + 1.0, seed)
        z_f, _, _, _ = wheel_inputs(p, t, speed, WHEELBASE)
        f, g = signal.welch(z_f[int(2 * fs):], fs=fs, nperseg=nperseg)
        est.append(g)
    g = np.mean(est, axis=0)
    for lo, hi in octave_bands(0.011 * speed, min(2.83 * speed, 200.0)):
        band = (f >= lo) & (f < hi)
        model = displacement_psd(f[band] / speed, "C") / speed
        assert abs(np.mean(g[band]) / np.mean(model) - 1.0) < 0.10, (lo, hi)


def test_road_velocity_is_the_time_derivative_of_the_elevation():
    p = iso8608_profile("D", 200.0, 4)
    speed, fs = 25.0, 20000.0
    t = np.arange(int(4 * fs)) / fs
    z_f, v_f, z_r, v_r = wheel_inputs(p, t, speed, WHEELBASE)
    for z, v in ((z_f, v_f), (z_r, v_r)):
        dz = (z[2:] - z[:-2]) * (fs / 2)                  # central difference, O(dt^2)
        assert np.max(np.abs(dz - v[1:-1])) < 1e-4 * np.max(np.abs(v))
    # the interpolant passes through the grid
    x = np.arange(0, 2000) * p.dx
    np.testing.assert_allclose(hermite(p, x)[0], p.z[:2000], rtol=0, atol=1e-15)
    np.testing.assert_allclose(hermite(p, x)[1], p.slope[:2000], rtol=0, atol=1e-12)


def test_rear_wheel_meets_the_front_track_a_wheelbase_later():
    p = iso8608_profile("C", 400.0, 7)
    fs, delay_samples = 1000.0, 125
    speed = WHEELBASE / (delay_samples / fs)
    t = np.arange(int(10 * fs)) / fs
    z_f, v_f, z_r, v_r = wheel_inputs(p, t, speed, WHEELBASE)
    np.testing.assert_allclose(z_r[delay_samples:], z_f[:-delay_samples], rtol=0, atol=1e-14)
    np.testing.assert_allclose(v_r[delay_samples:], v_f[:-delay_samples], rtol=0, atol=1e-12)
    assert np.all(z_r[:delay_samples] == 0.0)             # before it reaches the start: flat


def test_profiles_are_deterministic_per_seed_and_start_flat():
    a, b = iso8608_profile("E", 300.0, 11), iso8608_profile("E", 300.0, 11)
    np.testing.assert_array_equal(a.z, b.z)
    assert not np.array_equal(a.z, iso8608_profile("E", 300.0, 12).z)
    assert a.z[0] == 0.0 and a.slope[0] == 0.0
    # the class only scales the road: class F is class E x 2 in elevation (Gd x 4)
    np.testing.assert_allclose(iso8608_profile("F", 300.0, 11).z, 2.0 * a.z, rtol=1e-12)


@pytest.mark.parametrize("call, match", [
    (lambda: gd_n0("Z"), "road class"),
    (lambda: iso8608_profile("A", 100.0, 0, dx=0.1), "dx"),
    (lambda: iso8608_profile("A", 100.0, 0, n_band=(1.0, 0.5)), "band"),
    (lambda: iso8608_profile("A", float("nan"), 0), "length"),
    (lambda: wheel_inputs(iso8608_profile("A", 50.0, 0), np.array([0.0]), 0.0, 1.0), "speed"),
    (lambda: wheel_inputs(iso8608_profile("A", 50.0, 0), np.array([0.0]), 120.0, 1.0), "speed"),
    (lambda: wheel_inputs(iso8608_profile("A", 50.0, 0), np.array([10.0]), 30.0, 1.0), "beyond"),
])
def test_bad_input_is_refused_with_the_reason(call, match):
    with pytest.raises(ValueError, match=match):
        call()
