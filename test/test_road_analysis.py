"""Roads through the whole graph: `mr-halfcar-run --road ...` drives a lockstep graph over a road
(the plant node's road parameters, one segment per road), the segment announcements and the bag's
metadata say the road, and `mr-halfcar-analyze` on the bag gives the metrics of
`mr-halfcar-sweep --road` for the same runs (two independent paths: plant node + bag + analysis
against the batch engine's streamed metrics)."""
import csv

import pytest
import yaml

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.model.roadcode import ROAD_NAMES, road_of
from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.offline import sweep
from mr_halfcar_ros.offline.analyze import main as analyze_main
from mr_halfcar_ros.offline.bagio import Bag
from mr_halfcar_ros.offline.metrics.stream import METRICS
from mr_halfcar_ros.offline.roadsweep.tables import column

ROAD = ["--road", "iso8608", "--road-class", "D", "--speed", "15", "--duration", "1.0"]


def _rows(path):
    with open(path) as fh:
        return {(r["controller"], r["road"], r["class"], r["speed_m_s"], r["seed"]): r
                for r in csv.DictReader(fh)}


def test_run_on_a_road_then_analyze_gives_the_sweep_metrics(tmp_path):
    bag = tmp_path / "bag"
    out = run_graph.run(run_graph.build_parser().parse_args(
        ["--quiet", "--controllers", "passive_0A,skyhook", "--bag", str(bag), *ROAD]))
    assert out["summary"]["command_timeouts"] == 0 and out["summary"]["dropped_samples"] == 0
    assert [(s["controller"], s["road"], s["road_class"], s["speed"]) for s in out["segments"]] \
        == [("passive_0A", "iso8608", "D", 15.0), ("skyhook", "iso8608", "D", 15.0)]

    with Bag(bag) as b:
        seg = b.read_vectors(load_contract()["segment"].name)
        plan = yaml.safe_load(b.custom_data["mr_halfcar.plan"])
        params = yaml.safe_load(b.custom_data["mr_halfcar.run_params"])
    # the announcement names the road, not a bump frequency
    for values in seg.values:
        named = dict(zip(seg.names, values))
        road = road_of(named)
        assert (road.kind, road.road_class, road.speed, road.seed) == ("iso8608", "D", 15.0, 0)
        assert road.length == pytest.approx(15.0)                    # 15 m/s x 1 s
        assert named["frequency_hz"] == named["amplitude"] == 0.0
        assert set(ROAD_NAMES) <= set(seg.names)
    assert [(p["road"], p["road_class"], p["speed_m_s"], p["road_seed"]) for p in plan] == [
        ("iso8608", "D", 15.0, 0)] * 2
    plant = params["/plant"]["ros__parameters"]
    assert (plant["road"], plant["road_class"], plant["speed"], plant["dwell"]) == (
        "iso8608", "D", 15.0, 1.0)

    ana = tmp_path / "ana"
    assert analyze_main([str(bag), "--out", str(ana), "--quiet"]) == 0
    assert not (ana / "transmissibility.csv").exists()        # no bump segment, no T or J
    assert "iso8608 class D, 15 m/s, seed 0, 15 m" in (ana / "summary.md").read_text()
    swp = tmp_path / "sweep"
    assert sweep.main(["--out", str(swp), "--quiet", "--controllers", "skyhook", *ROAD]) == 0
    got, want = _rows(ana / "metrics.csv"), _rows(swp / "metrics.csv")
    assert set(got) == set(want) and len(got) == 2
    for key, w in want.items():
        g = got[key]
        for m in METRICS:
            assert float(g[column(m)]) == pytest.approx(float(w[column(m)]), rel=1e-7,
                                                        abs=1e-12), (key, m)
        assert g["comfort_annex_c"] == w["comfort_annex_c"]
        assert g["clipped"] == w["clipped"]
    a0 = float(got[("passive_0A", "iso8608", "D", "15", "0")][column("aw_cg")])
    a1 = float(got[("skyhook", "iso8608", "D", "15", "0")][column("aw_cg")])
    assert a0 != a1                                              # two controllers, two runs
    assert (ana / "tradeoff.png").stat().st_size > 1000


@pytest.mark.parametrize("extra, words", [
    (["--road", "iso8608", "--speed", "0"], "--speed '0': must be in (0, 100]"),
    (["--road", "iso8608", "--road-class", "Z"], "--road-class: unknown Z"),
    (["--road", "iso8608", "--speed", "2", "--duration", "0.5"], "wheelbase delay"),
    (["--road", "iso8608", "--out", "x"], "--out: a road run has no transmissibilities"),
])
def test_bad_road_options_of_run_one_line_exit_2(tmp_path, capsys, extra, words):
    bag = tmp_path / "never"
    assert run_graph.main(["--quiet", "--bag", str(bag), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not bag.exists()
