"""The noise of the quality indices J that the claims are judged against: the change under a
perturbation of the integration (more RK4 substeps) and the roughness of evenly spaced gain
scans. Closed loop, the sign(z_mr) switching of eq. 6-7 makes single transmissibility points
move by several percent under any tiny perturbation."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def scan_roughness(scans: Sequence[Sequence[tuple[float, dict]]],
                   keys: Sequence[str] = ("J_vs", "J_ws", "J_avg")) -> float:
    """Noise of J seen as roughness along evenly spaced 1-D scans: fourth differences
    d4 = y[k] - 4 y[k+1] + 6 y[k+2] - 4 y[k+3] + y[k+4] cancel any cubic trend, and for white
    noise of std s have std s*sqrt(70). Returns the pooled sqrt(mean(d4^2) / 70) (what smooth
    curvature is left still counts as noise: an upper bound)."""
    d4 = []
    for scan in scans:
        for key in keys:
            y = np.array([j[key] for _, j in scan], dtype=float)
            if y.size >= 5:
                d4.append(y[:-4] - 4.0 * y[1:-3] + 6.0 * y[2:-2] - 4.0 * y[3:-1] + y[4:])
    if not d4:
        return 0.0
    d = np.concatenate(d4)
    return float(np.sqrt(np.mean(d * d) / 70.0))


def noise_level(noise_rows: Sequence[tuple[str, str, dict, dict]], scans: Sequence,
                mode: str) -> dict[str, float]:
    """The J noise the claims are judged against: the larger of the largest change under the
    substep perturbation and twice the scan roughness."""
    deltas = [abs(a[k] - b[k]) for m, _, a, b in noise_rows if m == mode
              for k in ("J_vs", "J_ws", "J_avg")]
    sub_max = float(max(deltas)) if deltas else 0.0
    sub_rms = float(np.sqrt(np.mean(np.square(deltas)))) if deltas else 0.0
    sigma = scan_roughness(scans)
    return {"level": max(sub_max, 2.0 * sigma), "substeps_max": sub_max, "substeps_rms": sub_rms,
            "scan_sigma": sigma}
