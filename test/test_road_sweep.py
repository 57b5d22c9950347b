"""mr-halfcar-sweep --road: the streamed metrics agree with the whole-run formulas, a scenario's
numbers do not depend on its batch, metrics.csv / summary.csv, and bad input refused."""
import csv

import numpy as np
import pytest

from mr_halfcar_ros.model.roadspec import RoadSpec
from mr_halfcar_ros.offline import sweep
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.offline.metrics.iso2631 import WE, WK, weighted
from mr_halfcar_ros.offline.metrics.road_holding import road_holding
from mr_halfcar_ros.offline.metrics.stream import METRICS, RunMetrics
from mr_halfcar_ros.offline.metrics.working_space import working_space
from mr_halfcar_ros.offline.roadsweep.run import run_roads
from mr_halfcar_ros.offline.roadsweep.tables import column
from mr_halfcar_ros.params import load_controller_params, load_model_params
from mr_halfcar_ros.signals import GroundTruth

MP = load_model_params()
CP = load_controller_params()
V = MP.vehicle


def test_streamed_metrics_are_the_whole_run_formulas():
    specs = [RoadSpec("iso8608", "D", 20.0, 1), RoadSpec("pothole", speed=12.0, position=2.0)]
    sc = [Scenario(CP.replace(algorithm="skyhook"), "in", 0.0, road=s) for s in specs]
    stream = RunMetrics(V, 2, 1000.0, CP.damper_travel, block=97)    # blocks split anywhere
    res = run_batch(sc, MP, dwell=1.2, eval_window=1.2, observe=stream.add,
                    record=GroundTruth.names())
    got = stream.results()
    tr = GroundTruth(**res.traces)
    a_f, a_r = tr.a_s - V.L_f * tr.eps_s, tr.a_s + V.L_r * tr.eps_s
    for name, x, wt in (("aw_cg", tr.a_s, WK), ("aw_front", a_f, WK), ("aw_rear", a_r, WK),
                        ("aw_pitch", tr.eps_s, WE)):
        y = weighted(x, wt, 1000.0)
        assert np.allclose(got[name], np.sqrt(np.mean(y * y, axis=0)), rtol=1e-10), name
        vdv = (np.sum(y ** 4, axis=0) / 1000.0) ** 0.25
        assert np.allclose(got[name.replace("aw", "vdv")], vdv, rtol=1e-10), name
    # ISO 2631-1 8.2: point vibration total value, k_z = 1, k_ry = 0.4 m/rad (seated comfort)
    wz = {p: weighted(x, WK, 1000.0) for p, x in (("cg", tr.a_s), ("front", a_f), ("rear", a_r))}
    wp = weighted(tr.eps_s, WE, 1000.0)
    for p, y in wz.items():
        av = np.sqrt(np.mean(y * y + (0.4 * wp) ** 2, axis=0))
        assert np.allclose(got[f"av_{p}"], av, rtol=1e-10), p
        assert np.all(got[f"av_{p}"] >= got[f"aw_{p}"])
    rh = road_holding(V, tr)
    for i, axle in enumerate("fr"):
        assert np.allclose(got[f"tyre_load_{axle}"], rh.rms_ratio[i], rtol=1e-10)
        assert np.array_equal(got[f"lift_off_{axle}"], rh.lift_off[i])
        ws = working_space(getattr(tr, f"z_mr_{axle}"), CP.damper_travel)
        assert np.allclose(got[f"stroke_rms_{axle}"], ws.rms, rtol=1e-10)
        assert np.array_equal(got[f"stroke_peak_{axle}"], ws.peak)
    assert np.all(got["aw_cg"] > 0.01)                     # the road did shake the car


def test_a_scenarios_metrics_do_not_depend_on_its_batch():
    cfg = [("skyhook", CP.replace(algorithm="skyhook"))]
    alone, *_ = run_roads(cfg, [RoadSpec("iso8608", "C", 15.0, 2)], MP, 1.0)
    mixed, *_ = run_roads(cfg + [("passive_0A", CP.replace(algorithm="passive"))],
                          [RoadSpec("iso8608", "E", 30.0, 4), RoadSpec("iso8608", "C", 15.0, 2),
                           RoadSpec("iso8608", "B", 15.0, 9)], MP, 1.0)
    assert alone[0].values == mixed[1].values
    assert alone[0].values != mixed[2].values


def test_road_sweep_writes_metrics_and_summary(tmp_path):
    out = tmp_path / "r"
    rc = sweep.main(["--out", str(out), "--quiet", "--controllers", "skyhook", "--road",
                     "iso8608", "--road-class", "B,D", "--speed", "10,25", "--seeds", "2",
                     "--duration", "0.6"])
    assert rc == 0
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert len(rows) == 2 * 2 * 2 * 2                      # (passive 0 A + skyhook) x B,D x 2 x 2
    assert {r["controller"] for r in rows} == {"passive_0A", "skyhook"}
    assert all(column(m) in rows[0] for m in METRICS) and "aw_cg_m_s2" in rows[0]
    d = [float(r["aw_cg_m_s2"]) for r in rows if r["class"] == "D"]
    b = [float(r["aw_cg_m_s2"]) for r in rows if r["class"] == "B"]
    assert np.mean(d) > 2.0 * np.mean(b)                    # 4x the amplitude, same seeds
    summary = list(csv.DictReader(open(out / "summary.csv")))
    assert len(summary) == 8 and all(s["n_seeds"] == "2" for s in summary)
    first = [float(r["aw_cg_m_s2"]) for r in rows[:2]]
    assert float(summary[0]["aw_cg_m_s2_mean"]) == pytest.approx(np.mean(first), rel=1e-7)
    assert (out / "tradeoff.png").stat().st_size > 1000


@pytest.mark.parametrize("extra, words", [
    (["--road", "gravel"], "--road 'gravel': unknown"),
    (["--road", "iso8608", "--road-class", "C,Q"], "--road-class: unknown Q"),
    (["--road", "iso8608", "--speed", "0"], "--speed '0': must be in (0, 100]"),
    (["--road", "iso8608", "--speed", "120"], "--speed '120': must be in (0, 100]"),
    (["--road", "iso8608", "--speed", "5", "--duration", "0.3"], "wheelbase delay"),
    (["--road", "iso8608", "--seeds", "0"], "--seeds 0: must be in [1, 10000]"),
    (["--road", "profile", "--profile-file", "/nonexistent/p.csv"], "p.csv: not found"),
    (["--road", "bump", "--speed", "5", "--duration", "1"], "does not pass the obstacle"),
])
def test_bad_road_options_one_line_exit_2_nothing_written(tmp_path, capsys, extra, words):
    out = tmp_path / "never"
    assert sweep.main(["--out", str(out), "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()


def test_malformed_profile_file_is_refused_with_its_line(tmp_path, capsys):
    f = tmp_path / "p.csv"
    f.write_text("0,0\n1,0\n2,x\n")
    out = tmp_path / "never"
    assert sweep.main(["--out", str(out), "--quiet", "--road", "profile", "--profile-file",
                       str(f), "--speed", "1", "--duration", "3"]) == 2
    assert "p.csv:3:" in capsys.readouterr().err
    assert not out.exists()
