"""Ride comfort after ISO 2631-1:1997: frequency-weighted RMS acceleration (Wk for vertical,
We for rotational vibration), the vibration dose value, and the comfort reactions of Annex C.

The weightings are the standard's analogue definitions (its Annex A), as products of second-order
sections in the Laplace variable s (w_i = 2 pi f_i):

- band limiting, high pass   H_h = s^2 / (s^2 + w1 s / Q1 + w1^2),    f1 = 0.4 Hz, Q1 = 1/sqrt 2
- band limiting, low pass    H_l = w2^2 / (s^2 + w2 s / Q2 + w2^2),   f2 = 100 Hz, Q2 = 1/sqrt 2
- a-v transition             H_t = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)
- upward step                H_s = (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2)
  (gain (f5/f6)^2 = 0.5 below f5, 1 above f6)

Wk: f3 = f4 = 12.5 Hz, Q4 = 0.63, f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91.
We: f3 = f4 = 1 Hz, Q4 = 0.63, no upward step.
With these the magnitude reproduces the standard's tabulated Wk (0.418 at 0.5 Hz, 0.482 at 1 Hz,
0.967 at 4 Hz, 1.054 at 6.3 Hz, 0.769 at 16 Hz; test_iso2631.py checks the digital filter).

Discretisation: each section goes through the bilinear transform with its characteristic
frequencies pre-warped (w -> 2 fs tan(w / 2 fs)), so every corner frequency and Q is exact at
the sample rate; at fs = 1 kHz the 100 Hz low pass would otherwise sit 3 % low. The result is a
cascade of second-order sections run by scipy.signal.sosfilt, from rest.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

Q_BAND = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Weighting:
    """The parameters of one ISO 2631-1 frequency weighting (Annex A, Table A.2); f5 = None:
    no upward step."""
    name: str
    f3: float
    f4: float
    q4: float
    f5: float | None = None
    q5: float | None = None
    f6: float | None = None
    q6: float | None = None
    f1: float = 0.4
    f2: float = 100.0


WK = Weighting("Wk", f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91)
WE = Weighting("We", f3=1.0, f4=1.0, q4=0.63)


def _quadratic(w: float, q: float) -> list[float]:
    """s^2 + (w / q) s + w^2, highest power first."""
    return [1.0, w / q, w * w]


def _analog_sections(wt: Weighting, warp=lambda w: w) -> list[tuple[list[float], list[float]]]:
    """(numerator, denominator) in s per section; `warp` maps each characteristic angular
    frequency (the identity gives the standard's analogue filter)."""
    w1, w2 = warp(2 * math.pi * wt.f1), warp(2 * math.pi * wt.f2)
    w3, w4 = warp(2 * math.pi * wt.f3), warp(2 * math.pi * wt.f4)
    sections = [([1.0, 0.0, 0.0], _quadratic(w1, Q_BAND)),
                ([0.0, 0.0, w2 * w2], _quadratic(w2, Q_BAND)),
                # (1 + s/w3) / (1 + s/(q4 w4) + s^2/w4^2), multiplied through by w4^2
                ([0.0, w4 * w4 / w3, w4 * w4], _quadratic(w4, wt.q4))]
    if wt.f5 is not None:
        w5, w6 = warp(2 * math.pi * wt.f5), warp(2 * math.pi * wt.f6)
        sections.append((_quadratic(w5, wt.q5), _quadratic(w6, wt.q6)))
    return sections


def analog_response(wt: Weighting, f: np.ndarray) -> np.ndarray:
    """|W(j 2 pi f)| of the standard's analogue weighting."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for num, den in _analog_sections(wt):
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return np.abs(h)


def weighting_sos(wt: Weighting, fs: float) -> np.ndarray:
    """The digital weighting at sample rate fs as second-order sections (see the module doc)."""
    if not wt.f2 < fs / 2:
        raise ValueError(f"{wt.name}: the sample rate {fs:g} Hz must exceed 2 f2 = "
                         f"{2 * wt.f2:g} Hz")
    warp = lambda w: 2.0 * fs * math.tan(w / (2.0 * fs))
    rows = []
    for num, den in _analog_sections(wt, warp):
        b, a = signal.bilinear(num, den, fs=fs)
        rows.append(np.concatenate([b / a[0], a / a[0]]))
    return np.array(rows)


def weighted(x: np.ndarray, wt: Weighting, fs: float) -> np.ndarray:
    """x (n_samples, ...) filtered by the weighting along axis 0, from rest."""
    return signal.sosfilt(weighting_sos(wt, fs), np.asarray(x, dtype=float), axis=0)


class WeightedRms:
    """Running weighted RMS and VDV of a signal fed in blocks of samples (axis 0), for N
    channels at once; the filter state carries across blocks, so any split of the signal gives
    the numbers of one whole pass. `skip` samples at the start are filtered but not counted
    (e.g. the settling of the 0.4 Hz band limit)."""

    def __init__(self, wt: Weighting, fs: float, shape: tuple[int, ...] = (), skip: int = 0):
        self.sos = weighting_sos(wt, fs)
        self.fs = fs
        self.zi = np.zeros((self.sos.shape[0], 2, *shape))
        self.skip = skip
        self.seen = 0
        self.sum2 = np.zeros(shape)
        self.sum4 = np.zeros(shape)

    def add(self, block: np.ndarray) -> None:
        y, self.zi = signal.sosfilt(self.sos, np.asarray(block, dtype=float), axis=0, zi=self.zi)
        start = min(max(self.skip - self.seen, 0), y.shape[0])
        self.seen += y.shape[0]
        y = y[start:]
        y2 = y * y
        self.sum2 += y2.sum(axis=0)
        self.sum4 += (y2 * y2).sum(axis=0)

    @property
    def counted(self) -> int:
        return max(self.seen - self.skip, 0)

    @property
    def rms(self) -> np.ndarray:
        """a_w = (mean of a_w(t)^2)^(1/2), eq. 1 of ISO 2631-1 (m/s^2 or rad/s^2)."""
        return np.sqrt(self.sum2 / max(self.counted, 1))

    @property
    def vdv(self) -> np.ndarray:
        """VDV = (integral of a_w(t)^4 dt)^(1/4), ISO 2631-1 6.3.2 (m/s^1.75 or rad/s^1.75)."""
        return (self.sum4 / self.fs) ** 0.25


# Annex C: likely reactions to the overall weighted vibration total value, m/s^2. The standard's
# ranges overlap; a value may lie in two.
COMFORT_BANDS = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, math.inf, "extremely uncomfortable"),
)


def comfort_reaction(a_w: float) -> str:
    """The Annex C reaction(s) for a weighted RMS acceleration a_w in m/s^2, e.g. 'a little
    uncomfortable / fairly uncomfortable' where the standard's ranges overlap."""
    if not (math.isfinite(a_w) and a_w >= 0.0):
        raise ValueError(f"a weighted acceleration must be finite and >= 0, not {a_w!r}")
    names = [name for lo, hi, name in COMFORT_BANDS
             if lo <= a_w < hi or (lo == 0.0 and a_w == 0.0)]
    return " / ".join(names)
