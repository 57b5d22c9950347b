"""Foreign code in the controller node (issue 11, part 4): a law that raises does not kill the
node (fail-safe current, ERROR on /diagnostics, recovery), slow law calls are reported, and a
law or law parameter that cannot be used is refused at start (exit 2, one line) and at run time
(the old value stays)."""
import subprocess

import foreign_laws
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from helpers import console, env, spin_until
from test_nodes_controller import _get, _graph, _set

from mr_halfcar_ros.nodes.plant_node import make_program


def _diagnostics(node):
    seen = []
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: seen.extend(s for s in m.status
                                                   if "controller" in s.name), 100)
    return seen


def test_a_raising_law_gets_the_failsafe_current_and_recovers(ros_context, graph):
    plant, controller, client, cmds, ex = _graph(ros_context, graph,
                                                 algorithm="foreign_laws:Flaky")
    diags = _diagnostics(plant)
    failsafe = controller.cp.failsafe_current
    plant.begin(make_program([2.0], "in", 3.0, 1.0, 0.3))
    spin_until(ex, lambda: len(cmds) >= 100)
    foreign_laws.FAIL["on"] = True
    try:
        spin_until(ex, lambda: controller.runtime.law_failures >= 50)
        spin_until(ex, lambda: any(d.level == b"\x02" and "raised" in d.message for d in diags))
    finally:
        foreign_laws.FAIL["on"] = False
    n_failed = controller.runtime.law_failures
    spin_until(ex, lambda: plant.done, timeout=60.0)
    assert plant.n_timeouts == 0                          # the node never stopped commanding
    failing = [c for _, c in cmds[100:100 + n_failed]]
    assert failing.count((failsafe, failsafe)) >= n_failed - 1
    assert not controller._law_failing and controller.runtime.law_error is None
    assert cmds[-1][1] != (failsafe, failsafe)            # the law is back in control
    text = [d for d in diags if "raised" in d.message][0]
    assert "simulated failure" in text.message
    assert any(d.level == b"\x00" for d in diags[diags.index(text):])   # OK again


def test_slow_law_calls_are_reported(ros_context, graph):
    plant, controller, client, cmds, ex = _graph(ros_context, graph,
                                                 algorithm="foreign_laws:Slow")
    diags = _diagnostics(plant)
    plant.begin(make_program([2.0], "in", 0.1, 0.05, 0.3))
    spin_until(ex, lambda: plant.done, timeout=60.0)
    assert controller.runtime.slow_calls == controller.n_cmds == 50
    assert controller.runtime.call_max_ns > 2_000_000
    controller.publish_diagnostics()

    def reported():
        vals = [{v.key: v.value for v in d.values} for d in diags]
        return any(v.get("slow_law_calls") == "50" for v in vals)
    spin_until(ex, reported)
    # lockstep (use_sim_time): wall time does not delay the plant, so no WARN; real time: WARN
    assert all(d.level != b"\x01" or "longer" not in d.message for d in diags)
    controller.use_sim = False
    controller.runtime.slow_calls += 1
    controller.publish_diagnostics()
    # at least WARN (the health thresholds may add an ERROR of their own: the test's wall-clock
    # rates mean nothing once it pretends to run in real time)
    spin_until(ex, lambda: any(d.level in (b"\x01", b"\x02") and "longer than the control "
                               "period" in d.message for d in diags))


def test_bad_laws_and_law_parameters_are_refused_at_run_time(ros_context, graph):
    plant, controller, client, cmds, ex = _graph(ros_context, graph, algorithm="hybrid")
    for change, reason in [({"algorithm": "foreign_laws:NotALaw"}, "is not a controller"),
                           ({"algorithm": "nowhere_xyz:Law"}, "ModuleNotFoundError"),
                           ({"hybrid.alpha": 1.5}, "hybrid.alpha out of range")]:   # descriptor
        r = _set(ex, client, **change)[0]
        assert not r.successful and reason in r.reason, r.reason
    assert _get(ex, client, "hybrid.alpha") == 0.95 and controller.cp.algorithm == "hybrid"
    assert _set(ex, client, **{"hybrid.alpha": 0.25})[0].successful
    assert controller.runtime.controller.p["alpha"] == 0.25
    desc = client.describe_parameters(["groundhook.g_f"])
    spin_until(ex, desc.done)
    d = desc.result().descriptors[0]
    assert d.floating_point_range[0].to_value == 1e5 and "groundhook" in d.description


@pytest.mark.parametrize("args, message", [
    (["-p", "algorithm:=nowhere_xyz:Law"], "cannot load 'nowhere_xyz:Law'"),
    (["-p", "algorithm:=lqr"], "algorithm = 'lqr': unknown controller"),
    (["-p", "algorithm:=groundhook", "-p", "groundhook.g_f:=-1.0"], "groundhook.g_f out of range"),
])
def test_a_law_that_does_not_load_is_one_line_and_exit_2(args, message):
    p = subprocess.run(console("mr-halfcar-controller", "mr_halfcar_ros.nodes.controller_node")
                       + ["--ros-args", *args], env=env(), capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and message in lines[0], p.stderr


def test_a_module_law_switched_to_at_run_time_gets_its_parameters_declared(ros_context, graph):
    plant, controller, client, cmds, ex = _graph(ros_context, graph, algorithm="skyhook")
    assert not controller.has_parameter("flaky.gain")          # not named at start
    assert _set(ex, client, algorithm="foreign_laws:Flaky")[0].successful
    assert controller.cp.algorithm == "foreign_laws:Flaky"
    assert _get(ex, client, "flaky.gain") == 1500.0             # its declared default
    desc = client.describe_parameters(["flaky.gain"])
    spin_until(ex, desc.done)
    d = desc.result().descriptors[0]
    assert d.floating_point_range[0].to_value == 1e4 and "flaky" in d.description
    r = _set(ex, client, **{"flaky.gain": 2e4})[0]               # validated like any law's
    assert not r.successful and "flaky.gain out of range" in r.reason, r.reason
    assert _set(ex, client, **{"flaky.gain": 800.0})[0].successful
    assert controller.runtime.controller.p["gain"] == 800.0
    assert controller.cp.law_values("flaky") == {"gain": 800.0}
