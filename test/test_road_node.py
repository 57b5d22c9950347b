"""The plant node on a road (nodes/road_params.py): its parameters refused at start and at run
time when bad, recorded in the bag, and a lockstep graph's bag gives the batch engine's numbers
(rel 1e-9) for the road's metrics."""
import pytest
import yaml
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.model.roadspec import RoadSpec
from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.nodes.plant_node import PlantNode
from mr_halfcar_ros.offline.bagio import Bag
from mr_halfcar_ros.offline.metrics.stream import METRICS, RunMetrics
from mr_halfcar_ros.offline.roadsweep.run import run_roads
from mr_halfcar_ros.params import load_model_params
from mr_halfcar_ros.signals import GroundTruth

DWELL, EVAL = 1.0, 0.5
ROAD = RoadSpec("iso8608", "D", 15.0, 4)


def test_lockstep_graph_bag_on_an_iso_road_gives_the_batch_metrics(tmp_path):
    pf = tmp_path / "road.yaml"
    pf.write_text(yaml.safe_dump({"plant": {"ros__parameters": {
        "road": ROAD.kind, "road_class": ROAD.road_class, "speed": ROAD.speed,
        "seed": ROAD.seed}}}))
    bag = tmp_path / "bag"
    out = run_graph.run(run_graph.build_parser().parse_args(
        ["--quiet", "--controllers", "passive_0A,skyhook", "--phases", "in", "--freqs",
         "2.0:2.0:1", "--dwell", str(DWELL), "--eval-window", str(EVAL), "--params-file",
         str(pf), "--bag", str(bag)]))
    assert out["summary"]["command_timeouts"] == 0 and out["summary"]["dropped_samples"] == 0
    segs = out["segments"]
    assert [(s["road"], s["road_class"], s["speed"], s["road_seed"]) for s in segs] == [
        ("iso8608", "D", 15.0, 4)] * 2
    mp = load_model_params()
    cps = {c.name: c.cp for c in out["configs"]}
    configs = [(s["controller"], cps[s["controller"]]) for s in segs]
    batch, *_ = run_roads(configs, [ROAD], mp, DWELL)
    with Bag(bag) as b:
        truth = b.read_vectors(load_contract()["truth"].name, GroundTruth.names()).values
        stored = yaml.safe_load(b.custom_data["mr_halfcar.run_params"])
    n = int(round(DWELL / mp.timing.dt))
    assert truth.shape[0] == 2 * n
    for j, row in enumerate(batch):
        m = RunMetrics(mp.vehicle, 1, mp.timing.plant_rate_hz, configs[j][1].damper_travel)
        for k in range(n):
            m.add(truth[j * n + k][None, :])
        got = m.results()
        for name in METRICS:
            assert float(got[name][0]) == pytest.approx(row.values[name], rel=1e-9, abs=1e-15)
    assert batch[0].values["aw_cg"] != batch[1].values["aw_cg"]       # controllers differ
    plant = stored["/plant"]["ros__parameters"]
    assert (plant["road"], plant["road_class"], plant["speed"], plant["seed"]) == (
        "iso8608", "D", 15.0, 4)


@pytest.mark.parametrize("overrides, words", [
    ([Parameter("road", value="iso8608"), Parameter("speed", value=1.0),
      Parameter("dwell", value=1.0), Parameter("eval_window", value=0.5)], "wheelbase delay"),
    ([Parameter("road", value="profile"), Parameter("profile_file", value="/nope/x.csv")],
     "x.csv: not found"),
    ([Parameter("road_class", value="Q")], "road_class"),
])
def test_bad_road_parameters_are_refused_at_start(ros_context, overrides, words):
    with pytest.raises(ValueError, match=words):
        PlantNode(context=ros_context, parameter_overrides=overrides)


def test_bad_road_parameters_are_refused_at_run_time(ros_context, graph):
    plant = graph(PlantNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep")]))
    for params, words in (([Parameter("road", value="iso8608"), Parameter("speed", value=0.2)],
                           "wheelbase delay"),
                          ([Parameter("road", value="gravel")], "road"),
                          ([Parameter("road", value="profile")], "profile_file")):
        res = plant.set_parameters_atomically(params)
        assert not res.successful and words in res.reason, res.reason
    assert plant.set_parameters_atomically([Parameter("road", value="pothole"),
                                            Parameter("speed", value=30.0)]).successful
    assert plant.program_from_parameters()[0].road == RoadSpec("pothole", speed=30.0)
