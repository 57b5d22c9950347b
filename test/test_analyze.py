"""mr-halfcar-analyze on real bags (synthetic runs in the contract's layout, written with rosbags):
closed-form transmissibilities, segment splitting, J against references, the sweep's file
format, faults reported, and every bad input rejected with one line and nothing written."""
import shutil

import numpy as np
import pytest
from fixtures.synthetic_bag import SyntheticSegment, write_synthetic_run

from mr_halfcar_ros.offline import analyze
from mr_halfcar_ros.offline.evaluation import quality_index
from mr_halfcar_ros.offline.results import (
    J_COLUMNS,
    T_COLUMNS,
    read_indices_csv,
    read_transmissibility_csv,
)

DWELL, EVAL = 1.0, 0.5
POINTS = [(2.0, False), (4.8, True), (7.0, False), (7.0, True)]
# powers of two: scaling by them is exact, so T = gain exactly
GAINS = [{"v_s": 0.5, "w_s": 0.25, "a_s": 0.75, "eps_s": 0.125},
         {"v_s": 0.25, "w_s": 2.0, "a_s": 0.5, "eps_s": 4.0},
         {"v_s": 0.125, "w_s": 0.5, "a_s": 0.25, "eps_s": 1.0},
         {"v_s": 0.0625, "w_s": 1.0, "a_s": 0.125, "eps_s": 2.0}]
ONES = {"v_s": 1.0, "w_s": 1.0, "a_s": 1.0, "eps_s": 1.0}
T_OF = {"T_vs": "v_s", "T_ws": "w_s", "T_as": "a_s", "T_es": "eps_s"}


@pytest.fixture(autouse=True)
def quick_plots(request, monkeypatch):
    """Matplotlib costs ~1 s per analysis; tests about numbers get placeholder PNGs (same names).
    Tests that ask for the `real_plots` fixture draw the real figures."""
    if "real_plots" in request.fixturenames:
        return
    from mr_halfcar_ros.offline import plots

    def fake_T(table, out_dir, f_range=(1.0, 10.0)):
        paths = [out_dir / f"transmissibility_{p}.png" for p in plots.phases_of(table)]
        for p in paths:
            p.write_bytes(b"png")
        return paths

    def fake_J(rows, out_dir, reference=None):
        (out_dir / "indices.png").write_bytes(b"png")
        return out_dir / "indices.png"
    monkeypatch.setattr(plots, "plot_transmissibilities", fake_T)
    monkeypatch.setattr(plots, "plot_indices", fake_J)


def _segments(gains):
    return [SyntheticSegment(f, a, g) for (f, a), g in zip(POINTS, gains)]


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("analyze_bags")
    run = write_synthetic_run(d / "skyhook_run", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              gap_s=0.25, controller={"algorithm": "skyhook", "g_f": 1500.0})
    ref = write_synthetic_run(d / "passive_run", _segments([ONES] * 4), dwell=DWELL, eval_s=EVAL,
                              controller={"algorithm": "passive", "passive_current": 0.0})
    return {"run": run, "ref": ref, "dir": d}


def _main(argv, capsys):
    rc = analyze.main([str(a) for a in argv] + ["--quiet"])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _table(out):
    return {(r.controller, r.phase, r.frequency_hz): r
            for r in read_transmissibility_csv(out / "transmissibility.csv")}


def test_closed_form_transmissibility_and_segments(bags, tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = _main([bags["run"], "--out", out, "--reference", bags["ref"]], capsys)
    assert rc == 0, err
    t = _table(out)
    # segment k's window holds only segment k's samples: each point carries its own gains exactly
    for (f, anti), g in zip(POINTS, GAINS):
        row = t[("skyhook", "anti" if anti else "in", f)]
        for name, sig in T_OF.items():
            if sig == "a_s" and g[sig] not in (0.5, 0.25, 0.125):
                assert row.T(name) == pytest.approx(g[sig], rel=1e-14)
            else:
                assert row.T(name) == g[sig], (f, anti, name)
        ref = t[("passive_0A", "anti" if anti else "in", f)]
        assert [ref.T(n) for n in T_OF] == [1.0] * 4
    assert len(t) == 8
    summary = (out / "summary.md").read_text()
    assert "skyhook: g_f = 1500, g_r = 1400" in summary and "1000/1000" in summary


def test_indices_against_a_reference_bag(bags, tmp_path, capsys):
    out = tmp_path / "out"
    assert _main([bags["run"], "--out", out, "--reference", bags["ref"]], capsys)[0] == 0
    J = {(r.controller, r.phase): r for r in read_indices_csv(out / "indices.csv")}
    for phase, pts in (("in", [0, 2]), ("anti", [1, 3])):
        f = np.array([POINTS[k][0] for k in pts])
        for jn, sig in (("J_vs", "v_s"), ("J_ws", "w_s"), ("J_as", "a_s"), ("J_es", "eps_s")):
            T = np.array([GAINS[k][sig] for k in pts])
            assert J[("skyhook", phase)].J(jn) == pytest.approx(
                quality_index(f, T, np.ones(2)), rel=1e-12)
        assert [J[("passive_0A", phase)].J(n) for n in J_COLUMNS[2:]] == [1.0] * 4


def test_reference_against_itself_is_one(bags, tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = _main([bags["ref"], "--out", out, "--reference", bags["ref"]], capsys)
    assert rc == 0, err
    rows = read_indices_csv(out / "indices.csv")
    assert {r.controller for r in rows} == {"passive_0A"}
    assert all(r.J(n) == 1.0 for r in rows for n in J_COLUMNS[2:])
    # and with no --reference: the bag's own passive 0 A run is the reference
    out2 = tmp_path / "out2"
    rc, stdout, _ = _main([bags["ref"], "--out", out2], capsys)
    assert rc == 0 and "measured: the passive 0 A segments of" in stdout
    assert (out2 / "indices.csv").read_bytes() == (out / "indices.csv").read_bytes()


def test_own_passive_segments_are_the_reference(bags, tmp_path, capsys):
    """One bag, passive 0 A then skyhook (a parameter change at a segment start)."""
    segs = _segments([ONES, ONES, GAINS[0], GAINS[0]])
    segs[2] = SyntheticSegment(2.0, False, GAINS[0])
    segs[3] = SyntheticSegment(4.8, True, GAINS[0])
    bag = write_synthetic_run(tmp_path / "both", segs[:2] + segs[2:], dwell=DWELL, eval_s=EVAL,
                              controller={"algorithm": "passive", "passive_current": 0.0},
                              controller_changes={2: {"algorithm": "skyhook"}})
    out = tmp_path / "out"
    rc, stdout, err = _main([bag, "--out", out], capsys)
    assert rc == 0, err
    t = _table(out)
    assert set(t) == {("passive_0A", "in", 2.0), ("passive_0A", "anti", 4.8),
                      ("skyhook", "in", 2.0), ("skyhook", "anti", 4.8)}
    assert t[("skyhook", "in", 2.0)].T_vs == 0.5 and t[("passive_0A", "in", 2.0)].T_vs == 1.0
    assert "WARNING" not in stdout                 # a change at a segment start is no fault


def test_batch_reference_when_no_reference_is_given(bags, tmp_path, capsys):
    from mr_halfcar_ros.offline.batch import Scenario, run_batch
    from mr_halfcar_ros.params import load_controller_params, load_model_params
    out = tmp_path / "out"
    rc, stdout, err = _main([bags["run"], "--out", out], capsys)
    assert rc == 0, err
    assert "computed with the batch engine" in (out / "summary.md").read_text()
    cp = load_controller_params().replace(algorithm="passive", passive_current=0.0)
    res = run_batch([Scenario(cp, "anti" if a else "in", f) for f, a in POINTS],
                    load_model_params(), dwell=DWELL, eval_window=EVAL)
    t = _table(out)
    for j, (f, a) in enumerate(POINTS):
        row = t[("passive_0A", "anti" if a else "in", f)]
        assert [row.T(n) for n in T_OF] == [float(res.T[n][j]) for n in T_OF]


@pytest.fixture
def real_plots():
    return True


def test_csv_columns_are_the_sweeps(bags, tmp_path, capsys, real_plots):
    from mr_halfcar_ros.offline import sweep
    sw = tmp_path / "sweep"
    assert sweep.main(["--out", str(sw), "--controllers", "skyhook", "--phases", "in",
                       "--freqs", "2.0:2.0:1.0", "--dwell", "0.1", "--eval-window", "0.05",
                       "--quiet"]) == 0
    out = tmp_path / "out"
    assert _main([bags["run"], "--out", out, "--reference", bags["ref"]], capsys)[0] == 0
    capsys.readouterr()
    for name, cols in (("transmissibility.csv", T_COLUMNS), ("indices.csv", J_COLUMNS)):
        head_a = (out / name).read_text().splitlines()[0]
        head_s = (sw / name).read_text().splitlines()[0]
        assert head_a == head_s == ",".join(cols)
    assert {p.name for p in sw.iterdir()} <= {p.name for p in out.iterdir()}
    assert (out / "indices.png").read_bytes()[:4] == b"\x89PNG"


def test_slow_decoding_gives_the_same_files(bags, tmp_path, capsys):
    a, b = tmp_path / "fast", tmp_path / "slow"
    assert _main([bags["run"], "--out", a, "--reference", bags["ref"]], capsys)[0] == 0
    assert _main([bags["run"], "--out", b, "--reference", bags["ref"], "--slow"], capsys)[0] == 0
    for name in ("transmissibility.csv", "indices.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    assert "| slow |" in (b / "summary.md").read_text()


def test_faults_are_reported_per_segment(tmp_path, capsys):
    # segments k = 0..3 run 1 + k .. 2 + k s (t0 = 1 s); diagnostics times are from t0
    diags = [(0.05, [("plant", 0, "ok", {"clipped_commands": 0, "missed_periods": 0,
                                        "saturated_commands": 7})]),
             (1.5, [("plant", 0, "ok", {"clipped_commands": 0, "missed_periods": 4}),
                    ("controller", 0, "ok", {"fallback_active": "False"})]),
             (2.5, [("controller", 1, "fallback active", {"fallback_active": "True"})])]
    bag = write_synthetic_run(tmp_path / "faulty", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              diagnostics=diags,
                              current_cmd_fn=lambda k, j: [2.0 if (k == 3 and j == 10) else 0.5,
                                                           0.25])
    out = tmp_path / "out"
    rc, stdout, err = _main([bag, "--out", out], capsys)
    assert rc == 0, err
    assert "WARNING: faults seen" in stdout
    summary = (out / "summary.md").read_text()
    assert "missed_periods = 4 at the end of the recording (segments 0, 1)" in summary
    assert "level WARN: fallback active (segments 1, 2)" in summary
    assert "1 current commands outside [0, 1.33] A" in summary and "(segments 3)" in summary
    assert "saturated" not in summary and "clipped_commands" not in summary


def test_start_up_states_and_the_idle_tail_are_no_faults_of_a_segment(tmp_path, capsys):
    """As a lockstep launch records them (sim time): the controller's start-up states logged at
    the first sample's time (its clock reads 0 until the first /clock, and the program starts
    at 0), a counter it started with, and its idle fail-safe commands after the program."""
    end = 4 * DWELL
    diags = [(0.0, [("controller", 1, "inactive: commanding the fail-safe current 0.5 A",
                     {"failsafe_commands": 2, "lifecycle_state": "inactive"})]),
             (0.0, [("controller", 1, "no sensor data yet", {"failsafe_commands": 2})]),
             (1.5, [("controller", 0, "ok", {"failsafe_commands": 2, "idle_commands": 0})]),
             (end, [("controller", 0, "program ended: idle at the fail-safe current 0.5 A",
                     {"failsafe_commands": 2, "idle_commands": 25, "program_ended": "True"})]),
             (end, [("controller", 0, "program ended: idle at the fail-safe current 0.5 A",
                     {"failsafe_commands": 2, "idle_commands": 75, "program_ended": "True"})])]
    bag = write_synthetic_run(tmp_path / "launch", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              diagnostics=diags)
    out = tmp_path / "out"
    rc, stdout, err = _main([bag, "--out", out], capsys)
    assert rc == 0, err
    summary = (out / "summary.md").read_text()
    assert "WARNING: faults seen" not in stdout, summary
    assert "None during the evaluated segments." in summary
    # a real-time segment 28 ms late for its acknowledgement: the start-up states logged
    # between its announced start and its first sample
    bag = write_synthetic_run(tmp_path / "rt_late", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              gap_s=0.1, diagnostics=[(1e-3, diags[0][1]), (2e-3, diags[1][1])],
                              late_ns=lambda k, j: 28_000_000 if k == 0 else 0)
    assert _main([bag, "--out", tmp_path / "out_rt_late"], capsys)[0] == 0
    summary = (tmp_path / "out_rt_late" / "summary.md").read_text()
    assert "None during the evaluated segments." in summary, summary
    # the same statuses one sample into the program are faults of segment 0, as before
    late = [(t + (1e-3 if t == 0.0 else 0.0), st) for t, st in diags[:3]]
    bag = write_synthetic_run(tmp_path / "late", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              diagnostics=late)
    assert _main([bag, "--out", tmp_path / "out_late"], capsys)[0] == 0
    summary = (tmp_path / "out_late" / "summary.md").read_text()
    assert "level WARN: no sensor data yet (segments 0)" in summary
    assert "failsafe_commands = 2 at the end of the recording (segments 0)" in summary


def test_another_cars_diagnostics_in_the_bag_are_not_this_cars_faults(tmp_path, capsys):
    """/diagnostics is global, so a recorder records every car's statuses; found with two
    real-time cars, whose bags each listed the other car's missed_periods as their own."""
    diags = [(0.5, [("controller", 0, "ok", {"node": "/controller", "missed_periods": 2}),
                    ("controller", 2, "no sensor data", {"node": "/car2/controller",
                                                         "missed_periods": 15})]),
             (1.5, [("controller", 0, "ok", {"node": "/car2/controller",
                                             "sensor_timeouts": 3})])]
    bag = write_synthetic_run(tmp_path / "car", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              diagnostics=diags)
    out = tmp_path / "out"
    assert _main([bag, "--out", out], capsys)[0] == 0
    summary = (out / "summary.md").read_text()
    assert "missed_periods = 2 at the end of the recording (segments 0)" in summary
    # (not a bare "15": the summary names the bag's path, and pytest's temp dirs are numbered)
    assert "missed_periods = 15" not in summary and "no sensor data" not in summary
    assert "sensor_timeouts" not in summary


def test_a_late_start_and_slips_of_a_real_time_plant_keep_every_sample_of_the_segment(
        tmp_path, capsys):
    """As a real-time launch records them: segment 0 starts 28 ms after its announced stamp
    (the controller acknowledged it late), segment 1 slips 4 ms in its evaluation window (the
    plant fell behind): every sample is there, later than the grid, and the window is the last
    eval_s of them (it was "too short to evaluate: 3972 of the 4000 samples")."""
    late = {0: lambda j: 28_000_000, 1: lambda j: 4_000_000 if j >= 800 else 0,
            2: lambda j: 0, 3: lambda j: 0}
    bag = write_synthetic_run(tmp_path / "rt", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              gap_s=0.1, late_ns=lambda k, j: late[k](j))
    out = tmp_path / "out"
    rc, stdout, err = _main([bag, "--out", out], capsys)
    assert rc == 0, err
    summary = (out / "summary.md").read_text()
    # (the commands of the slipped window are all there: counted in its window, not the grid's)
    assert "None during the evaluated segments." in summary, summary
    assert "ground-truth samples missing" not in summary
    t = _table(out)
    assert sum(key[0] == "skyhook" for key in t) == 4 and "1000/1000" in summary
    for (f, anti), g in zip(POINTS, GAINS):          # each window its own segment's samples
        row = t[("skyhook", "anti" if anti else "in", f)]
        for name, sig in T_OF.items():
            assert row.T(name) == pytest.approx(g[sig], rel=1e-14), (f, anti, name)
    # a sample the recorder lost is still no sample: the late segment's window (on the grid
    # of its first sample) is incomplete without its last one, and complete without one before
    n = round(DWELL * 1000)
    bag = write_synthetic_run(tmp_path / "lost", _segments(GAINS), dwell=DWELL, eval_s=EVAL,
                              gap_s=0.1, late_ns=lambda k, j: late[k](j),
                              drop=lambda k, j: k == 0 and j == n - 1)
    rc, _, err = _main([bag, "--out", tmp_path / "out_lost"], capsys)
    assert rc == 2 and "segment 0" in err and "too short to evaluate" in err, err
    bag = write_synthetic_run(tmp_path / "lost_before", _segments(GAINS), dwell=DWELL,
                              eval_s=EVAL, gap_s=0.1, late_ns=lambda k, j: late[k](j),
                              drop=lambda k, j: k == 0 and j == 10)
    assert _main([bag, "--out", tmp_path / "out_before"], capsys)[0] == 0
    summary = (tmp_path / "out_before" / "summary.md").read_text()
    assert "1 of its 1000 ground-truth samples missing (before the evaluation window)" in summary
    row = _table(tmp_path / "out_before")[("skyhook", "in", 2.0)]
    assert row.T("T_vs") == GAINS[0]["v_s"]
    # lockstep (segments back to back): a segment's lost first samples are no late start, and
    # its window does not slide into the next segment's samples
    # (and a real-time segment on time that lost its first sample: its announced grid)
    for lost, gap in ((1, 0.0), (2, 0.0), (600, 0.0), (1, 0.1)):
        bag = write_synthetic_run(tmp_path / f"ls_{lost}_{gap}", _segments(GAINS), dwell=DWELL,
                                  eval_s=EVAL, gap_s=gap,
                                  drop=lambda k, j, lost=lost: k == 0 and j < lost)
        out = tmp_path / f"out_ls_{lost}_{gap}"
        rc, _, err = _main([bag, "--out", out], capsys)
        if lost > n - round(EVAL * 1000):               # into the window: refused
            assert rc == 2 and "segment 0" in err and "too short to evaluate" in err, err
            continue
        assert rc == 0, err
        row = _table(out)[("skyhook", "in", 2.0)]
        assert [row.T(t) for t in T_OF] == pytest.approx([GAINS[0][s] for s in T_OF.values()],
                                                         rel=1e-14)
        summary = (out / "summary.md").read_text()
        assert f"{lost} of its 1000 ground-truth samples missing" in summary


# --- bad input ------------------------------------------------------------------------------

def _cut(src, dst, fraction):
    shutil.copytree(src, dst)
    mcap = next(dst.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * fraction)])
    return dst


def _bad_cases(bags, d):
    (d / "notes.txt").write_text("not a bag\n")
    partial_ref = write_synthetic_run(d / "partial_ref", _segments([ONES] * 4)[:2], dwell=DWELL,
                                      eval_s=EVAL, controller={"algorithm": "passive"})
    other_window = write_synthetic_run(d / "other_window", _segments([ONES] * 4), dwell=DWELL,
                                       eval_s=0.25, controller={"algorithm": "passive"})
    return {
        "not a bag": ([d / "notes.txt"], "not a ROS 2 bag"),
        "missing path": ([d / "nowhere"], "no such file or directory"),
        "truncated": ([_cut(bags["run"], d / "cut", 0.6)],
                      "truncated MCAP file .* recoverable.*--recover"),
        "missing topic": ([write_synthetic_run(d / "no_segments", _segments(GAINS), dwell=DWELL,
                                               eval_s=EVAL, omit=("segment",))],
                          "no topic /halfcar/excitation_segment"),
        "no truth": ([write_synthetic_run(d / "no_truth", _segments(GAINS), dwell=DWELL,
                                          eval_s=EVAL, omit=("truth",))],
                     "no topic /halfcar/ground_truth"),
        "no run parameters": ([write_synthetic_run(d / "no_params", _segments(GAINS), dwell=DWELL,
                                                   eval_s=EVAL, omit=("run_params",))],
                              "no controller parameters stored"),
        "segment too short": ([write_synthetic_run(d / "short", _segments(GAINS), dwell=DWELL,
                                                   eval_s=EVAL,
                                                   drop=lambda k, j: k == 1 and j >= 900)],
                              r"segment 1 \(skyhook, 4.8 Hz anti\) is too short to evaluate: "
                              r"400 of the 500 ground-truth samples"),
        "reference without passive 0 A": ([bags["run"], "--reference", bags["run"]],
                                          "holds no passive 0 A segment"),
        "reference missing a point": ([bags["run"], "--reference", partial_ref],
                                      "has no passive 0 A segment at 7 Hz in"),
        "reference with another window": ([bags["run"], "--reference", other_window],
                                          "over dwell 1 s / last 0.25 s"),
        "unknown reference": ([bags["run"], "--reference", d / "nope"],
                              "--reference: .*no such file"),
        "same point twice": ([bags["run"], _copy(bags["run"], d / "copy")], "appears twice"),
    }


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_bad_input_one_line_error_and_nothing_written(bags, tmp_path, capsys):
    import re
    d = tmp_path / "inputs"
    d.mkdir()
    cases = _bad_cases(bags, d)
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "keep.txt").write_text("mine")
    for what, (args, pattern) in cases.items():
        for out in (tmp_path / "new" / "out", existing):
            rc, stdout, err = _main(args + ["--out", out], capsys)
            lines = err.strip().splitlines()
            assert rc == 2, (what, err)
            assert len(lines) == 1 and lines[0].startswith("error: "), (what, err)
            assert re.search(pattern, lines[0]), (what, lines[0])
            assert not (tmp_path / "new").exists(), what
            assert sorted(p.name for p in existing.iterdir()) == ["keep.txt"], what
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing", "inputs"]


def test_python_dash_m_is_the_command(tmp_path):
    """`python -m mr_halfcar_ros.offline.analyze` runs mr-halfcar-analyze: --help exits 0, a
    usage error is one line with exit 2."""
    import subprocess
    import sys
    cmd = [sys.executable, "-m", "mr_halfcar_ros.offline.analyze"]
    ok = subprocess.run(cmd + ["--help"], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and ok.stdout.startswith("usage: mr-halfcar-analyze")
    bad = subprocess.run(cmd + ["--out", str(tmp_path / "x")], capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.splitlines() == ["error: the following arguments are required: BAG"]
    assert list(tmp_path.iterdir()) == []


def test_out_is_a_file(bags, tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = _main([bags["ref"], "--out", f], capsys)
    assert rc == 2 and "exists and is not a directory" in err and f.read_text() == "x"


def test_truncated_bag_recovered(bags, tmp_path, capsys):
    cut = _cut(bags["run"], tmp_path / "cut", 0.6)
    out = tmp_path / "out"
    rc, stdout, err = _main([cut, "--out", out, "--reference", bags["ref"], "--recover"], capsys)
    assert rc == 0, err
    t = _table(out)
    got = sorted(k for k in t if k[0] == "skyhook")
    assert 1 <= len(got) < 4 and t[("skyhook", "in", 2.0)].T_vs == 0.5
    summary = (out / "summary.md").read_text()
    assert "**truncated**" in summary and "**skipped** segment" in summary
    assert "NOTE: cut was truncated" in stdout
