"""Hostile input to the offline commands (issue 16, items 5, 6 and 10): a NaN result is an error
naming the scenario (exit 3, nothing written); bad files and option values are one line and exit
2 before any work; result files honour the umask; output directories hold only this run's
files."""

import os

import pytest
from fixtures.synthetic_bag import SyntheticSegment, write_synthetic_run

from mr_halfcar_ros.offline import analyze
from mr_halfcar_ros.offline.sweep import main as sweep_main

TINY = ["--controllers", "passive", "--phases", "in", "--freqs", "1.0:2.0:1.0", "--quiet"]


def _run(main, argv, capsys):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.mark.parametrize("extra,named", [
    # one plant period of evaluation from rest: the road velocity is 0 there, T = 0/0
    (["--dwell", "0.001", "--eval-window", "0.001"], "passive_0A in 1 Hz: T_vs = nan"),
    # a sprung mass of 1e308 kg: finite, in range, and the body never moves: J = 0/0
    (["--dwell", "0.5", "--eval-window", "0.25", "--model-params", "MS"], "passive_0A in: J_"),
])
def test_sweep_with_a_nan_result_exits_3_naming_it_and_writes_nothing(tmp_path, capsys, extra,
                                                                       named):
    ms = tmp_path / "ms.yaml"
    ms.write_text("vehicle:\n  m_s: 1.0e+308\n")
    out = tmp_path / "out"
    rc, _, err = _run(sweep_main, ["--out", out, *TINY, *[ms if e == "MS" else e for e in extra]],
                      capsys)
    assert rc == 3, err
    assert len(err.strip().splitlines()) == 1 and "non-finite" in err and named in err, err
    assert "Warning" not in err
    assert not out.exists()


def test_analyze_with_a_nan_index_exits_3_naming_it_and_writes_nothing(tmp_path, capsys):
    """A reference run whose body never moves (T_vs = 0) makes J_vs = T / 0: not a number to
    publish."""
    segs = [SyntheticSegment(2.0), SyntheticSegment(4.0)]
    run = write_synthetic_run(tmp_path / "run", segs, dwell=1.0, eval_s=0.5)
    still = [SyntheticSegment(s.frequency_hz, gains={"v_s": 0.0}) for s in segs]
    ref = write_synthetic_run(tmp_path / "ref", still, dwell=1.0, eval_s=0.5,
                              controller={"algorithm": "passive", "passive_current": 0.0})
    out = tmp_path / "res"
    rc, _, err = _run(analyze.main, [run, "--reference", ref, "--out", out, "--quiet"], capsys)
    assert rc == 3, err
    assert "non-finite" in err and "skyhook in: J_vs = inf" in err, err
    assert not out.exists()


def _binary(tmp_path):
    f = tmp_path / "binary.yaml"
    f.write_bytes(bytes(range(256)) * 8)
    return f


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.mark.parametrize("option", ["--params-file", "--model-params"])
def test_sweep_binary_parameter_file_is_one_line(tmp_path, capsys, option):
    f = _binary(tmp_path)
    rc, _, err = _run(sweep_main, ["--out", tmp_path / "o", *TINY, option, f], capsys)
    assert rc == 2 and str(f) in _one_line(err) and "not valid YAML" in err, err
    assert not (tmp_path / "o").exists()


def _graph_main(argv, capsys):
    from mr_halfcar_ros.nodes import graph
    return _run(graph.main, argv, capsys)


RUN_TINY = ["--controllers", "passive", "--phases", "in", "--freqs", "2.0:2.0:1.0",
            "--dwell", "0.2", "--eval-window", "0.1", "--quiet"]


@pytest.mark.parametrize("option", ["--params-file", "--model-params", "--controllers"])
def test_run_binary_file_is_one_line_before_the_run(tmp_path, capsys, option):
    f = _binary(tmp_path)
    bag = tmp_path / "bag"
    args = [*RUN_TINY, "--bag", bag, option, f]     # (a later --controllers wins)
    rc, _, err = _graph_main(args, capsys)
    assert rc == 2 and str(f.name) in _one_line(err) and "not valid YAML" in err, err
    assert not bag.exists()                       # refused before anything started


@pytest.mark.parametrize("value", ["-1", "0", "nan", "1e9", "inf", "abc"])
@pytest.mark.parametrize("option", ["--command-timeout", "--dwell", "--eval-window"])
def test_run_out_of_range_times_are_usage_errors(tmp_path, capsys, option, value):
    bag = tmp_path / "bag"
    rc, _, err = _graph_main([*RUN_TINY, "--bag", bag, f"{option}={value}"], capsys)
    line = _one_line(err)
    assert rc == 2 and option in line and value in line, err
    assert not bag.exists()


def test_run_unwritable_outputs_are_refused_before_the_run(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    bag = tmp_path / "bag"
    for extra, what in ([["--out", a_file], "not a directory"],
                        [["--results-json", tmp_path], "is a directory"],
                        [["--results-json", a_file / "r.json"], "not a directory"]):
        rc, _, err = _graph_main([*RUN_TINY, "--bag", bag, *extra], capsys)
        assert rc == 2 and what in _one_line(err), err
        assert not bag.exists()                   # the run never started


def test_run_params_file_errors_name_the_users_file(tmp_path, capsys):
    """A bad value in the user's --params-file is reported against that file, not against the
    shipped msg_configs/params_<name>.yaml it is applied on top of."""
    f = tmp_path / "mine.yaml"
    f.write_text("g_f: lots\n")
    rc, _, err = _graph_main([*RUN_TINY, "--controllers", "skyhook", "--params-file", f], capsys)
    line = _one_line(err)
    assert rc == 2 and str(f) in line and "g_f" in line and "params_skyhook" not in line, err


def test_yaml_1_2_numbers_are_numbers(tmp_path, capsys):
    """PyYAML (YAML 1.1) reads 1e9 as a string; parameters are read as YAML 1.2 numbers."""
    from mr_halfcar_ros.params import load_controller_params, load_yaml
    assert load_yaml("[1e9, 1E-3, -2.5e+3, 12, 1.5, '1e9', 1e]") == [
        1e9, 1e-3, -2500.0, 12, 1.5, "1e9", "1e"]
    f = tmp_path / "p.yaml"
    f.write_text("g_f: 2e3\n")
    assert load_controller_params(f).g_f == 2000.0
    rc, _, err = _run(sweep_main, ["--out", tmp_path / "o", *TINY, "--set", "g_f=1e9"], capsys)
    assert rc == 2 and "g_f" in _one_line(err) and "must be a number" not in err, err
    rc, _, err = _run(sweep_main, ["--out", tmp_path / "o", *TINY, "--dwell", "0.2",
                                   "--eval-window", "0.1", "--set", "g_f=1e3"], capsys)
    assert rc == 0, err


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_result_files_honour_the_umask_and_stale_results_go(tmp_path, capsys, mask):
    out = tmp_path / "out"
    old = os.umask(mask)
    try:
        rc, _, err = _run(sweep_main, ["--out", out, "--controllers", "passive", "--phases",
                                       "in,anti", "--freqs", "2.0:2.0:1.0", "--dwell", "0.2",
                                       "--eval-window", "0.1", "--quiet"], capsys)
        assert rc == 0, err
        assert (out / "transmissibility_anti.png").exists()
        (out / "notes.txt").write_text("the user's")
        rc, _, err = _run(sweep_main, ["--out", out, "--controllers", "passive", "--phases",
                                       "in", "--freqs", "2.0:2.0:1.0", "--dwell", "0.2",
                                       "--eval-window", "0.1", "--quiet"], capsys)
        assert rc == 0, err
    finally:
        os.umask(old)
    names = sorted(p.name for p in out.iterdir())
    assert names == ["indices.csv", "indices.png", "notes.txt", "transmissibility.csv",
                     "transmissibility_in.png"], names     # the old anti plot is gone
    for p in out.iterdir():
        if p.name != "notes.txt":
            assert p.stat().st_mode & 0o777 == 0o666 & ~mask, (p, oct(p.stat().st_mode))
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]     # no temporary left


def test_sweep_ctrl_c_is_one_line_exit_130_and_nothing_written(tmp_path):
    import sys

    from helpers import interrupt_once_it_says
    out = tmp_path / "res"
    status, text = interrupt_once_it_says(          # the announcement: the sweep has started
        [sys.executable, "-m", "mr_halfcar_ros.offline.sweep", "--out", str(out),
         "--controllers", "passive", "--dwell", "8"], b"scenarios")
    assert status == 130, text
    assert text.rstrip().endswith("mr-halfcar-sweep: interrupted"), text
    assert "Traceback" not in text
    assert list(tmp_path.iterdir()) == []
