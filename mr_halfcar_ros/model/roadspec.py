"""What road a scenario drives, as plain data (RoadSpec), and the table of tracks a batch of
them shares (track_road): one source for the batch engine, the plant node and the analysis.

Roads (RoadSpec.kind):
- `bumps`: the (1 - cos) bump train of Section 4 (road.py; the scenario's frequency and phase).
- `iso8608`: a random profile of an ISO 8608 class A-H (iso8608.py) in the spatial band `n_band`,
  from `seed`, driven at `speed` (m/s). A class scales its seed's unit (class A) profile by
  sqrt(Gd(n0) / Gd_A(n0)) = 2^(class index), so all classes of a seed share one track. The
  profile is generated on a periodic grid whose length (a power of two of dx) follows from
  speed x duration alone: a scenario's road depends on its own spec and duration, never on the
  batch it runs in.
- `bump` / `pothole`: one (1 - cos) bump of `height` (m) or a pothole of that depth, `length`
  (m) long along the road, starting `position` m ahead of the front wheel, flat before and after;
  sampled with exact slopes.
- `profile`: a measured profile from the CSV file `profile_file` (profile_csv.py), resampled
  with a cubic spline.
Every non-bump road is a track of the grid dx, the rear wheel a wheelbase behind the front."""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mr_halfcar_ros.model.iso8608 import N_MAX, N_MIN, ROAD_CLASSES, iso8608_profile
from mr_halfcar_ros.model.profile_csv import profile_track
from mr_halfcar_ros.model.track import TrackRoad

ROADS = ("bumps", "iso8608", "bump", "pothole", "profile")
TRACK_ROADS = ROADS[1:]
MAX_SPEED = 100.0      # m/s
DX = 0.02              # m, the tracks' grid


@dataclass(frozen=True)
class RoadSpec:
    kind: str = "bumps"
    road_class: str = ""              # iso8608: A..H
    speed: float = 0.0                # m/s, every road but bumps
    seed: int = 0                     # iso8608
    height: float = 0.05              # bump height / pothole depth, m
    length: float = 0.5               # obstacle length along the road, m
    position: float = 10.0            # where the obstacle starts, m ahead of the front wheel
    profile_file: str = ""            # profile: CSV of distance, elevation (m)
    n_band: tuple[float, float] = (N_MIN, N_MAX)   # iso8608 spatial band, cycles/m
    dx: float = DX

    def __post_init__(self) -> None:
        if self.kind not in ROADS:
            raise ValueError(f"road = {self.kind!r}: must be one of {', '.join(ROADS)}")
        if self.kind == "bumps":
            return
        if not (math.isfinite(self.speed) and 0.0 < self.speed <= MAX_SPEED):
            raise ValueError(f"speed = {self.speed!r}: must be in (0, {MAX_SPEED:g}] m/s")
        if self.kind == "iso8608":
            if self.road_class not in tuple(ROAD_CLASSES):
                raise ValueError(f"road_class = {self.road_class!r}: must be one of "
                                 f"{', '.join(ROAD_CLASSES)}")
            if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
                raise ValueError(f"seed = {self.seed!r}: must be an integer >= 0")
            lo, hi = self.n_band
            if not 0.0 < lo < hi <= 1.0 / (6.0 * self.dx):
                raise ValueError(f"n_band = {self.n_band!r}: need 0 < n_min < n_max <= "
                                 f"{1.0 / (6.0 * self.dx):.4g} cycles/m")
        if self.kind in ("bump", "pothole"):
            if not (math.isfinite(self.height) and 0.0 < self.height <= 0.5):
                raise ValueError(f"height = {self.height!r}: must be in (0, 0.5] m")
            if not (math.isfinite(self.length) and 5 * self.dx <= self.length <= 100.0):
                raise ValueError(f"length = {self.length!r}: must be in [{5 * self.dx:g}, "
                                 f"100] m")
            if not (math.isfinite(self.position) and 0.0 <= self.position <= 10000.0):
                raise ValueError(f"position = {self.position!r}: must be in [0, 10000] m")
        if self.kind == "profile" and not self.profile_file:
            raise ValueError("profile_file: a CSV file is needed for road = profile")

    @property
    def scale(self) -> float:
        """The track's factor: 2^(class index) for iso8608 (see the module doc), else 1."""
        return 2.0 ** ROAD_CLASSES.index(self.road_class) if self.kind == "iso8608" else 1.0

    @property
    def label(self) -> str:
        """The road column of a results table (the class, speed and seed have their own)."""
        return self.kind


def check_duration(spec: RoadSpec, duration: float, wheelbase: float) -> None:
    """A run must last at least the wheelbase delay, or the rear wheel never meets the road."""
    if spec.kind != "bumps" and duration < wheelbase / spec.speed:
        raise ValueError(f"duration = {duration:g} s: shorter than the wheelbase delay "
                         f"(L_f + L_r) / speed = {wheelbase / spec.speed:.4g} s")


def _grid_points(length: float, dx: float) -> int:
    return int(math.ceil(length / dx)) + 1


def _iso_period(length: float, spec: RoadSpec) -> int:
    """The generator's periodic grid (points) for a profile `length` m long (iso8608.py)."""
    m = max(length * 2.0, 8.0 / spec.n_band[0]) / spec.dx
    return 1 << max(int(math.ceil(math.log2(m))), 4)


def _obstacle(spec: RoadSpec, length: float) -> tuple[np.ndarray, np.ndarray]:
    x = spec.dx * np.arange(_grid_points(length, spec.dx))
    sign = 1.0 if spec.kind == "bump" else -1.0
    w = 2.0 * np.pi / spec.length
    on = (x >= spec.position) & (x <= spec.position + spec.length)
    phase = w * (x - spec.position)
    z = np.where(on, sign * 0.5 * spec.height * (1.0 - np.cos(phase)), 0.0)
    slope = np.where(on, sign * 0.5 * spec.height * w * np.sin(phase), 0.0)
    return z, slope


def _track_key(spec: RoadSpec, length: float) -> tuple:
    if spec.kind == "iso8608":
        return ("iso8608", spec.seed, spec.n_band, spec.dx, _iso_period(length, spec))
    if spec.kind == "profile":
        return ("profile", spec.profile_file, spec.dx)
    return (spec.kind, spec.height, spec.length, spec.position, spec.dx)


def track_road(specs: Sequence[RoadSpec], duration: float, wheelbase: float) -> TrackRoad:
    """The TrackRoad of scenarios with these (non-bump) specs, each run for `duration` s: one
    track per distinct profile (longest need among its users), rows padded to a common length."""
    if not specs or any(s.kind == "bumps" for s in specs):
        raise ValueError("track_road takes non-bump roads only")
    if len({s.dx for s in specs}) != 1:
        raise ValueError("all roads of a batch must share one grid dx")
    for s in specs:
        check_duration(s, duration, wheelbase)
    # the front wheel's way (a measured profile exactly: it may end there), with a margin
    need = [s.speed * duration + (0.0 if s.kind == "profile" else 4 * s.dx) for s in specs]
    keys = [_track_key(s, n) for s, n in zip(specs, need)]
    rows: dict[tuple, int] = {}
    longest: dict[tuple, tuple[float, RoadSpec]] = {}
    for key, s, n in zip(keys, specs, need):
        rows.setdefault(key, len(rows))
        if key not in longest or n > longest[key][0]:
            longest[key] = (n, s)
    tracks = []
    for key in rows:
        n, s = longest[key]
        if s.kind == "iso8608":
            p = iso8608_profile("A", n, s.seed, s.dx, s.n_band)
            tracks.append((p.z, p.slope))
        elif s.kind == "profile":
            tracks.append(profile_track(s.profile_file, n, s.dx))
        else:
            tracks.append(_obstacle(s, n))
    n_points = max(z.size for z, _ in tracks)
    tz, ts = np.empty((len(tracks), n_points)), np.zeros((len(tracks), n_points))
    for j, (z, slope) in enumerate(tracks):
        tz[j, :z.size], tz[j, z.size:] = z, z[-1]
        ts[j, :z.size] = slope
    return TrackRoad(tz, ts, specs[0].dx, [rows[k] for k in keys], [s.scale for s in specs],
                     [s.speed for s in specs], wheelbase)
