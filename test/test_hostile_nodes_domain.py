"""Two graphs on one ROS domain (issue 16, item 8): a run whose topics another graph publishes
on is refused (one line, exit 1, no results written); the automatic domain ids of concurrent
runs on one machine differ."""
import subprocess
import sys

import rclpy
from helpers import env
from rclpy.node import Node

from mr_halfcar_ros.contract import load_contract
from mr_halfcar_ros.nodes import codec, domain, endpoints
from mr_halfcar_ros.nodes import graph as run_graph

CON = load_contract()


def test_a_second_graph_on_the_domain_is_detected_and_the_run_refused(tmp_path, capfd):
    """A second graph's plant on the same domain (here: its sensor and truth publishers, as
    mr-halfcar-run's plant creates them) publishes this run's topics: detected by graph
    introspection, the run exits 1 with one line and writes no result."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    other = Node("plant", context=ctx)         # the other graph's node has our node's name
    try:
        pubs = [endpoints.publisher(other, k) for k in ("truth", "current_cmd")]
        pubs[1].publish(codec.codec("current_cmd").encode(0, [1.0, 1.0]))
        out = tmp_path / "out"
        rc = run_graph.main(["--quiet", "--controllers", "skyhook", "--phases", "in",
                             "--freqs", "2.0:2.0:1.0", "--dwell", "1.0", "--eval-window", "0.5",
                             "--out", str(out)])
    finally:
        other.destroy_node()
        rclpy.shutdown(context=ctx)
    # (rcl warns in this one test process that two nodes are named 'plant': its log lines)
    err = [ln for ln in capfd.readouterr().err.strip().splitlines() if not ln.startswith("[")]
    assert rc == 1
    assert len(err) == 1 and "another graph on ROS domain" in err[0], err
    assert CON["truth"].name in err[0] and CON["current_cmd"].name in err[0]
    assert not out.exists()


def test_concurrent_runs_get_different_automatic_domain_ids(tmp_path):
    """Three processes claim an id from the same start (the worst case of a PID-derived id)
    while holding theirs: three different ids."""
    code = ("import sys, time; from mr_halfcar_ros.nodes.domain import claim_domain; "
            f"print(claim_domain(lock_dir={str(tmp_path)!r}, start=0), flush=True); "
            "sys.stdin.read()")
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env(), text=True,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE) for _ in range(3)]
    try:
        ids = [int(p.stdout.readline()) for p in procs]
    finally:
        for p in procs:
            p.communicate("", timeout=30)
    assert len(set(ids)) == 3 and all(i in domain.PRIVATE_DOMAINS for i in ids), ids
    # released at exit: the first id is free again
    assert domain.claim_domain(lock_dir=str(tmp_path), start=0) == domain.PRIVATE_DOMAINS[0]
