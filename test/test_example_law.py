"""The example package examples/mr_halfcar_example_law (issue 11, part 3): a law outside this
package, registered by entry point, driven through the batch engine and through the controller
node in a lockstep graph with its parameter changed at run time (same numbers, 1e-9).

The package is exposed to this interpreter without touching the venv: its source directory and
a dist-info carrying its entry points (read from its pyproject.toml) go on sys.path, which is
what an install does for importlib.metadata; so the test works from a fresh clone and any number
of times in a row."""
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from test_graph_lockstep import _assert_same, _batch_T, _run

from mr_halfcar_ros.control import registry
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.params import load_controller_params, load_model_params

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mr_halfcar_example_law"


@pytest.fixture(scope="module")
def example_installed(tmp_path_factory):
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    site = tmp_path_factory.mktemp("site")
    dist = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\n"
                                   f"Version: {project['version']}\n")
    eps = project["entry-points"]
    (dist / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in items.items())
        for group, items in eps.items()))
    sys.path[:0] = [str(EXAMPLE), str(site)]
    try:
        yield eps[registry.ENTRY_POINT_GROUP]
    finally:
        for p in (str(EXAMPLE), str(site)):
            sys.path.remove(p)
        for m in [m for m in sys.modules if m.startswith("mr_halfcar_example_law")]:
            del sys.modules[m]
        registry._loaded.clear()


def test_the_entry_point_resolves(example_installed):
    assert "deadband_skyhook" in example_installed
    cls, prefix, _ = registry.resolve("deadband_skyhook")
    assert cls.__module__ == "mr_halfcar_example_law.law" and prefix == "deadband_skyhook"
    assert "deadband_skyhook" in registry.known_names()


def test_batch_band_zero_is_quarter_skyhook(example_installed):
    """b = 0 in the example's equation is eq. 8 with g_f = g_r = g: identical numbers."""
    cp = load_controller_params()
    mp = load_model_params()
    law = cp.replace(algorithm="deadband_skyhook",
                     **{"deadband_skyhook.gain": 1600.0, "deadband_skyhook.band": 0.0})
    sky = cp.replace(algorithm="skyhook", g_f=1600.0, g_r=1600.0)
    wide = law.replace(**{"deadband_skyhook.band": 0.05})
    sc = [Scenario(c, "in", f) for c in (law, sky, wide) for f in (1.5, 4.0)]
    T = run_batch(sc, mp, dwell=0.6, eval_window=0.3).T["T_vs"]
    assert np.array_equal(T[:2], T[2:4])
    assert np.all(np.abs(T[4:] - T[:2]) > 1e-6)             # the band changes the result


def test_lockstep_graph_with_the_parameter_changed_at_run_time_equals_batch(
        example_installed, tmp_path):
    wide = tmp_path / "dbs_wide.yaml"
    wide.write_text("algorithm: deadband_skyhook\n"
                    "deadband_skyhook:\n  band: 0.05\n  gain: 1200.0\n")
    out = _run("--controllers", f"deadband_skyhook,{wide}", "--phases", "in",
               "--freqs", "2.0:4.0:2.0", "--dwell", "0.6", "--eval-window", "0.3")
    assert [s["controller"] for s in out["segments"]] == ["deadband_skyhook"] * 2 + [
        "dbs_wide"] * 2
    assert out["summary"]["command_timeouts"] == 0
    _assert_same(out, _batch_T(out, 0.6, 0.3))
    T = [s["T_vs"] for s in out["segments"]]
    assert abs(T[0] - T[2]) > 1e-6 and abs(T[1] - T[3]) > 1e-6


def test_sweep_runs_it_by_name_with_set_and_refuses_bad_input(example_installed, tmp_path,
                                                              capsys):
    from mr_halfcar_ros.offline import sweep
    from mr_halfcar_ros.offline.results import read_transmissibility_csv
    common = ["--quiet", "--phases", "in", "--freqs", "2.0:3.0:1.0", "--dwell", "0.3",
              "--eval-window", "0.2"]
    assert sweep.main(["--out", str(tmp_path / "s"), "--controllers",
                       "passive_0A,skyhook,deadband_skyhook", "--set", "g_r=1800",
                       "--set", "deadband_skyhook.gain=1800", "--set",
                       "deadband_skyhook.band=0.0", *common]) == 0
    rows = read_transmissibility_csv(tmp_path / "s" / "transmissibility.csv")
    by = {}
    for r in rows:
        by.setdefault(r.controller, []).append((r.T_vs, r.T_ws, r.T_as, r.T_es))
    assert set(by) == {"passive_0A", "skyhook", "deadband_skyhook"}
    assert by["deadband_skyhook"] == by["skyhook"]          # b = 0: eq. 8, bit for bit
    capsys.readouterr()
    for bad, reason in ([["--controllers", "nope"], "unknown controller"],
                        [["--controllers", "deadband_skyhook", "--set",
                          "deadband_skyhook.band=-1"], "deadband_skyhook.band = -1"]):
        assert sweep.main(["--out", str(tmp_path / "bad"), *bad, *common]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and reason in err[0], err
