"""Hostile input to the offline commands (issue 16, items 5, 6 and 10): a NaN result is an error
naming the scenario (exit 3, nothing written); bad files and option values are one line and exit
2 before any work; result files honour the umask; output directories hold only this run's
files."""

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
