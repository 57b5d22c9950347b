"""Suspension working space: how much of the damper's travel a run uses.

From the damper stroke z_mr (m, along the damper axis, about static equilibrium): its RMS, its
peak |z_mr|, and the fraction of samples with |z_mr| beyond the travel (the controller's
`damper_travel`, 0.1 m by default), where a real damper would meet its bump stops, which the
model does not have.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WorkingSpace:
    rms: np.ndarray          # m
    peak: np.ndarray         # m
    beyond: np.ndarray       # fraction of samples with |z_mr| > travel


def working_space(stroke: np.ndarray, travel: float) -> WorkingSpace:
    """Along axis 0 of `stroke` (n_samples, ...)."""
    if not travel > 0.0:
        raise ValueError(f"damper travel must be > 0 m, not {travel!r}")
    stroke = np.asarray(stroke, dtype=float)
    mag = np.abs(stroke)
    return WorkingSpace(np.sqrt(np.mean(stroke * stroke, axis=0)), np.max(mag, axis=0),
                        np.mean(mag > travel, axis=0))
