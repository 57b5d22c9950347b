"""Sensor streams in the lockstep graph (real nodes, every message through rclpy): lockstep =
batch for a non-ideal stream, and a sensor dying and returning."""
import pytest

from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.params import load_model_params

T_NAMES = ("T_vs", "T_ws", "T_as", "T_es")
STREAMS = """
stream_imu_body_front: {rate_hz: 400.0, jitter: 2.0e-4, drift: 0.01, gyro_lsb: 1.0e-4}
stream_imu_body_rear: {rate_hz: 400.0, clock_offset: -0.3, delay: 0.002}
stream_accel_axle_front: {dropout: 0.1, lsb: 0.05}
stream_accel_axle_rear: {burst_rate: 5.0, burst_length: 0.01, range: 40.0}
stream_damper_stroke: {delay: 0.003, dropout: 0.01, fail_from: 0.3, fail_until: 0.45,
  fail_channel: 1}
"""


def _lockstep_vs_batch(model, controllers, dwell, eval_window):
    out = run_graph.run(run_graph.build_parser().parse_args([
        "--quiet", "--controllers", controllers, "--phases", "in", "--freqs", "2.0:4.8:2.8",
        "--dwell", str(dwell), "--eval-window", str(eval_window), "--model-params", str(model)]))
    cps = {c.name: c.cp for c in out["configs"]}
    sc = [Scenario(cps[s["controller"]], s["phase"], s["frequency_hz"], seed=s["seed"])
          for s in out["segments"]]
    T = run_batch(sc, load_model_params(model), dwell=dwell, eval_window=eval_window).T
    return out, T


def test_lockstep_reproduces_batch_with_a_non_ideal_stream(tmp_path):
    model = tmp_path / "streams.yaml"
    model.write_text(STREAMS)
    out, T = _lockstep_vs_batch(model, "skyhook,mixed_fxlms", 0.8, 0.4)
    assert out["summary"]["command_timeouts"] == 0
    for j, seg in enumerate(out["segments"]):
        for name in T_NAMES:
            assert seg[name] == pytest.approx(T[name][j], rel=1e-9, abs=0), (seg, name)
    ideal = run_batch([Scenario(out["configs"][0].cp, "in", 2.0)], load_model_params(),
                      dwell=0.8, eval_window=0.4).T
    assert ideal["T_vs"][0] != out["segments"][0]["T_vs"]       # the stream matters
