"""Transmissibilities (eq. 20-23) and quality indices (eq. 24-27)."""
from __future__ import annotations

import numpy as np

# road excitation: rear in phase with the front, or half a period late
PHASES = ("in", "anti")

# transmissibility name -> (body signal, road signal at the front wheel); docs/model.md,
# "Evaluation"
TRANSMISSIBILITIES = {"T_vs": ("v_s", "v_rf"),     # eq. 20
                      "T_ws": ("w_s", "v_rf"),     # eq. 21
                      "T_as": ("a_s", "a_rf"),     # eq. 22
                      "T_es": ("eps_s", "a_rf")}   # eq. 23
INDICES = {"J_vs": "T_vs", "J_ws": "T_ws", "J_as": "T_as", "J_es": "T_es"}   # eq. 24-27
SIGNALS = ("v_s", "w_s", "a_s", "eps_s", "v_rf", "a_rf")


def transmissibility(body: np.ndarray, road: np.ndarray, axis: int = -1) -> np.ndarray:
    """sqrt(sum body^2 / sum road^2) over the evaluation window (eq. 20-23). A zero road sum
    gives inf or NaN without a warning: the commands check every result (results.non_finite)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(np.sum(np.square(body), axis=axis) / np.sum(np.square(road), axis=axis))


def transmissibilities_from_sums(sums: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The four T from running sums of squares of SIGNALS over the window."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return {name: np.sqrt(sums[b] / sums[r]) for name, (b, r) in TRANSMISSIBILITIES.items()}


def quality_index(freqs: np.ndarray, T: np.ndarray, T0: np.ndarray, df: float = 0.1,
                  f_lo: float = 1.0, f_hi: float = 10.0) -> float:
    """J = sum T(f) df / sum T0(f) df over f_lo..f_hi (eq. 24-27), both curves interpolated
    linearly onto a df grid (the paper's 0.1 Hz) inside the frequencies that were run."""
    freqs, T, T0 = (np.asarray(a, dtype=float) for a in (freqs, T, T0))
    order = np.argsort(freqs)
    freqs, T, T0 = freqs[order], T[order], T0[order]
    lo, hi = max(f_lo, freqs[0]), min(f_hi, freqs[-1])
    if hi < lo:
        raise ValueError(f"no frequencies inside {f_lo}..{f_hi} Hz")
    grid = lo + df * np.arange(int(np.floor((hi - lo) / df + 1e-9)) + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.sum(np.interp(grid, freqs, T) * df)
                     / np.sum(np.interp(grid, freqs, T0) * df))
