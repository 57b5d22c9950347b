"""Two cars on one domain (issue 14, finding 6): two plant + controller graphs in the namespaces
/car1 and /car2, without a single remap, run their programs independently: each car's topics
are under its namespace, each controller sees only its own plant's samples and each plant only
its own controller's commands; /clock and /diagnostics stay global."""
from helpers import spin_until
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.endpoints import ros_name
from mr_halfcar_ros.nodes.plant_node import PlantNode, make_program


def _car(ctx, add, ns):
    ros = ["--ros-args", "-r", f"__ns:={ns}"]
    plant = add(PlantNode(context=ctx, cli_args=ros, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("command_timeout", value=5.0)]))
    ctrl = add(ControllerNode(context=ctx, cli_args=ros, parameter_overrides=[
        Parameter("algorithm", value="skyhook")]))
    return plant, ctrl


def test_two_cars_in_two_namespaces_share_a_domain_without_remaps(ros_context, graph):
    con = load_contract()
    cars = {ns: _car(ros_context, graph, ns) for ns in ("/car1", "/car2")}
    ex = graph(EventsExecutor(context=ros_context))
    for plant, ctrl in cars.values():
        ex.add_node(plant)
        ex.add_node(ctrl)
    node = cars["/car1"][0]
    for ns in cars:
        for key in ("truth", "current_cmd", "segment", *(k for k in con.topics
                                                         if k.startswith(("imu", "accel")))):
            name = ns + con[key].name
            spin_until(ex, lambda name=name: node.count_publishers(name) == 1,
                       what=f"{name}: one publisher")
        assert node.count_publishers(con["truth"].name) == 0      # nothing at the root
    # different programs: 0.4 s at 2 Hz and 0.6 s at 3 Hz
    cars["/car1"][0].begin(make_program([2.0], "in", 0.4, 0.2, 0.3))
    cars["/car2"][0].begin(make_program([3.0], "anti", 0.6, 0.2, 0.3))
    spin_until(ex, lambda: all(p.done for p, _ in cars.values()), timeout=60.0,
               what="both programs done")
    spin_until(ex, lambda: all(c.n_samples > 0 and c.last_stamp is not None
                               for _, c in cars.values()), what="samples seen")
    for ns, (plant, ctrl) in cars.items():
        # no sample of the other car: never more samples than this car's plant published
        assert 0 < ctrl.n_samples <= plant.published["sensors"], (ns, ctrl.n_samples)
        assert plant.n_invalid_cmds == 0
        # (the controller's own commands, and the fail-safe ones idle after the program)
        assert plant.n_cmds <= ctrl.n_cmds + ctrl.n_failsafe_cmds + ctrl.n_idle_cmds, ns
    p1, p2 = cars["/car1"][0], cars["/car2"][0]
    assert p1.published["sensors"] == 400 and p2.published["sensors"] == 600
    assert cars["/car1"][1].seg_index == 0 and cars["/car2"][1].seg_index == 0
    assert [r["frequency_hz"] for r in p1.results] == [2.0]
    assert [r["frequency_hz"] for r in p2.results] == [3.0]
    assert ros_name("truth") == "halfcar/ground_truth" and ros_name("clock") == "/clock"
