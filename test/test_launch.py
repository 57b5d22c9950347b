"""Issue 14, finding 8: the launch files. `launch` is not on PyPI, so the tests check what they
can without it: setup.py installs launch/*.launch.py to share/mr_halfcar_ros/launch, each file
builds its nodes from nodes/launch_spec.py, and every node it would start - executable, name,
namespace, parameters and params file - exists and loads here (the real node classes with the
same parameters). Where `launch` imports, the launch description is built too."""
import ast
import importlib.util

import pytest
from helpers import ROOT
from rclpy.parameter import Parameter

from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.launch_spec import ARGUMENTS, GRAPHS, node_specs, shipped_params_file
from mr_halfcar_ros.nodes.plant_node import PlantNode
from mr_halfcar_ros.nodes.recorder_node import RecorderNode

LAUNCH = sorted((ROOT / "launch").glob("*.launch.py"))
CLASSES = {"mr-halfcar-plant": PlantNode, "mr-halfcar-controller": ControllerNode,
           "mr-halfcar-recorder": RecorderNode}


def _console_scripts():
    tree = ast.parse((ROOT / "setup.py").read_text())
    for n in ast.walk(tree):
        if isinstance(n, ast.Dict):
            for k, v in zip(n.keys, n.values):
                if isinstance(k, ast.Constant) and k.value == "console_scripts":
                    return {s.split("=")[0].strip() for s in ast.literal_eval(v)}
    return set()


def test_setup_installs_the_launch_files_and_each_names_its_graph():
    assert {p.name for p in LAUNCH} == {f"{g}.launch.py" for g in GRAPHS}
    assert "('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py')))" in (
        ROOT / "setup.py").read_text()
    for path in LAUNCH:
        tree = ast.parse(path.read_text())
        graph = [n.value.value for n in tree.body if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], "id", "") == "GRAPH"]
        assert graph == [path.name.split(".")[0]]
        assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
                   for n in tree.body)
        assert "launch_description(GRAPH)" in path.read_text()   # launch_spec builds it


CASES = [("realtime", {}),
         ("lockstep", {"record": "true"}),
         ("realtime", {"namespace": "/car1", "params_file": "mixed_fxlms", "record": "true"}),
         ("lockstep", {"namespace": "/car2", "algorithm": "skyhook2d_pitch"})]


@pytest.mark.parametrize("graph_name,args", CASES)
def test_every_node_a_launch_file_starts_exists_and_loads(ros_context, graph, tmp_path,
                                                          graph_name, args):
    args = dict(args)
    if "params_file" in args:
        args["params_file"] = shipped_params_file(args["params_file"])
    args["bag"] = str(tmp_path / "bag")
    scripts = _console_scripts()
    specs = node_specs(graph_name, args)
    assert [s.name for s in specs][:2] == ["plant", "controller"]
    assert ("recorder" in [s.name for s in specs]) == (args.get("record") == "true")
    for spec in specs:
        assert spec.executable in scripts
        files = [p for p in spec.parameters if isinstance(p, str)]
        values = {k: v for p in spec.parameters if isinstance(p, dict) for k, v in p.items()}
        cli = ["--ros-args", *(["-r", f"__ns:={spec.namespace}"] if spec.namespace else []),
               *[x for f in files for x in ("--params-file", f)]]
        node = graph(CLASSES[spec.executable](
            context=ros_context, cli_args=cli, node_name=spec.name,
            parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]))
        assert node.get_namespace() == (spec.namespace or "/")
        for k, v in values.items():
            assert node.get_parameter(k).value == v, (spec.name, k)
        if spec.name == "controller":
            expect = args.get("algorithm") or ("mixed_fxlms" if files else "skyhook")
            assert node.cp.algorithm == expect
            assert node.use_sim == (graph_name == "lockstep")


def test_the_plant_ends_the_launch_unless_told_not_to():
    for graph_name in GRAPHS:
        specs = node_specs(graph_name, {"record": "true"})
        assert [s.name for s in specs if s.ends_launch] == ["plant"]
        specs = node_specs(graph_name, {"record": "true", "exit_with_plant": "False"})
        assert not any(s.ends_launch for s in specs)
    for name in ("exit_with_plant", "autostart"):
        with pytest.raises(ValueError, match=f"{name} must be true or false, not 'yes'"):
            node_specs("lockstep", {name: "yes"})


def test_arguments_are_documented():
    for a in ARGUMENTS:
        assert a.description
    text = (ROOT / "docs" / "ros_graph.md").read_text()
    for a in ARGUMENTS:
        assert f"`{a.name}" in text, a.name


@pytest.mark.skipif(importlib.util.find_spec("launch") is None
                    or importlib.util.find_spec("launch_ros") is None,
                    reason="launch / launch_ros are not installed (not on PyPI for Jazzy; "
                           "docs/ros_platform.md: build them from source in a temp venv)")
@pytest.mark.parametrize("path", LAUNCH, ids=lambda p: p.name)
def test_the_launch_description_builds(path):
    from launch import LaunchContext
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    names = {a.name for a in ld.get_launch_arguments()}
    assert names == {a.name for a in ARGUMENTS}
    ctx = LaunchContext()
    for a in ld.get_launch_arguments():
        a.visit(ctx)
    made = [e for e in ld.entities if type(e).__name__ == "OpaqueFunction"][0].visit(ctx)
    nodes = [n for n in made if hasattr(n, "node_executable")]
    assert [n.node_executable for n in nodes][:2] == ["mr-halfcar-plant",
                                                      "mr-halfcar-controller"]
    # exit_with_plant:=true (the default): the plant's exit shuts the launch down
    handlers = [h for h in made if type(h).__name__ == "RegisterEventHandler"]
    assert len(handlers) == 1 and type(handlers[0].event_handler).__name__ == "OnProcessExit"
