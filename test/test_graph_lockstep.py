"""The one-process lockstep graph reproduces the batch engine (every message really goes through
rclpy pub/sub; the controller's configuration is switched through its parameter interface)."""
import json
import os
import signal
import subprocess

import numpy as np
import pytest
from helpers import console, env

from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.nodes.run_plan import build_configs
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.params import load_model_params

T_NAMES = ("T_vs", "T_ws", "T_as", "T_es")


def _run(*argv):
    return run_graph.run(run_graph.build_parser().parse_args(["--quiet", *argv]))


def _batch_T(out, dwell, eval_window, model=None):
    cps = {c.name: c.cp for c in out["configs"]}
    scenarios = [Scenario(cps[s["controller"]], s["phase"], s["frequency_hz"], seed=s["seed"])
                 for s in out["segments"]]
    return run_batch(scenarios, load_model_params(model), dwell=dwell, eval_window=eval_window).T


def _assert_same(out, T):
    for j, seg in enumerate(out["segments"]):
        for name in T_NAMES:
            assert seg[name] == pytest.approx(T[name][j], rel=1e-9, abs=0), (seg, name)


def test_lockstep_graph_reproduces_batch_passive_skyhook_mixed():
    out = _run("--controllers", "passive_0A,skyhook,mixed_fxlms", "--phases", "in,anti",
               "--freqs", "2.0:4.8:2.8", "--dwell", "1.0", "--eval-window", "0.5")
    s = out["summary"]
    assert s["command_timeouts"] == 0 and s["dropped_samples"] == 0
    assert s["steps"] == 12 * 1000
    assert [seg["controller"] for seg in out["segments"]] == (
        ["passive_0A"] * 4 + ["skyhook"] * 4 + ["mixed_fxlms"] * 4)
    assert [(seg["phase"], seg["frequency_hz"]) for seg in out["segments"][:4]] == [
        ("in", 2.0), ("in", 4.8), ("anti", 2.0), ("anti", 4.8)]
    _assert_same(out, _batch_T(out, 1.0, 0.5))
    # the controllers really differ (the comparison is not trivially passing)
    T_vs = np.array([seg["T_vs"] for seg in out["segments"]]).reshape(3, 4)
    assert np.all(np.abs(T_vs[0] - T_vs[1]) > 1e-5) and np.all(np.abs(T_vs[1] - T_vs[2]) > 1e-6)


def test_lockstep_ideal_sensing_cli_outputs(tmp_path):
    rc = run_graph.main(["--quiet", "--controllers", "passive_0A,skyhook", "--phases", "anti",
                         "--freqs", "4.8:4.8:1", "--dwell", "0.6", "--eval-window", "0.3",
                         "--ideal-sensing", "--out", str(tmp_path / "res"),
                         "--results-json", str(tmp_path / "r.json")])
    assert rc == 0
    assert (tmp_path / "res" / "transmissibility.csv").is_file()
    assert (tmp_path / "res" / "indices.csv").is_file()
    data = json.loads((tmp_path / "r.json").read_text())
    out = {"segments": data["segments"],
           "configs": build_configs(["passive_0A", "skyhook"], {}, True)}
    _assert_same(out, _batch_T(out, 0.6, 0.3))


def test_lockstep_with_sensor_noise_reproduces_batch(tmp_path):
    model = tmp_path / "noisy.yaml"
    model.write_text("sensors: {seed: 7, accel_noise_std: 0.05, accel_bias: 0.01, "
                     "gyro_noise_std: 0.002, stroke_noise_std: 1.0e-5}\n")
    out = _run("--controllers", "skyhook,mixed_fxlms", "--phases", "in", "--freqs", "2.0:4.8:2.8",
               "--dwell", "0.8", "--eval-window", "0.4", "--model-params", str(model))
    _assert_same(out, _batch_T(out, 0.8, 0.4, model))
    quiet = _run("--controllers", "skyhook", "--phases", "in", "--freqs", "2.0:2.0:1",
                 "--dwell", "0.8", "--eval-window", "0.4")
    assert quiet["segments"][0]["T_vs"] != out["segments"][0]["T_vs"]     # the noise matters


def test_run_graph_rejects_bad_input(tmp_path, capsys):
    assert run_graph.main(["--controllers", "nonsense", "--quiet"]) == 2
    assert "unknown configuration 'nonsense'" in capsys.readouterr().err
    (tmp_path / "bag").mkdir()
    assert run_graph.main(["--controllers", "skyhook", "--bag", str(tmp_path / "bag"),
                           "--quiet"]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err


def test_two_process_lockstep_with_a_cold_kernel_cache_loses_no_command(tmp_path):
    # On a fresh machine the controller compiles its kernels (~2 s); it must do so before it
    # joins the graph (control.warm_up), not at the first control instant, where a lockstep
    # plant would time out (command_timeout 0.5 s) and run on without commands.
    cold = dict(env(), MR_HALFCAR_NUMBA_CACHE=str(tmp_path / "numba"))
    ctrl = subprocess.Popen(console("mr-halfcar-controller",
                                    "mr_halfcar_ros.nodes.controller_node")
                            + ["--ros-args", "-p", "algorithm:=mixed_fxlms",
                               "-p", "use_sim_time:=true"],
                            env=cold, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        plant = subprocess.run(console("mr-halfcar-plant", "mr_halfcar_ros.nodes.plant_node")
                               + ["--ros-args", "-p", "mode:=lockstep", "-p", "frequencies:=[3.0]",
                                  "-p", "dwell:=0.4", "-p", "eval_window:=0.2",
                                  "-p", "wait_for_controller:=60.0"],
                               env=cold, capture_output=True, text=True, timeout=180)
    finally:
        ctrl.send_signal(signal.SIGINT)
        ctrl_out = ctrl.communicate(timeout=30)[0]
    out = plant.stdout + plant.stderr
    assert plant.returncode == 0, out
    assert "program done: 400 steps" in out, out
    assert "no command" not in out and "fallback" not in out, out
    assert os.listdir(tmp_path / "numba"), "the kernels were not compiled into the cold cache"
    assert ctrl.returncode == 0, ctrl_out
