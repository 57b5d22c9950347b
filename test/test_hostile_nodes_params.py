"""Node-side smaller items of issue 16 (item 10): a mixed SetParameters request through the real
service is all-or-nothing (as SetParametersAtomically is); the recorder refuses unknown
parameters (one line, exit 2); `--help` of a node executable prints its usage and does nothing
(no run, no bag)."""
import subprocess
import sys

import pytest
from helpers import env, spin_until
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from mr_halfcar_ros.nodes.controller_node import ControllerNode
from mr_halfcar_ros.nodes.plant_node import PlantNode


def _parameter_client(ros_context, graph, node):
    """(executor spinning `node` and a client node, a parameter client of `node`, ready)."""
    client_node = graph(Node("param_client", context=ros_context))
    ex = graph(EventsExecutor(context=ros_context))
    ex.add_node(node)
    ex.add_node(client_node)
    client = AsyncParameterClient(client_node, node.get_fully_qualified_name())
    spin_until(ex, client.services_are_ready, 30.0, "no parameter services")
    return ex, client


@pytest.mark.parametrize("make, good, bad", [
    (ControllerNode, ("failsafe_current", 0.3), ("damper_travel", -0.1)),
    (PlantNode, ("command_timeout", 0.7), ("fallback", "explode"))])
def test_a_mixed_set_parameters_request_changes_nothing(ros_context, graph, make, good, bad):
    node = graph(make(context=ros_context))
    ex, client = _parameter_client(ros_context, graph, node)
    before = node.get_parameter(good[0]).value
    fut = client.set_parameters([Parameter(good[0], value=good[1]),
                                 Parameter(bad[0], value=bad[1])])
    spin_until(ex, fut.done, 30.0, "no answer")
    results = fut.result().results
    assert len(results) == 2 and not any(r.successful for r in results)
    assert all(bad[0] in r.reason and "nothing applied" in r.reason for r in results)
    assert node.get_parameter(good[0]).value == before      # the good one was not applied
    fut = client.set_parameters([Parameter(good[0], value=good[1])])     # alone: accepted
    spin_until(ex, fut.done, 30.0, "no answer")
    assert fut.result().results[0].successful
    assert node.get_parameter(good[0]).value == good[1]


def test_a_dump_of_every_parameter_loads_back_read_only_ones_included(ros_context, graph):
    """`ros2 param load` of a `ros2 param dump` sends every parameter, the read-only ones at
    their values too: checked by hand, it applied nothing ("Trying to set a read-only
    parameter: autostart")."""
    node = graph(ControllerNode(context=ros_context))
    ex, client = _parameter_client(ros_context, graph, node)
    dump = list(node.get_parameters_by_prefix("").values())
    assert any(node.describe_parameter(p.name).read_only for p in dump)     # autostart, ...
    dump = [Parameter("failsafe_current", value=0.3) if p.name == "failsafe_current" else p
            for p in dump]
    fut = client.set_parameters(dump)
    spin_until(ex, fut.done, 30.0, "no answer")
    results = fut.result().results
    assert len(results) == len(dump) and all(r.successful for r in results), results[0].reason
    assert node.get_parameter("failsafe_current").value == 0.3
    # a read-only parameter at another value is still refused, and nothing applied
    fut = client.set_parameters([Parameter("failsafe_current", value=0.4),
                                 Parameter("autostart", value=False)])
    spin_until(ex, fut.done, 30.0, "no answer")
    results = fut.result().results
    assert not any(r.successful for r in results) and "read-only" in results[0].reason
    assert node.get_parameter("failsafe_current").value == 0.3
    # what `ros2 param load` makes of fxlms_zeta: 1.0e-15 (rclpy's loader): refused, by name
    fut = client.set_parameters([Parameter("failsafe_current", value=0.4),
                                 Parameter("fxlms_zeta", value="1e-15")])
    spin_until(ex, fut.done, 30.0, "no answer")
    reason = fut.result().results[0].reason
    assert not fut.result().results[0].successful
    assert "nothing applied: fxlms_zeta string for a double (a number sent as the string " \
        "'1e-15'" in reason and "ros2 param set" in reason, reason


def _run(module, *args, cwd):
    return subprocess.run([sys.executable, "-m", module, *args], env=env(), cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_recorder_refuses_unknown_parameters(tmp_path):
    r = _run("mr_halfcar_ros.nodes.recorder_node", "--ros-args", "-p",
             f"bag:={tmp_path / 'b'}", "-p", "storgae:=mcap", cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown parameter(s) storgae" in lines[0], r.stderr
    assert not (tmp_path / "b").exists()
    # the other nodes' names (a shared /** section) are not the recorder's typo
    ok = _run("mr_halfcar_ros.nodes.recorder_node", "--help", cwd=tmp_path)
    assert ok.returncode == 0


@pytest.mark.parametrize("module", ["plant_node", "recorder_node", "controller_node"])
def test_help_prints_usage_and_does_nothing(tmp_path, module):
    r = _run(f"mr_halfcar_ros.nodes.{module}", "--help", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: mr-halfcar-") and "--ros-args" in r.stdout
    assert "[INFO]" not in r.stdout + r.stderr                    # no node ran
    assert list(tmp_path.iterdir()) == []                         # no bag, no file


@pytest.mark.parametrize("section, text, says", [
    ("recorder", "storage: zip", "recorder: storage = 'zip'"),
    ("/**", "command_timeout: -1.0", "plant: command_timeout = -1.0"),
    ("plant", "fallback: explode", "plant: fallback = 'explode'")])
def test_run_params_file_plant_and_recorder_values_are_validated(tmp_path, capfd, section,
                                                                   text, says):
    from mr_halfcar_ros.nodes import graph as run_graph
    f = tmp_path / "p.yaml"
    f.write_text(f"'{section}':\n  ros__parameters:\n    {text}\n")
    rc = run_graph.main(["--quiet", "--params-file", str(f), "--controllers", "skyhook",
                         "--phases", "in", "--freqs", "2.0:2.0:1.0", "--dwell", "0.2",
                         "--eval-window", "0.1", "--out", str(tmp_path / "out")])
    err = capfd.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert str(f) in err[0] and says in err[0]        # the user's file, the value
    assert not (tmp_path / "out").exists()
