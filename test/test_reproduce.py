"""mr-halfcar-reproduce: the claims table is computed from the numbers, the --quick run writes
the report and every figure, the optimiser finds the minimum of a noisy bowl, bad arguments
give one line and exit 2."""
import hashlib
import math
import signal
import struct
import subprocess
import sys

import numpy as np
import pytest
from helpers import default_sigint, shell_status

from mr_halfcar_ros.offline import reproduce as rp
from mr_halfcar_ros.offline.batch import Scenario, run_batch
from mr_halfcar_ros.offline.reproduce import search as rp_search
from mr_halfcar_ros.offline.results import REFERENCE_LABEL
from mr_halfcar_ros.params import load_controller_params, load_model_params

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = [f"{stem}{sfx}.png" for stem in ("fig06_time_domain", "fig07_quarter_skyhook_gains",
                                           "fig08_heave_skyhook", "fig09_2d_skyhook",
                                           "fig10_heave_in_phase", "fig11_pitch_antiphase")
           for sfx in ("", "_estimator")] + ["fig_sensing_difference.png",
                                             "fig_fxlms_contribution.png"]


# --- claims from hand-made numbers -----------------------------------------------------------

def _inputs(**J_overrides):
    f = np.round(np.arange(1.0, 10.01, 0.1), 2)
    bump = lambda fc, h: 1.0 + h * np.exp(-((f - fc) / 0.4) ** 2)  # noqa: E731
    curves = {}
    for k, lab in enumerate(rp.FINAL_LABELS):
        curves[lab] = {"in": {"T_vs": bump(2.0, 1.0 - 0.1 * k), "T_ws": bump(3.0, 0.2),
                              "T_as": bump(2.0, 0.5), "T_es": bump(3.0, 0.2)},
                       "anti": {"T_vs": bump(2.0, 0.2), "T_ws": bump(3.5, 0.5),
                                "T_es": bump(4.8, 0.1 + 0.2 * k), "T_as": bump(2.0, 0.2)}}
    J = {REFERENCE_LABEL: {"J_vs": 1.0, "J_ws": 1.0},
         "skyhook": {"J_vs": 0.80, "J_ws": 0.90},
         "skyhook2d_heave": {"J_vs": 0.82, "J_ws": 0.97},
         "skyhook2d_pitch": {"J_vs": 0.95, "J_ws": 0.88},
         "mixed_fxlms": {"J_vs": 0.79, "J_ws": 0.80}}
    for key, val in J_overrides.items():
        lab, name = key.rsplit("__", 1)
        J[lab][name] = val
    return rp.ClaimInputs(freqs=f, curves=curves, J=J, noise=0.005, sky_opt=(1800.0, 1400.0),
                          J_avg_opt=0.85, J_avg_paper=0.852, equal_opt=1800.0,
                          equal_flat=(1200.0, 2600.0), flat_box=((1400, 2200), (1000, 1800)))


def _by_key(claims):
    return {c.key: c for c in claims}


def test_claims_all_hold_on_paper_like_numbers():
    claims = _by_key(rp.evaluate_claims(_inputs()))
    assert set(claims) == {"C1", "C2", "C3a", "C3b", "C4", "C5", "C6a", "C6b", "C7a", "C7b",
                           "C8a", "C8b"}
    assert {k: c.verdict for k, c in claims.items()} == {k: rp.HOLDS for k in claims}
    assert "2.0 Hz" in claims["C1"].measured and "4.8 Hz" in claims["C2"].measured


def test_claims_follow_the_numbers():
    # mixed no better than Skyhook at pitch: C5 fails, and the measured number moves
    c = _by_key(rp.evaluate_claims(_inputs(mixed_fxlms__J_ws=0.95)))
    assert c["C5"].verdict == rp.FAILS and "0.950" in c["C5"].measured
    # a difference inside the noise is called so
    c = _by_key(rp.evaluate_claims(_inputs(mixed_fxlms__J_ws=0.898)))
    assert c["C5"].verdict == rp.NOISE
    # better, but not "clearly"
    c = _by_key(rp.evaluate_claims(_inputs(mixed_fxlms__J_ws=0.87)))
    assert c["C5"].verdict == rp.FAILS
    # heave-tuned 2-D Skyhook as good at pitch as the pitch-tuned one: C6a within noise
    c = _by_key(rp.evaluate_claims(_inputs(skyhook2d_heave__J_ws=0.882)))
    assert c["C6a"].verdict == rp.NOISE
    # the resonance moves with the curve
    m = _inputs()
    m.curves[REFERENCE_LABEL]["in"]["T_vs"] = np.roll(m.curves[REFERENCE_LABEL]["in"]["T_vs"], 10)
    c = _by_key(rp.evaluate_claims(m))
    assert c["C1"].verdict == rp.FAILS and "3.0 Hz" in c["C1"].measured
    # paper point far from the optimum, narrow flat region
    m = _inputs()
    m.J_avg_paper, m.equal_flat = 0.90, (1700.0, 1900.0)
    c = _by_key(rp.evaluate_claims(m))
    assert c["C7a"].verdict == rp.FAILS and c["C7b"].verdict == rp.FAILS


def test_claims_from_real_runs_move_with_a_gain():
    """The claims table's numbers come from simulations: change Skyhook's gain, see them move."""
    mp = load_model_params()
    cp = load_controller_params().replace(ideal_sensing=True)
    ev = rp.Evaluator(mp, [1.5, 2.0, 5.0], 0.6, 0.3, progress=False, log=lambda m: None)
    ev.reference = cp.replace(algorithm="passive", passive_current=0.0)
    measured = []
    for g in (1800.0, 300.0):
        final = {REFERENCE_LABEL: ev.reference,
                 "skyhook": cp.replace(algorithm="skyhook", g_f=g, g_r=g),
                 "skyhook2d_heave": cp.replace(algorithm="skyhook2d_heave"),
                 "skyhook2d_pitch": cp.replace(algorithm="skyhook2d_pitch"),
                 "mixed_fxlms": cp.replace(algorithm="mixed_fxlms")}
        ev.run(list(final.values()), "test")
        search = rp.PatternSearch([(g, g)], step=(100.0, 100.0), xtol=(100.0, 100.0),
                                  bounds=((0, 5000),) * 2)
        search.tell({(g, g): ev.j_pair(final["skyhook"])["J_avg"]})
        equal = [(g, ev.j_pair(final["skyhook"]))]
        claims = _by_key(rp.evaluate_claims(rp.claim_inputs(ev, final, final["skyhook"], search,
                                                            equal, noise=0.0)))
        measured.append(claims["C3a"].measured)
        sky = ev.j_pair(final["skyhook"])["J_vs"]
        assert f"skyhook {sky:.3f}" in claims["C3a"].measured
    assert measured[0] != measured[1]


# --- the optimiser ---------------------------------------------------------------------------

def _hash_noise(p, amp):
    """Deterministic 'chaotic' noise: the same point always gets the same value."""
    h = hashlib.sha256(repr(tuple(p)).encode()).digest()
    return amp * (struct.unpack("<Q", h[:8])[0] / 2 ** 64 - 0.5) * 2


def test_pattern_search_finds_the_minimum_of_a_noisy_bowl():
    x0, y0 = 1830.0, 1370.0
    f = lambda p: 1.0 + ((p[0] - x0) / 900) ** 2 + ((p[1] - y0) / 700) ** 2 \
        + _hash_noise(p, 0.004)  # noqa: E731
    calls = []

    def f_batch(pts):
        calls.append(len(pts))
        return [f(p) for p in pts]

    lines = [(g, g) for g in range(0, 4001, 200)] + [(1800, g) for g in range(0, 4001, 200)]
    s = rp.PatternSearch(lines, step=(400, 400), xtol=(100, 100), bounds=((0, 8000),) * 2)
    (x, y), fx = rp.minimise(f_batch, s)
    # noise 0.004 hides anything within ~ sqrt(0.008) * scale = 80 / 63 of the true minimum
    assert abs(x - x0) <= 200 and abs(y - y0) <= 200, (x, y)
    assert fx == min(s.history.values())
    (gx, gy), n = s.flat_region(0.01)
    assert gx[0] <= x0 <= gx[1] and gy[0] <= y0 <= gy[1] and n >= 3
    assert calls[0] == 41 and len(calls) < 12 and sum(calls) < 120


def test_pattern_search_log_dimension():
    s0 = 0.21
    f = lambda p: 1.0 + 0.3 * math.log(p[0] / s0) ** 2 + _hash_noise(p, 0.002)  # noqa: E731
    s = rp.PatternSearch([(v,) for v in np.geomspace(0.04, 1.6, 13)], step=(math.log(1.36) / 2,),
                         xtol=(math.log(1.05),), bounds=((0.005, 20.0),), log=(True,))
    (x,), _ = rp.minimise(lambda pts: [f(p) for p in pts], s)
    assert abs(math.log(x / s0)) < math.log(1.2), x
    assert s.done and s.ask() == []


def test_scan_roughness_measures_white_noise():
    rng = np.random.default_rng(1)
    g = np.arange(0, 4001, 200.0)
    smooth = 0.95 + 1e-8 * (g - 1800) ** 2
    row = lambda x, v: (x, {"J_vs": v, "J_ws": v, "J_avg": v})  # noqa: E731
    scans = [[row(x, v) for x, v in zip(g, smooth + rng.normal(0, 0.002, g.size))]
             for _ in range(20)]
    assert 0.0017 < rp.scan_roughness(scans) < 0.0023
    clean = [[(x, {"J_vs": v, "J_ws": v, "J_avg": v}) for x, v in zip(g, smooth)]]
    assert rp.scan_roughness(clean) < 1e-6
    rows = [("ideal", "a", {"J_vs": 0.9, "J_ws": 0.95, "J_avg": 0.925},
             {"J_vs": 0.901, "J_ws": 0.95, "J_avg": 0.9255})]
    nz = rp.noise_level(rows, clean, "ideal")
    assert nz["substeps_max"] == pytest.approx(0.001) and nz["level"] == pytest.approx(0.001)


def test_flat_interval():
    x = [0, 1, 2, 3, 4, 5]
    y = [2.0, 1.02, 1.005, 1.0, 1.008, 1.5]
    assert rp.flat_interval(x, y, 0.01) == (3.0, 1.0, 2.0, 4.0)


# --- the instrumented loop is run_batch's loop -----------------------------------------------

def test_instrumented_run_equals_run_batch():
    mp = load_model_params()
    cp = load_controller_params().replace(algorithm="mixed_fxlms")
    sc = [Scenario(cp.replace(ideal_sensing=i), p, f) for i in (True, False)
          for p in ("in", "anti") for f in (2.0, 4.8)]
    a = run_batch(sc, mp, dwell=0.4, eval_window=0.2)
    b = rp.run_instrumented(sc, mp, dwell=0.4, eval_window=0.2)
    for name in a.T:
        np.testing.assert_array_equal(a.T[name], b.T[name])
    assert np.all(np.abs(b.y).sum(axis=0) > 0)          # the FIR did put something out
    assert b.h_final.shape == (len(sc), cp.fxlms_taps)


# --- the command -----------------------------------------------------------------------------

def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and data[12:16] == b"IHDR", path
    return struct.unpack(">II", data[16:24])


def test_quick_run_writes_report_and_all_figures(tmp_out, tmp_path, capsys, monkeypatch):
    dump = tmp_path / "numbers.pkl"
    monkeypatch.setenv("MR_HALFCAR_REPRODUCE_DUMP", str(dump))
    rc = rp.main(["--out", str(tmp_out), "--quick", "--quiet"])
    assert rc == 0
    report = (tmp_out / "report.md").read_text()
    # the report is a function of the saved numbers: re-deriving it gives the same text
    again = tmp_path / "again"
    again.mkdir()
    rp.report_from_dump(dump, again)
    assert (again / "report.md").read_text() == report
    for name in FIGURES:
        w, h = _png_size(tmp_out / name)
        assert 300 < w < 2000 and 200 < h < 1500
        assert f"]({name})" in report
    assert not [p for p in tmp_out.iterdir() if p.name.startswith(".")]   # no temp files
    for key in ("C1", "C2", "C3a", "C4", "C5", "C6a", "C7a", "C7b"):
        assert f"| {key} |" in report
    assert "### ideal sensing" in report and "### sensor-based estimator" in report
    assert "--quick" in report
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("args", [
    [],                                                   # --out missing
    ["--freqs", "10:1:0.1"],
    ["--freqs", "abc"],
    ["--freqs", "20:30:1"],                               # nothing in 1-10 Hz
    ["--dwell", "-1"],
    ["--dwell", "2", "--eval-window", "3"],
    ["--bogus"],
])
def test_bad_args_one_line_exit_2(args, tmp_out, capsys):
    argv = args if not args or args[0] == "--out" else ["--out", str(tmp_out), *args]
    assert rp.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err
    assert not tmp_out.exists()


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert rp.main(["--out", str(f), "--quick"]) == 2
    assert capsys.readouterr().err.startswith("error:")


# --- python -m, and the pickles of MR_HALFCAR_REPRODUCE_DUMP ---------------------------------

def _python_m(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "mr_halfcar_ros.offline.reproduce", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint, **kw)


def test_python_m_is_the_command(tmp_out):
    with _python_m("--help") as p:
        out, _ = p.communicate(timeout=120)
    assert p.returncode == 0 and out.startswith("usage: mr-halfcar-reproduce")
    with _python_m("--out", str(tmp_out), "--freqs", "abc") as p:
        _, err = p.communicate(timeout=120)
    assert p.returncode == 2 and err.startswith("error: --freqs") and err.count("\n") == 1
    assert not tmp_out.exists()


def test_ctrl_c_is_one_line_and_exit_130(tmp_out):
    with _python_m("--out", str(tmp_out), "--quick") as p:
        first = p.stderr.readline()                # the first log line: simulation under way
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    assert first.startswith("optimisation round 1"), first
    assert shell_status(p.returncode) == 130
    assert err.strip().splitlines()[-1] == "mr-halfcar-reproduce: interrupted"


def test_dumped_objects_belong_to_the_package_not_main():
    """A dump written under python -m must load elsewhere: its classes live in the package."""
    assert rp.PatternSearch is rp_search.PatternSearch
    for cls in (rp.PatternSearch, rp.Plan, rp.Claim, rp.ClaimInputs):
        assert cls.__module__.startswith("mr_halfcar_ros.offline.reproduce."), cls
