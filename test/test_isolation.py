"""Discovery stays on this machine: the node processes default ROS_AUTOMATIC_DISCOVERY_RANGE to
LOCALHOST, mr-halfcar-run also takes a private domain id, scripts/main and scripts/test set both,
and whatever the user set is kept."""
import os
from pathlib import Path

from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.nodes import process
from mr_halfcar_ros.offline.cli import UsageError

ROOT = Path(__file__).resolve().parents[1]


def test_isolation_defaults_and_user_values_kept():
    env = {}
    process.isolation_defaults(env)
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env = {}
    process.isolation_defaults(env, private_domain=True)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 82 <= int(env["ROS_DOMAIN_ID"]) <= 101
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "7"}
    process.isolation_defaults(env, private_domain=True)
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "7"}


def test_run_graph_main_isolates_before_starting_ros(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    seen = {}

    def fake_run(args):
        seen.update({k: os.environ.get(k)
                     for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        raise UsageError("stop here")

    monkeypatch.setattr(run_graph, "run", fake_run)
    assert run_graph.main(["--quiet"]) == 2
    assert seen["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert seen["ROS_DOMAIN_ID"] is not None


def test_node_processes_default_to_localhost(monkeypatch):
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    import rclpy

    calls = []
    monkeypatch.setattr(rclpy, "init", lambda **kw: calls.append(
        os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")))
    stop = process.init_process(["x"])
    stop.restore()
    assert calls == ["LOCALHOST"]


def test_scripts_set_discovery_range_and_domain():
    main = (ROOT / "scripts" / "main").read_text()
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"' in main
    # no domain id of its own: mr-halfcar-run's locked automatic id applies (a PID-derived id
    # could meet another run's; test_concurrent_runs_get_different_automatic_domain_ids)
    assert "ROS_DOMAIN_ID=" not in main
    test = (ROOT / "scripts" / "test").read_text()
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"' in test
    conftest = (ROOT / "test" / "conftest.py").read_text()
    assert "os.environ['ROS_DOMAIN_ID'] = " in conftest          # per pytest run and worker
