"""Roads of the plant (model/track.py, roads.py, roadspec.py, profile_csv.py): the rear wheel a
wheelbase behind exactly, v = dz/dt, the bump train untouched, class scaling, obstacles and
profiles in closed form, refused files."""
import numpy as np
import pytest

from mr_halfcar_ros.accel import kernels
from mr_halfcar_ros.accel.backend import make_plant
from mr_halfcar_ros.model.iso8608 import hermite, iso8608_profile
from mr_halfcar_ros.model.profile_csv import ProfileError, profile_track, read_profile_csv
from mr_halfcar_ros.model.road import BumpTrain, road_accelerations, road_inputs
from mr_halfcar_ros.model.roads import wheel_accelerations, wheel_inputs
from mr_halfcar_ros.model.roadspec import RoadSpec, check_duration, track_road
from mr_halfcar_ros.params import load_model_params
from mr_halfcar_ros.signals import GroundTruth

MP = load_model_params()
WB = MP.vehicle.L_f + MP.vehicle.L_r


def _truth(road, n_samples, backend="numba"):
    plant = make_plant(MP, road, backend=backend)
    out = []
    for _ in range(n_samples):
        _, truth = plant.sample_arrays()
        out.append(truth)
        plant.apply_currents(np.full((road.n, 2), 0.4))
        plant.advance()
    return GroundTruth.from_matrix(np.array(out))


def test_rear_wheel_meets_the_front_track_a_wheelbase_delay_later_to_the_sample():
    delay = 100                                       # samples of 1 ms
    speed = WB / (delay * MP.timing.dt)
    road = track_road([RoadSpec("iso8608", "D", speed, 3)], 1.0, WB)
    tr = _truth(road, 1000)
    assert np.max(np.abs(tr.z_rf)) > 1e-3             # the road is not flat
    for front, rear in ((tr.z_rf, tr.z_rr), (tr.v_rf, tr.v_rr), (tr.a_rf, tr.a_rr)):
        scale = np.max(np.abs(front))
        assert np.max(np.abs(rear[delay:, 0] - front[:-delay, 0])) < 1e-9 * scale
        assert np.all(rear[:delay] == 0.0)            # flat before the rear reaches x = 0
        shifted = np.max(np.abs(rear[delay + 1:, 0] - front[:-delay - 1, 0]))
        assert shifted > 1e-3 * scale                 # one sample off is visibly wrong


def test_road_velocity_and_acceleration_are_the_time_derivatives_of_the_displacement():
    road = track_road([RoadSpec("iso8608", "E", 17.0, 5), RoadSpec("pothole", speed=9.0,
                                                                   position=1.0)], 1.5, WB)
    t = np.arange(0.2, 1.4, 1e-5)
    r = road.kernel_args
    rows = [wheel_inputs(tk, r) for tk in t]
    z = np.array([[row[0], row[2]] for row in rows]).reshape(t.size, 4)
    v = np.array([[row[1], row[3]] for row in rows]).reshape(t.size, 4)
    a = np.array([wheel_accelerations(tk, r) for tk in t]).reshape(t.size, 4)
    # integrated (trapezoid, 10 us steps) v gives z and a gives v back, across the grid's
    # knots (where the Hermite curvature, and so a, jumps: the trapezoid's error there bounds
    # the second tolerance)
    for rate, value, tol in ((v, z, 1e-6), (a, v, 2e-3)):
        steps = 0.5 * (rate[1:] + rate[:-1]) * np.diff(t)[:, None]
        integral = np.concatenate([np.zeros((1, 4)), np.cumsum(steps, axis=0)])
        err = np.max(np.abs(value - value[0] - integral))
        assert err < tol * np.max(np.abs(value)), err


def test_the_bump_train_is_todays_formula_bit_for_bit_on_both_paths():
    road = BumpTrain([1.3, 4.7, 9.1], [False, True, True], 0.3)
    r = road.kernel_args
    for t in (-0.1, 0.0, 0.123456, 3.3):
        want = road_inputs(t, road.omega, road.antiphase_f, road.amplitude)
        assert all(np.array_equal(a, b) for a, b in zip(wheel_inputs(t, r), want))
        want_a = road_accelerations(t, road.omega, road.antiphase_f, road.amplitude)
        assert all(np.array_equal(a, b) for a, b in zip(wheel_accelerations(t, r), want_a))
        for j in range(3):
            one = kernels._one(r, j)
            got = kernels.wheel_inputs(t, one)
            ref = kernels.road_inputs(t, road.omega[j], road.antiphase_f[j], road.amplitude)
            assert got == ref


def test_compiled_and_numpy_plants_agree_on_tracks():
    road = track_road([RoadSpec("iso8608", "C", 25.0, 0), RoadSpec("bump", speed=6.0,
                                                                   position=0.5)], 0.5, WB)
    a, b = _truth(road, 300, "numba"), _truth(road, 300, "numpy")
    for name in ("z_s", "a_s", "z_rr", "v_rf", "a_rr"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-15), name


def test_a_class_scales_its_seeds_unit_profile_and_classes_share_one_track():
    specs = [RoadSpec("iso8608", c, 20.0, 7) for c in "BCD"]
    road = track_road(specs, 2.0, WB)
    assert road.tz.shape[0] == 1 and list(road.scale) == [2.0, 4.0, 8.0]
    direct = iso8608_profile("C", 40.0 + 0.08, 7)
    n = direct.z.size
    assert np.allclose(4.0 * road.tz[0, :n], direct.z, rtol=1e-12, atol=1e-15)
    other_seed = track_road([RoadSpec("iso8608", "C", 20.0, 8)], 2.0, WB)
    assert not np.allclose(other_seed.tz[0, :n], road.tz[0, :n])


def test_track_interpolation_is_model_iso8608_hermite():
    p = iso8608_profile("D", 30.0, 2)
    x = np.linspace(-1.0, 29.0, 777)
    road = track_road([RoadSpec("iso8608", "A", 1.0, 2)], 30.0, WB)
    r = road.kernel_args
    z_f = np.array([wheel_inputs(xk, r)[0] for xk in x]).ravel()    # speed 1: x = t
    assert np.allclose(8.0 * z_f, hermite(p, x)[0], rtol=1e-12, atol=1e-15)


def test_a_single_bump_and_pothole_in_closed_form_flat_before_and_after():
    h, length, x0, v = 0.06, 0.8, 3.0, 8.0
    road = track_road([RoadSpec("bump", speed=v, height=h, length=length, position=x0),
                       RoadSpec("pothole", speed=v, height=h, length=length, position=x0)],
                      1.0, WB)
    r = road.kernel_args
    for x in (0.0, 2.9, 3.0, 3.2, 3.4, 3.55, 3.8, 5.0):
        z = wheel_inputs(x / v, r)[0]
        want = 0.5 * h * (1 - np.cos(2 * np.pi * (x - x0) / length)) if x0 <= x <= x0 + length \
            else 0.0
        assert z[0] == pytest.approx(want, abs=1e-6 * h) and z[1] == pytest.approx(-want,
                                                                                   abs=1e-6 * h)


def test_a_measured_profile_is_resampled_by_a_cubic_spline(tmp_path):
    x = np.linspace(5.0, 105.0, 401)
    z = 0.01 * np.sin(2 * np.pi * x / 7.0) + 0.3
    f = tmp_path / "road.csv"
    f.write_text("# measured\ndistance_m,elevation_m\n" + "".join(
        f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), z.tolist())))
    zt, st = profile_track(f, 90.0, 0.02)
    g = 0.02 * np.arange(zt.size)
    inner = (g > 1.0) & (g < 89.0)
    want = 0.01 * np.sin(2 * np.pi * (g + 5.0) / 7.0) + 0.3 - z[0]
    assert np.max(np.abs(zt - want)[inner]) < 1e-6
    slope = 0.01 * 2 * np.pi / 7.0 * np.cos(2 * np.pi * (g + 5.0) / 7.0)
    assert np.max(np.abs(st - slope)[inner]) < 1e-5


@pytest.mark.parametrize("text, where", [
    ("0,0\n1,0\n2,abc\n3,0\n", ":3:"), ("0,0\n1,nan\n2,0\n3,0\n", ":2:"),
    ("0,0\n1,0\n1,0\n3,0\n", ":3:"), ("0,0\n2,0\n1,0\n3,0\n", ":3:"),
    ("0,0\n1,0,5\n2,0\n3,0\n", ":2:"), ("0,0\n1,0\n", "need at least 4")])
def test_bad_profile_files_are_refused_with_the_file_and_line(tmp_path, text, where):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ProfileError, match="bad.csv") as err:
        read_profile_csv(f)
    assert where in str(err.value)


def test_missing_or_short_profile_files_are_refused(tmp_path):
    with pytest.raises(ProfileError, match="nothere.csv: not found"):
        read_profile_csv(tmp_path / "nothere.csv")
    f = tmp_path / "short.csv"
    f.write_text("0,0\n10,0.01\n20,0\n30,0.01\n")
    with pytest.raises(ProfileError, match="shorter than the run"):
        profile_track(f, 31.0, 0.02)


def test_bad_road_specs_name_the_parameter():
    for kw, word in ((dict(kind="gravel"), "road"), (dict(kind="iso8608", road_class="Z",
                                                           speed=10.0), "road_class"),
                     (dict(kind="iso8608", road_class="C", speed=0.0), "speed"),
                     (dict(kind="iso8608", road_class="C", speed=101.0), "speed"),
                     (dict(kind="bump", speed=5.0, height=-0.1), "height"),
                     (dict(kind="profile", speed=5.0), "profile_file")):
        with pytest.raises(ValueError, match=f"^{word}"):
            RoadSpec(**kw)
    with pytest.raises(ValueError, match="wheelbase delay"):
        check_duration(RoadSpec("iso8608", "C", 10.0), 0.2, WB)
