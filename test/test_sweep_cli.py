"""mr-halfcar-sweep end to end (in-process, tiny sweep) and the pure results/evaluation helpers."""
import csv
import math

import numpy as np
import pytest

from mr_halfcar_ros.offline import results
from mr_halfcar_ros.offline.evaluation import quality_index
from mr_halfcar_ros.offline.results import (
    J_COLUMNS,
    REFERENCE_LABEL,
    T_COLUMNS,
    IndexRow,
    TransmissibilityRow,
    compute_indices,
    controller_label,
    format_index_table,
    read_indices_csv,
    read_transmissibility_csv,
    write_indices_csv,
    write_transmissibility_csv,
)
from mr_halfcar_ros.offline.sweep import main, parse_freqs

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY = ["--freqs", "1.5:2.5:0.5", "--dwell", "1", "--eval-window", "0.5", "--quiet"]


def _csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "out"
    rc = main(["--out", str(out), "--controllers", "skyhook,mixed_fxlms", *TINY])
    return rc, out


def test_sweep_writes_all_files(tiny_sweep):
    rc, out = tiny_sweep
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"transmissibility.csv", "indices.csv", "transmissibility_in.png",
                     "transmissibility_anti.png", "indices.png"}    # no temp files left over


def test_transmissibility_csv_columns_and_values(tiny_sweep):
    _, out = tiny_sweep
    header, rows = _csv(out / "transmissibility.csv")
    assert header == list(T_COLUMNS) == ["controller", "phase", "frequency_hz",
                                         "T_vs", "T_ws", "T_as", "T_es"]
    # passive 0 A reference added automatically: 3 controllers x 2 phases x 3 freqs
    assert len(rows) == 18
    assert {r[0] for r in rows} == {REFERENCE_LABEL, "skyhook", "mixed_fxlms"}
    assert {r[1] for r in rows} == {"in", "anti"}
    assert sorted({float(r[2]) for r in rows}) == [1.5, 2.0, 2.5]
    T = np.array([[float(x) for x in r[3:]] for r in rows])
    assert np.all(np.isfinite(T)) and np.all(T > 0)


def test_indices_csv_reference_is_exactly_one(tiny_sweep):
    _, out = tiny_sweep
    header, rows = _csv(out / "indices.csv")
    assert header == list(J_COLUMNS) == ["controller", "phase", "J_vs", "J_ws", "J_as", "J_es"]
    assert len(rows) == 6
    ref = [r for r in rows if r[0] == REFERENCE_LABEL]
    assert sorted(r[1] for r in ref) == ["anti", "in"]
    for r in ref:
        assert [float(x) for x in r[2:]] == [1.0, 1.0, 1.0, 1.0]
    J = np.array([[float(x) for x in r[2:]] for r in rows])
    assert np.all(np.isfinite(J)) and np.all(J > 0)


def test_pngs_are_valid(tiny_sweep):
    _, out = tiny_sweep
    for name in ("transmissibility_in.png", "transmissibility_anti.png", "indices.png"):
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC
        assert len(data) > 20_000


def test_prints_j_table_and_throughput(tmp_path, capsys):
    rc = main(["--out", str(tmp_path / "o"), "--controllers", "passive", "--phases", "in",
               "--freqs", "2:2:1", "--dwell", "0.2", "--eval-window", "0.1", "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "| controller" in text and "J_vs" in text and REFERENCE_LABEL in text
    assert "scenario-s per wall-s" in text
    # passive at 0 A *is* the reference: run once, not twice
    _, rows = _csv(tmp_path / "o" / "transmissibility.csv")
    assert [r[0] for r in rows] == [REFERENCE_LABEL]


def test_parse_freqs_default_grid():
    f = parse_freqs("1.0:10.0:0.1")
    assert len(f) == 91 and f[0] == 1.0 and f[-1] == 10.0
    assert f[1] == 1.1 and f[37] == 4.7
    assert parse_freqs("1.5:2.5:0.5") == [1.5, 2.0, 2.5]
    assert parse_freqs("3:3:1") == [3.0]


@pytest.mark.parametrize("args, msg", [
    (["--freqs", "1:10"], "START:STOP:STEP"),
    (["--freqs", "a:b:c"], "number"),
    (["--freqs", "5:1:0.1"], "STOP"),
    (["--freqs", "1:10:0"], "STEP"),
    (["--freqs", "11:12:0.5"], "1-10 Hz"),
    (["--controllers", "skyhook,bogus"], "bogus"),
    (["--phases", "sideways"], "sideways"),
    (["--dwell", "-1"], "dwell"),
    (["--dwell", "1", "--eval-window", "2"], "eval-window"),
    (["--set", "g_f"], "KEY=VALUE"),
    (["--set", "no_such_gain=1"], "no_such_gain"),
    (["--set", "g_f=-5"], "g_f"),
    (["--set", "g_f=fast"], "g_f"),
    (["--params-file", "/nonexistent/controller.yaml"], "not found"),
    (["--model-params", "/nonexistent/model.yaml"], "not found"),
])
def test_bad_input_exit_2_and_writes_nothing(tmp_path, capsys, args, msg):
    out = tmp_path / "out"
    rc = main(["--out", str(out), "--quiet", *args])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    assert msg in err
    assert not out.exists()


def test_bad_params_file_exit_2(tmp_path, capsys):
    bad = tmp_path / "c.yaml"
    bad.write_text("g_r: [1, 2\n")
    assert main(["--out", str(tmp_path / "out"), "--params-file", str(bad)]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    bad.write_text("s_F: 0\n")                 # out of range
    assert main(["--out", str(tmp_path / "out"), "--params-file", str(bad)]) == 2
    assert "s_F" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_missing_out_is_usage_error(capsys):
    assert main([]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_help_returns_0(capsys):
    assert main(["--help"]) == 0
    assert "--freqs" in capsys.readouterr().out


# --- results.py ------------------------------------------------------------------------------

def _table():
    rng = np.random.default_rng(1)
    rows = []
    for ctrl in (REFERENCE_LABEL, "skyhook", "passive_0.5A"):
        for phase in ("in", "anti"):
            for f in (1.0, 1.1, 2.0, 10.0):
                rows.append(TransmissibilityRow(ctrl, phase, f, *rng.uniform(0.01, 3.0, 4)))
    return rows


def test_transmissibility_csv_round_trip(tmp_path):
    table = _table()
    path = write_transmissibility_csv(tmp_path / "t.csv", table)
    assert read_transmissibility_csv(path) == table          # bit-exact floats
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]


def test_indices_csv_round_trip_and_format(tmp_path):
    rows = compute_indices(_table())
    assert len(rows) == 6
    path = write_indices_csv(tmp_path / "j.csv", rows)
    assert read_indices_csv(path) == rows
    text = format_index_table(rows)
    lines = text.splitlines()
    assert len(lines) == 2 + len(rows)
    assert len({len(line) for line in lines}) == 1           # fixed width
    assert lines[0].startswith("| controller") and set(lines[1]) <= set("|-:")


def test_compute_indices_reference_and_ratio():
    table = [TransmissibilityRow(c, "in", f, k, 2 * k, 3 * k, 4 * k)
             for c, k in ((REFERENCE_LABEL, 2.0), ("skyhook", 1.0)) for f in (1.0, 5.5, 10.0)]
    rows = {r.controller: r for r in compute_indices(table)}
    assert rows[REFERENCE_LABEL] == IndexRow(REFERENCE_LABEL, "in", 1.0, 1.0, 1.0, 1.0)
    for name in ("J_vs", "J_ws", "J_as", "J_es"):
        assert rows["skyhook"].J(name) == pytest.approx(0.5, rel=1e-12)


def test_compute_indices_needs_reference():
    table = [TransmissibilityRow("skyhook", "in", 2.0, 1, 1, 1, 1)]
    with pytest.raises(ValueError, match="reference"):
        compute_indices(table)


def test_read_rejects_wrong_columns(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("controller,phase,f,T_vs\nskyhook,in,1,1\n")
    with pytest.raises(ValueError, match="columns"):
        read_transmissibility_csv(p)


def test_controller_label():
    assert controller_label("passive", 0.0) == REFERENCE_LABEL == "passive_0A"
    assert controller_label("passive", 0.5) == "passive_0.5A"
    assert controller_label("skyhook", 0.7) == "skyhook"


# --- evaluation.quality_index -----------------------------------------------------------------

def test_quality_index_constant_curves_is_ratio():
    f = np.linspace(1.0, 10.0, 91)
    assert quality_index(f, np.full_like(f, 0.6), np.full_like(f, 1.5)) == pytest.approx(0.4)


def test_quality_index_interpolates_non_uniform_points():
    # T linear in f, T0 = 1, sampled at non-uniform points: interpolation is exact for a line,
    # so J = mean of T on the 0.1 Hz grid 1..10 = T(5.5) = 5.5
    f = np.array([1.0, 1.3, 2.0, 4.25, 7.0, 10.0])
    J = quality_index(f, f.copy(), np.ones_like(f))
    assert J == pytest.approx(5.5, rel=1e-12)
    # piecewise: a peak sampled only at its ends and middle, compare with closed form
    f = np.array([1.0, 5.0, 10.0])
    T = np.array([0.0, 4.0, 0.0])
    grid = np.round(np.arange(1.0, 10.0 + 1e-9, 0.1), 10)
    expect = np.where(grid <= 5.0, grid - 1.0, 4.0 * (10.0 - grid) / 5.0).sum() / grid.size
    assert quality_index(f, T, np.ones(3)) == pytest.approx(expect, rel=1e-12)
    assert math.isclose(quality_index(f[::-1], T[::-1], np.ones(3)), expect, rel_tol=1e-12)


def test_results_has_no_rclpy_or_batch_dependency():
    import ast
    import inspect
    tree = ast.parse(inspect.getsource(results))
    mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | \
           {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not any(m and ("rclpy" in m or "batch" in m) for m in mods)


def test_out_dir_problem_refuses_a_file_and_accepts_a_new_nested_path(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert "exists and is not a directory" in results.out_dir_problem(f)
    assert results.out_dir_problem(tmp_path / "new" / "deeper") is None
    assert results.out_dir_problem(tmp_path) is None
    assert main(["--out", str(f), "--quiet"]) == 2         # the sweep CLI uses it up front
    assert "exists and is not a directory" in capsys.readouterr().err
    assert f.read_text() == "x"
