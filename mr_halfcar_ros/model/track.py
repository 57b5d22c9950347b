"""A sampled track driven at a speed: every road other than the bump train (ISO 8608 profiles,
single obstacles, measured profiles) is an elevation z and slope dz/dx on a grid x = k dx, one
row of a table of tracks shared by the scenarios of a batch, scaled per scenario.

The front wheel is at x = speed t, the rear a wheelbase (L_f + L_r) behind on the same track, so
the rear meets what the front met exactly (L_f + L_r) / speed earlier. Between grid points the
elevation is the cubic Hermite interpolant of the grid's values and slopes (model.iso8608.hermite,
written here as plain arithmetic on scalars or rows): continuous with its derivative, so the road
velocity v = speed dz/dx is the exact time derivative of the displacement z(t), and the road
acceleration speed^2 d2z/dx2 the exact derivative of v. Before x = 0 the road is flat (0); past
the end of the grid the last value holds (tracks are built longer than the run).

`track_inputs` / `track_accelerations` are formulas of the compiled plant (accel/kernels.py
compiles them with `select` and `as_index` rebound to scalar versions)."""
from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from mr_halfcar_ros.elementwise import Elem, select


def as_index(u: Elem) -> Elem:
    """A whole-valued float (or row) as an int64 index (the compiled copy uses int())."""
    return np.asarray(u).astype(np.int64)


def hermite_at(tz: np.ndarray, ts: np.ndarray, dx: float, row: Elem,
               x: Elem) -> tuple[Elem, Elem, Elem]:
    """(z, dz/dx, d2z/dx2) of track `row` of the table (tz, ts: (n_tracks, n_points) values and
    slopes on the grid k dx) at distance x, by cubic Hermite interpolation; 0 before x = 0."""
    n_last = tz.shape[1] - 1.0
    u = np.minimum(np.maximum(x, 0.0) / dx, n_last)
    kf = np.minimum(np.floor(u), n_last - 1.0)
    s = u - kf
    k = as_index(kf)
    z0, z1 = tz[row, k], tz[row, k + 1]
    m0, m1 = ts[row, k] * dx, ts[row, k + 1] * dx
    s2 = s * s
    s3 = s2 * s
    z = (2.0 * s3 - 3.0 * s2 + 1.0) * z0 + (s3 - 2.0 * s2 + s) * m0 \
        + (3.0 * s2 - 2.0 * s3) * z1 + (s3 - s2) * m1
    dz = ((6.0 * s2 - 6.0 * s) * (z0 - z1) + (3.0 * s2 - 4.0 * s + 1.0) * m0
          + (3.0 * s2 - 2.0 * s) * m1) / dx
    d2z = ((12.0 * s - 6.0) * (z0 - z1) + (6.0 * s - 4.0) * m0 + (6.0 * s - 2.0) * m1) / (dx * dx)
    before = x < 0.0
    return select(before, 0.0, z), select(before, 0.0, dz), select(before, 0.0, d2z)


def track_inputs(t: float, row: Elem, scale: Elem, speed: Elem, wheelbase: float,
                 tz: np.ndarray, ts: np.ndarray, dx: float) -> tuple[Elem, Elem, Elem, Elem]:
    """(z_rf, v_rf, z_rr, v_rr) at time t: the front wheel at x = speed t, the rear at
    x - wheelbase, on track `row` scaled by `scale`."""
    x = speed * t
    z_f, dz_f, _ = hermite_at(tz, ts, dx, row, x)
    z_r, dz_r, _ = hermite_at(tz, ts, dx, row, x - wheelbase)
    return scale * z_f, scale * speed * dz_f, scale * z_r, scale * speed * dz_r


def track_accelerations(t: float, row: Elem, scale: Elem, speed: Elem, wheelbase: float,
                        tz: np.ndarray, ts: np.ndarray, dx: float) -> tuple[Elem, Elem]:
    """(a_rf, a_rr) = scale speed^2 d2z/dx2 under each wheel: the time derivatives of v_rf,
    v_rr of track_inputs."""
    x = speed * t
    _, _, c_f = hermite_at(tz, ts, dx, row, x)
    _, _, c_r = hermite_at(tz, ts, dx, row, x - wheelbase)
    k = scale * speed * speed
    return k * c_f, k * c_r


class TrackRoad:
    """The road of N scenarios on a table of tracks: per scenario a row of the table, a scale
    (an ISO 8608 class scales its seed's unit profile) and a speed (m/s), all on one wheelbase.
    `kernel_args` is what the plant's formulas read (model/roads.py)."""

    def __init__(self, tz: np.ndarray, ts: np.ndarray, dx: float, row: ArrayLike,
                 scale: ArrayLike, speed: ArrayLike, wheelbase: float) -> None:
        self.tz = np.ascontiguousarray(np.atleast_2d(np.asarray(tz, dtype=float)))
        self.ts = np.ascontiguousarray(np.atleast_2d(np.asarray(ts, dtype=float)))
        if self.tz.shape != self.ts.shape or self.tz.shape[1] < 2:
            raise ValueError("track values and slopes must be (n_tracks, n_points >= 2) alike")
        if not (np.all(np.isfinite(self.tz)) and np.all(np.isfinite(self.ts))):
            raise ValueError("track values and slopes must be finite")
        self.row = np.atleast_1d(np.asarray(row, dtype=np.int64))
        n = self.row.size
        self.scale = np.broadcast_to(np.asarray(scale, dtype=float), (n,)).copy()
        self.speed = np.broadcast_to(np.asarray(speed, dtype=float), (n,)).copy()
        if np.any((self.row < 0) | (self.row >= self.tz.shape[0])):
            raise ValueError("a track row outside the table")
        if not (np.all(self.speed > 0.0) and np.all(self.speed <= 100.0)):
            raise ValueError("speeds must be in (0, 100] m/s")
        if not (dx > 0.0 and wheelbase > 0.0):
            raise ValueError("need dx > 0 and wheelbase > 0")
        self.dx, self.wheelbase = float(dx), float(wheelbase)
        self.rear_delay = self.wheelbase / self.speed

    @property
    def n(self) -> int:
        return self.row.size

    @property
    def length(self) -> float:
        """Length of the table's grid, m."""
        return self.dx * (self.tz.shape[1] - 1)

    @cached_property
    def kernel_args(self) -> tuple:
        """The plant formulas' road (model/roads.py), built once: read at every step."""
        n = self.n
        return (np.ones(n, dtype=np.int64), np.ones(n), np.zeros(n), 1.0, self.row,
                self.scale, self.speed, self.wheelbase, self.tz, self.ts, self.dx)
