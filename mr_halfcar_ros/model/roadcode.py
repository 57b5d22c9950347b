"""The road of a segment as numbers, for the segment announcement (a JointState vector; topic
contract `segment`): which road the segment drives, so that a bag says it and the analysis
labels the segment by road rather than by a bump frequency that does not apply.

The announcement is [index, frequency_hz, antiphase, amplitude, dwell_s, eval_s] followed by
ROAD_NAMES = [road, road_class, speed_m_s, road_seed, length_m]:
- road: the index of the kind in roadspec.ROADS (0 bumps, 1 iso8608, 2 bump, 3 pothole,
  4 profile);
- road_class: iso8608 the class index (A = 0 .. H = 7), else -1;
- speed_m_s: the vehicle speed (0 on the bump train, which has none);
- road_seed: iso8608 the profile's seed, else 0;
- length_m: the length of road the front wheel drives in the segment, speed x dwell (0 on the
  bump train).
A road segment announces frequency_hz = 0, antiphase = 0 and amplitude = 0: the bump train's
numbers do not describe it. A bag recorded before the road fields existed announces the first
six only: it is a bump-train bag (`road_of` of a missing road field is the bump train).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from mr_halfcar_ros.model.iso8608 import ROAD_CLASSES
from mr_halfcar_ros.model.roadspec import ROADS, RoadSpec

ROAD_NAMES = ("road", "road_class", "speed_m_s", "road_seed", "length_m")


def road_values(road: RoadSpec | None, dwell: float) -> list[float]:
    """The ROAD_NAMES values of a segment of `dwell` s on `road` (None: the bump train)."""
    if road is None or road.kind == "bumps":
        return [0.0, -1.0, 0.0, 0.0, 0.0]
    cls = float(ROAD_CLASSES.index(road.road_class)) if road.kind == "iso8608" else -1.0
    return [float(ROADS.index(road.kind)), cls, float(road.speed),
            float(road.seed if road.kind == "iso8608" else 0), float(road.speed * dwell)]


@dataclass(frozen=True)
class AnnouncedRoad:
    """What a segment announcement says about its road."""
    kind: str                 # one of roadspec.ROADS
    road_class: str           # iso8608: A..H, else ""
    speed: float              # m/s, 0 on the bump train
    seed: int
    length: float             # m driven in the segment

    @property
    def is_bumps(self) -> bool:
        return self.kind == "bumps"

    @property
    def label(self) -> str:
        """The road column of a results table, as RoadSpec.label."""
        return self.kind

    @property
    def text(self) -> str:
        """e.g. 'iso8608 class C, 20 m/s, seed 3, 400 m' or 'pothole, 10 m/s, 80 m'."""
        if self.is_bumps:
            return "bumps"
        cls = f" class {self.road_class}" if self.road_class else ""
        seed = f", seed {self.seed}" if self.kind == "iso8608" else ""
        return f"{self.kind}{cls}, {self.speed:g} m/s{seed}, {self.length:g} m"


BUMPS = AnnouncedRoad("bumps", "", 0.0, 0, 0.0)


def road_of(values: Mapping[str, float]) -> AnnouncedRoad:
    """The road of an announcement's values by name; ValueError naming what is wrong. Without
    the road fields (an older bag): the bump train."""
    if "road" not in values:
        return BUMPS
    missing = [n for n in ROAD_NAMES if n not in values]
    if missing:
        raise ValueError(f"road fields missing: {', '.join(missing)}")
    code, cls, speed, seed, length = (values[n] for n in ROAD_NAMES)
    if not all(math.isfinite(x) for x in (code, cls, speed, seed, length)):
        raise ValueError("road fields are not finite")
    if code != int(code) or not 0 <= code < len(ROADS):
        raise ValueError(f"road = {code:g}: not a road code 0..{len(ROADS) - 1}")
    kind = ROADS[int(code)]
    if kind == "bumps":
        return BUMPS
    if not speed > 0 or length < 0 or seed < 0 or seed != int(seed):
        raise ValueError(f"{kind}: speed_m_s = {speed:g}, road_seed = {seed:g}, length_m = "
                         f"{length:g} do not describe a road")
    if kind == "iso8608":
        if cls != int(cls) or not 0 <= cls < len(ROAD_CLASSES):
            raise ValueError(f"road_class = {cls:g}: not a class code 0..{len(ROAD_CLASSES) - 1}")
        return AnnouncedRoad(kind, ROAD_CLASSES[int(cls)], float(speed), int(seed),
                             float(length))
    return AnnouncedRoad(kind, "", float(speed), 0, float(length))
