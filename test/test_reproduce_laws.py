"""The comparison laws in the reproduction report (offline/reproduce/laws.py): `--laws-only`
evaluates them on the report's plan and replaces their section alone; its numbers agree with the
sweep's path (run_batch + compute_indices) for the same configuration; bad use is refused."""
import re

import pytest

from mr_halfcar_ros.control import registry
from mr_halfcar_ros.offline import reproduce as rp
from mr_halfcar_ros.offline.batch import PHASES, run_batch, sweep_scenarios
from mr_halfcar_ros.offline.cli import parse_freqs
from mr_halfcar_ros.offline.reproduce import laws
from mr_halfcar_ros.offline.reproduce.plans import quick_plan
from mr_halfcar_ros.offline.results import REFERENCE_LABEL, compute_indices
from mr_halfcar_ros.offline.sweep import table_from_batch
from mr_halfcar_ros.params import load_controller_params, load_model_params

STUB = "# report\n\n## Indices\n\nkept\n\n## What the FxLMS part contributes\n\nkept too\n"


def test_splice_replaces_inserts_or_appends():
    sec = f"{laws.HEADING}\n\nnew\n"
    once = laws.splice(STUB, sec)
    assert once.index(laws.HEADING) < once.index(laws.BEFORE) and once.count("kept") == 2
    twice = laws.splice(once.replace("new", "old"), sec)
    assert twice == once                                    # replaced, not duplicated
    assert laws.splice("# r\n", sec).endswith(sec)


def _sweep_j(cp, plan, mp):
    """J_vs (in) and J_ws (anti) of `cp` by the sweep's path."""
    ref = cp.replace(algorithm="passive", passive_current=0.0, ideal_sensing=True)
    sc = sweep_scenarios([ref, cp], PHASES, plan.freqs)
    res = run_batch(sc, mp, dwell=plan.dwell, eval_window=plan.eval_window)
    labels = [REFERENCE_LABEL] * (len(sc) // 2) + ["x"] * (len(sc) // 2)
    rows = {(r.controller, r.phase): r
            for r in compute_indices(table_from_batch(labels, res), reference=REFERENCE_LABEL)}
    return rows[("x", "in")].J_vs, rows[("x", "anti")].J_ws


def test_laws_only_writes_the_section_with_the_sweeps_numbers(tmp_path, capsys):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "report.md").write_text(STUB)
    assert rp.main(["--out", str(out), "--quick", "--quiet", "--laws-only"]) == 0
    text = (out / "report.md").read_text()
    assert text.count("kept") == 2 and text.index(laws.HEADING) < text.index(laws.BEFORE)
    assert "mr-halfcar-reproduce --out" in text and "--laws-only" in text
    for law in registry.COMPARISON:
        assert text.count(f"| {law} |") == 2, law           # both sensing modes
    assert "| hybrid | alpha = 0.95" in text                # its declared parameters
    # the yardstick row of the estimator table against the sweep's own computation
    mp, base = load_model_params(), load_controller_params()
    plan = quick_plan(parse_freqs("1.0:10.0:1.5"), 1.0, 0.5)
    est = text[text.index("### sensor-based estimator"):]
    row = re.search(rf"\| {laws.YARDSTICK} \| [^|]+ \| ([0-9.]+) \| ([0-9.]+) \|", est)
    j_vs, j_ws = _sweep_j(base.replace(algorithm="skyhook", g_f=1800.0, g_r=1400.0,
                                       ideal_sensing=False), plan, mp)
    assert float(row.group(1)) == pytest.approx(j_vs, abs=5e-5)
    assert float(row.group(2)) == pytest.approx(j_ws, abs=5e-5)


def test_laws_only_needs_a_report(tmp_path, capsys):
    assert rp.main(["--out", str(tmp_path / "none"), "--quick", "--quiet", "--laws-only"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--laws-only" in err[0] and "does not exist" in err[0]
