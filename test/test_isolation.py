"""Discovery stays on this machine: the node processes default ROS_AUTOMATIC_DISCOVERY_RANGE to
LOCALHOST, mr-halfcar-run also takes a private domain id, scripts/main and scripts/test set both,
and whatever the user set is kept. And it is quick: the package's Fast DDS profile (participant
announcements every 0.5 s) unless the user chose a profile or another RMW, and Fast DDS accepts
the file."""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from mr_halfcar_ros.config import config_path
from mr_halfcar_ros.nodes import graph as run_graph
from mr_halfcar_ros.nodes import process
from mr_halfcar_ros.offline.cli import UsageError

ROOT = Path(__file__).resolve().parents[1]


PROFILE = str(config_path("fastdds_discovery.xml"))      # (MR_HALFCAR_CONFIG_DIR honoured)


def test_isolation_defaults_and_user_values_kept():
    env = {}
    process.isolation_defaults(env)
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                   "FASTRTPS_DEFAULT_PROFILES_FILE": PROFILE}
    env = {}
    process.isolation_defaults(env, private_domain=True)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 82 <= int(env["ROS_DOMAIN_ID"]) <= 101
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "7",
           "FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}
    process.isolation_defaults(env, private_domain=True)
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "7",
                   "FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}


def test_discovery_profile_only_where_the_user_chose_none(monkeypatch, tmp_path):
    for rmw in ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp"):
        env = {"RMW_IMPLEMENTATION": rmw} if rmw else {}
        assert process.discovery_profile_default(env) == PROFILE
        assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == PROFILE
        assert process.discovery_profile_default(env) is None      # named already: kept
        assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == PROFILE
    # an empty variable names nothing: Fast DDS would only log realpath("") failing
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": ""}
    assert process.discovery_profile_default(env) == PROFILE
    # the user's choices: another RMW, a profile file named in either variable
    for env in ({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"},
                {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"},
                {"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"}):
        before = dict(env)
        assert process.discovery_profile_default(env) is None
        assert env == before
    # a config directory without the file (an older copy): nothing named, no error at start
    (tmp_path / "model.yaml").write_text("")
    monkeypatch.setenv("MR_HALFCAR_CONFIG_DIR", str(tmp_path))
    env = {}
    assert process.discovery_profile_default(env) is None
    assert env == {}


def test_discovery_profile_is_a_default_participant_profile_of_half_a_second():
    root = ET.parse(PROFILE).getroot()
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    parts = root.findall("d:profiles/d:participant", ns)
    assert len(parts) == 1 and parts[0].get("is_default_profile") == "true"
    period = parts[0].find("d:rtps/d:builtin/d:discovery_config/d:leaseAnnouncement", ns)
    assert (int(period.find("d:sec", ns).text), int(period.find("d:nanosec", ns).text)) == (
        0, 500_000_000)
    assert parts[0].find("d:rtps/d:builtin/d:discovery_config/d:leaseDuration", ns) is None


def _fast_dds_output(profile: str, tmp_path) -> str:
    """stderr + stdout of a process that makes a participant and a node with `profile`."""
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=profile, ROS_LOG_DIR=str(tmp_path),
               RMW_IMPLEMENTATION="rmw_fastrtps_cpp")
    code = ("import rclpy; rclpy.init(); n = rclpy.create_node('profile_probe'); "
            "print('node up'); n.destroy_node(); rclpy.shutdown()")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout + r.stderr


def test_fast_dds_accepts_the_profile_and_would_say_if_not(tmp_path):
    out = _fast_dds_output(PROFILE, tmp_path)
    assert "node up" in out and "XMLPARSER" not in out, out
    # the same file with one element misspelt: Fast DDS says so (and falls back to its defaults)
    bad = tmp_path / "bad.xml"
    bad.write_text(Path(PROFILE).read_text().replace("leaseAnnouncement>", "leaseAnnouncemen>"))
    out = _fast_dds_output(str(bad), tmp_path)
    assert "node up" in out and "XMLPARSER" in out and "leaseAnnouncemen" in out, out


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
