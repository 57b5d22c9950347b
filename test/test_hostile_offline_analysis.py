"""Hostile input to the analysis (issue 16, item 5): results are never silently wrong. An inf, a
NaN or an implausible value in a segment's evaluation window of ground truth is an error naming
the segment, the field and the sample time (with --recover: that segment skipped and listed,
the others evaluated), never a T of 0 with "faults: none"."""
import math

import pytest
from fixtures.synthetic_bag import SyntheticSegment, write_synthetic_run

from mr_halfcar_ros.offline import analyze
from mr_halfcar_ros.offline.results import read_transmissibility_csv
from mr_halfcar_ros.signals import GroundTruth

DWELL, EVAL, RATE = 1.0, 0.5, 1000.0
COL = {n: k for k, n in enumerate(GroundTruth.names())}
SEGS = [SyntheticSegment(2.0), SyntheticSegment(4.0)]


def _bag(tmp_path, field, value, sample=900):
    """A two-segment synthetic run whose segment 1 has `field` = `value` at truth sample
    `sample` (inside the evaluation window: the last 500 of 1000 samples)."""
    def override(k, m):
        if k == 1:
            m[sample, COL[field]] = value
    return write_synthetic_run(tmp_path / f"bag_{field}", SEGS, dwell=DWELL, eval_s=EVAL,
                               rate_hz=RATE, truth_override=override,
                               controller={"algorithm": "passive", "passive_current": 0.0})


@pytest.mark.parametrize("field,value,why", [
    ("v_rf", math.inf, "not finite"),                 # the finding: T = 0, J 1.97, "faults: none"
    ("v_s", math.nan, "not finite"),                  # was: "is the road input zero?"
    ("a_rf", 1e6, "max_acceleration"),
    ("z_mr_f", 2.0, "damper_travel"),
    ("w_s", -1e5, "max_pitch_rate"),
    ("i_f", 50.0, "i_max"),
])
def test_implausible_truth_in_the_window_is_an_error_naming_it(tmp_path, capsys, field, value,
                                                               why):
    bag = _bag(tmp_path, field, value)
    out = tmp_path / "res"
    assert analyze.main([str(bag), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    t = (1_000_000_000 + int(DWELL * 1e9) + 900_000_000) / 1e9     # segment 1, sample 900
    assert "segment 1" in err and f"{field} = {value:g}" in err and f"{t:.6f} s" in err, err
    assert why in err and "--recover" in err, err
    assert not out.exists()
    # --recover: segment 1 is skipped (and said so), segment 0 is evaluated as if alone
    assert analyze.main([str(bag), "--out", str(out), "--quiet", "--recover"]) == 0
    printed = capsys.readouterr().out
    assert "skipped segment 1" in printed and field in printed, printed
    rows = read_transmissibility_csv(out / "transmissibility.csv")
    assert [r.frequency_hz for r in rows] == [2.0]
    assert rows[0].T_vs == 0.5                        # the closed form (fixture gain, exact)


def test_implausible_truth_outside_the_window_is_not_summed_and_harmless(tmp_path, capsys):
    """Before the evaluation window (the transient) a NaN is not summed: no error."""
    bag = _bag(tmp_path, "v_rf", math.nan, sample=100)
    out = tmp_path / "res"
    assert analyze.main([str(bag), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    rows = read_transmissibility_csv(out / "transmissibility.csv")
    assert sorted(r.frequency_hz for r in rows) == [2.0, 4.0]
    assert all(math.isfinite(r.T_vs) and r.T_vs == 0.5 for r in rows)
