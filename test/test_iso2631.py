"""ISO 2631-1 weightings, weighted RMS, VDV and comfort reactions (offline/metrics/iso2631.py)."""
import math

import numpy as np
import pytest
from scipy import signal

from mr_halfcar_ros.offline.metrics.iso2631 import (
    WE,
    WK,
    WeightedRms,
    analog_response,
    comfort_reaction,
    weighted,
    weighting_sos,
)

FS = 1000.0
# ISO 2631-1:1997 Table 3, principal weighting Wk (the factor x 1000 of the standard's table)
WK_TABLE = {0.5: 0.418, 1.0: 0.482, 4.0: 0.967, 6.3: 1.054, 16.0: 0.769}


@pytest.mark.parametrize("f, expected", sorted(WK_TABLE.items()))
def test_digital_wk_matches_the_standards_table_within_2_percent(f, expected):
    _, h = signal.sosfreqz(weighting_sos(WK, FS), worN=[f], fs=FS)
    assert abs(abs(h[0]) / expected - 1.0) < 0.02


def test_digital_weightings_follow_the_analogue_definition_where_it_matters():
    """Pre-warped bilinear sections: within 1 % of the analogue filter up to 63 Hz, the top of
    the bands that matter for a vehicle body (the 100 Hz band limit keeps its corner, its shape
    bends towards Nyquist: 1.4 % at 80 Hz)."""
    f = np.geomspace(0.1, 63.0, 60)
    for wt in (WK, WE):
        _, h = signal.sosfreqz(weighting_sos(wt, FS), worN=f, fs=FS)
        assert np.max(np.abs(np.abs(h) / analog_response(wt, f) - 1.0)) < 0.01, wt.name


def test_we_is_a_low_pass_above_1_hz_with_the_band_limits():
    """We's a-v transition at 1 Hz (Q 0.63): flat between the 0.4 Hz band limit and 1 Hz,
    falling as 1/f above; its closed form at 8 Hz is |1 + j8| / |1 - 64 + j8/0.63|."""
    closed = abs(1 + 8j) / abs(1 - 64 + 8j / 0.63)
    assert analog_response(WE, [8.0])[0] == pytest.approx(closed, rel=2e-3)  # band limits: <0.2 %


def test_weighted_rms_of_a_sine_is_its_gain_times_its_rms():
    f, amp = 4.0, 0.7
    t = np.arange(int(20 * FS)) / FS
    acc = WeightedRms(WK, FS, skip=int(10 * FS))        # the band limits settle in ~10 s
    acc.add(amp * np.sin(2 * np.pi * f * t))
    gain = abs(signal.sosfreqz(weighting_sos(WK, FS), worN=[f], fs=FS)[1][0])
    assert acc.rms == pytest.approx(gain * amp / math.sqrt(2.0), rel=1e-3)
    # VDV of a sine: (integral of (g A sin)^4 dt)^(1/4) = g A (3 T / 8)^(1/4) over T = 10 s
    assert acc.vdv == pytest.approx(gain * amp * (3 * 10.0 / 8) ** 0.25, rel=1e-3)


def test_running_rms_in_blocks_equals_one_pass_for_many_channels():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(5000, 4))
    whole = WeightedRms(WE, FS, shape=(4,), skip=700)
    whole.add(x)
    parts = WeightedRms(WE, FS, shape=(4,), skip=700)
    for a, b in ((0, 3), (3, 699), (699, 2500), (2500, 5000)):
        parts.add(x[a:b])
    np.testing.assert_array_equal(parts.rms, whole.rms)
    np.testing.assert_array_equal(parts.vdv, whole.vdv)
    y = weighted(x, WE, FS)[700:]
    np.testing.assert_allclose(whole.rms, np.sqrt(np.mean(y * y, axis=0)), rtol=1e-12)


@pytest.mark.parametrize("a_w, reaction", [
    (0.0, "not uncomfortable"), (0.2, "not uncomfortable"),
    (0.315, "a little uncomfortable"), (0.55, "a little uncomfortable / fairly uncomfortable"),
    (0.7, "fairly uncomfortable"), (0.9, "fairly uncomfortable / uncomfortable"),
    (1.3, "uncomfortable / very uncomfortable"),
    (2.2, "very uncomfortable / extremely uncomfortable"),
    (3.0, "extremely uncomfortable"),
])
def test_comfort_reactions_are_annex_c(a_w, reaction):
    assert comfort_reaction(a_w) == reaction


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
def test_comfort_reaction_refuses_what_is_not_an_acceleration(bad):
    with pytest.raises(ValueError):
        comfort_reaction(bad)


def test_a_sample_rate_below_the_band_limit_is_refused():
    with pytest.raises(ValueError, match="sample rate"):
        weighting_sos(WK, 150.0)
