"""A measured road profile from a CSV file: elevation (m) against distance (m), one point per
line, resampled onto a track grid with scipy's CubicSpline (its exact derivative gives the
slopes).

Format: two comma-separated numbers per line, `distance, elevation`; blank lines and lines
starting with '#' are ignored; the first other line may be a header with no number in it. The
distance must increase strictly. The car starts at the first point: the profile is shifted to
distance 0 and to the first point's elevation (the half car starts at rest on level road).
Anything else is refused with the file name and the line (ProfileError)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np


class ProfileError(ValueError):
    """A profile file that cannot be used, with the file name (and line) in the message."""


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def read_profile_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(distance, elevation) of the file, shifted to start at (0, 0); see the module doc."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise ProfileError(f"profile file {path}: not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"profile file {path}: cannot be read ({exc})") from None
    xs: list[float] = []
    zs: list[float] = []
    seen_data = False
    for no, line in enumerate(lines, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        fields = [f.strip() for f in text.split(",")]
        values = [_number(f) for f in fields]
        if not seen_data and not xs and all(v is None for v in values):
            seen_data = True                      # a header
            continue
        seen_data = True
        if len(fields) != 2 or values[0] is None or values[1] is None:
            raise ProfileError(f"{path}:{no}: expected 'distance, elevation' (two numbers, m), "
                               f"got {text!r}")
        x, z = values[0], values[1]
        if not (math.isfinite(x) and math.isfinite(z)):
            raise ProfileError(f"{path}:{no}: distance and elevation must be finite, got {text!r}")
        if xs and not x > xs[-1]:
            raise ProfileError(f"{path}:{no}: distance {x:g} m does not increase (previous "
                               f"{xs[-1]:g} m)")
        xs.append(x)
        zs.append(z)
    if len(xs) < 4:
        raise ProfileError(f"profile file {path}: {len(xs)} point(s), need at least 4")
    x_arr, z_arr = np.array(xs), np.array(zs)
    return x_arr - x_arr[0], z_arr - z_arr[0]


def profile_track(path: str | Path, length: float, dx: float) -> tuple[np.ndarray, np.ndarray]:
    """Elevation and slope of the file's profile on the grid k dx, 0 <= k dx <= length (m):
    refused if the profile is shorter than `length`."""
    x, z = read_profile_csv(path)
    if x[-1] < length:
        raise ProfileError(f"profile file {path}: {x[-1]:g} m long, shorter than the run's "
                           f"{length:g} m (speed x duration)")
    from scipy.interpolate import CubicSpline  # here: only a profile road needs scipy
    spline = CubicSpline(x, z, bc_type="natural")
    grid = dx * np.arange(int(math.ceil(length / dx)) + 1)
    grid = np.minimum(grid, x[-1])
    return spline(grid), spline(grid, 1)
