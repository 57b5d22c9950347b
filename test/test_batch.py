"""Batch engine: vectorisation and the shape of the passive sweep."""
import numpy as np

from mr_halfcar_ros.offline.batch import Scenario, run_batch, sweep_scenarios
from mr_halfcar_ros.params import load_controller_params, load_model_params

MP = load_model_params()
CP = load_controller_params()


def test_n_scenarios_at_once_give_the_same_numbers_as_n_single_runs():
    noisy = load_model_params(overrides={"sensors": {"accel_noise_std": 0.05,
                                                     "gyro_noise_std": 0.002,
                                                     "stroke_noise_std": 1e-4}})
    ctrls = [CP.replace(algorithm=a)
             for a in ("passive", "skyhook", "skyhook2d_pitch", "mixed_fxlms")]
    ctrls.append(CP.replace(algorithm="skyhook", ideal_sensing=True, g_f=900.0))
    sc = sweep_scenarios(ctrls, ["in", "anti"], [1.7, 4.8])
    sc.append(Scenario(ctrls[1], "in", 3.0, seed=5))
    batch = run_batch(sc, noisy, dwell=1.5, eval_window=0.75)
    for j, s in enumerate(sc):
        single = run_batch([s], noisy, dwell=1.5, eval_window=0.75)
        for name in batch.T:
            assert single.T[name][0] == batch.T[name][j], (s, name)


def test_results_come_back_in_the_callers_order():
    a = Scenario(CP.replace(algorithm="passive"), "in", 2.0)
    b = Scenario(CP.replace(algorithm="skyhook"), "anti", 4.0)
    ab = run_batch([a, b], MP, dwell=1.0, eval_window=0.5)
    ba = run_batch([b, a], MP, dwell=1.0, eval_window=0.5)
    for name in ab.T:
        assert np.array_equal(ab.T[name], ba.T[name][::-1])


def test_transmissibility_of_a_stiff_slow_car_tends_to_one_at_low_frequency():
    # limit: far below the heave mode the body follows the road, v_s ~ v_r, T_vs -> 1
    res = run_batch([Scenario(CP.replace(algorithm="passive"), "in", 0.3)], MP, dwell=20.0,
                    eval_window=10.0)
    assert abs(res.T["T_vs"][0] - 1.0) < 0.05
