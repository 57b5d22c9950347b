"""The plant node's road parameters (model/roadspec.py): `road` picks the excitation of every
segment, `bumps` (the default) the bump train of `frequencies` x `phase`; any other road drives
every segment (from rest, `dwell` s) at `speed` on that road, the segments' frequency and phase
unused. Checked like the node's other parameters, at start and on every change."""
from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from mr_halfcar_ros.model.iso8608 import ROAD_CLASSES
from mr_halfcar_ros.model.profile_csv import ProfileError, read_profile_csv
from mr_halfcar_ros.model.roadspec import MAX_SPEED, ROADS, RoadSpec, check_duration
from mr_halfcar_ros.nodes.parameters import Param

ROAD_TABLE = (
    Param("road", "bumps", "excitation: 'bumps' (the frequency program) or a road driven at "
          "`speed`: iso8608, bump, pothole, profile (docs/roads.md)", choices=ROADS),
    Param("road_class", "C", "iso8608: the ISO 8608 class A-H", choices=tuple(ROAD_CLASSES)),
    Param("speed", 20.0, "vehicle speed on a road other than bumps, m/s", lo=0.01,
          hi=MAX_SPEED),
    Param("seed", 0, "iso8608: the random profile's seed", lo=0, hi=2**31 - 1),
    Param("profile_file", "", "profile: CSV of distance, elevation (m) per line"),
    Param("obstacle_height", 0.05, "bump height or pothole depth, m", lo=1e-4, hi=0.5),
    Param("obstacle_length", 0.5, "obstacle length along the road, m", lo=0.1, hi=100.0),
    Param("obstacle_position", 10.0, "where the obstacle starts, m ahead of the front wheel",
          lo=0.0, hi=1e4),
)
NAMES = tuple(p.name for p in ROAD_TABLE)


def road_spec(get: Callable[[str], Any]) -> RoadSpec | None:
    """The RoadSpec of the parameters (`get(name)` -> value), None for bumps; ValueError with
    the parameter's name if they do not make a road."""
    kind = get("road")
    if kind == "bumps":
        return None
    iso = kind == "iso8608"                  # class and seed mean nothing to the other roads
    spec = RoadSpec(kind, get("road_class") if iso else "", float(get("speed")),
                    int(get("seed")) if iso else 0,
                    float(get("obstacle_height")), float(get("obstacle_length")),
                    float(get("obstacle_position")), str(get("profile_file")))
    if kind == "profile":
        try:
            read_profile_csv(spec.profile_file)
        except ProfileError as exc:
            raise ValueError(f"profile_file = {spec.profile_file!r}: {exc}") from None
    return spec


def road_problems(get: Callable[[str], Any], changed: Mapping[str, Any], wheelbase: float,
                  dwell: float) -> list[str]:
    """Why the parameters, with `changed` applied, do not make a road for segments of `dwell`
    s (empty: they do). Only checked when a road parameter or dwell changes."""
    if not set(changed) & {*NAMES, "dwell"}:
        return []
    merged = lambda name: changed.get(name, get(name))   # noqa: E731
    try:
        spec = road_spec(merged)
        if spec is not None:
            check_duration(spec, dwell, wheelbase)
    except ValueError as exc:
        return [str(exc)]
    return []
