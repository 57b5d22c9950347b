"""The plant node's road parameters (model/roadspec.py): `road` picks the excitation of every
segment, `bumps` (the default) the bump train of `frequencies` x `phase`; any other road drives
every segment (from rest, `dwell` s) at `speed` on that road, the segments' frequency and phase
unused. Checked like the node's other parameters, at start and on every change."""
from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from mr_halfcar_ros.model.iso8608 import ROAD_CLASSES
from mr_halfcar_ros.model.profile_csv import ProfileError, read_profile_csv
from mr_halfcar_ros.model.roadcode import ROAD_NAMES, road_of, road_values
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


def segment_vector(seg: Any, road: RoadSpec | None) -> list[float]:
    """The segment announcement's values (contract `segment`; model/roadcode.py): on a road,
    the road's kind, class, speed, seed and length instead of a bump frequency, phase and
    amplitude that do not apply."""
    if road is None:
        head = [seg.frequency_hz, 1.0 if seg.antiphase else 0.0, seg.amplitude]
    else:
        head = [0.0, 0.0, 0.0]
    return [float(seg.index), *head, float(seg.dwell), float(seg.eval_window),
            *road_values(road, seg.dwell)]


def segment_text(seg: Any, road: RoadSpec | None) -> str:
    """How the plant's log names a segment's excitation."""
    if road is None:
        return f"{seg.frequency_hz:g} Hz, {seg.phase} phase"
    return road_of(dict(zip(ROAD_NAMES, road_values(road, seg.dwell)))).text


def plant_values(spec: RoadSpec, duration: float) -> dict[str, Any]:
    """The plant's road parameters for `spec` (and dwell = eval_window = duration): what
    `mr-halfcar-run --road ...` gives the plant node, so that the node checks them as at any
    start and the bag's run parameters name the road."""
    return {"road": spec.kind, "road_class": spec.road_class or "C", "speed": float(spec.speed),
            "seed": int(spec.seed), "profile_file": spec.profile_file,
            "obstacle_height": float(spec.height), "obstacle_length": float(spec.length),
            "obstacle_position": float(spec.position), "dwell": float(duration),
            "eval_window": float(duration)}


def plan_entry(spec: RoadSpec | None) -> dict[str, Any]:
    """The road of a segment in the run plan's metadata (custom data mr_halfcar.plan): every
    field of its RoadSpec, or {"road": "bumps"}."""
    if spec is None:
        return {"road": "bumps"}
    return {"road": spec.kind, "road_class": spec.road_class, "speed_m_s": spec.speed,
            "road_seed": spec.seed, "obstacle_height_m": spec.height,
            "obstacle_length_m": spec.length, "obstacle_position_m": spec.position,
            "profile_file": spec.profile_file, "n_band": list(spec.n_band), "dx_m": spec.dx}


def run_roads(args: Any, mp: Any) -> tuple[list[tuple[RoadSpec, float]], dict[str, Any]]:
    """`mr-halfcar-run --road ...` (the options of `mr-halfcar-sweep --road`): one segment per
    road x class x speed x seed, each `--duration` s from rest and evaluated whole, like the
    sweep's scenarios; and the plant's road parameters (the first road). ([], {}) for the bump
    train. UsageError on bad options, before any node exists."""
    from mr_halfcar_ros.offline.cli import UsageError
    from mr_halfcar_ros.offline.roadsweep.options import road_specs
    if args.road == "bumps":
        return [], {}
    if args.out:
        raise UsageError("--out: a road run has no transmissibilities; record it with --bag "
                         "and get its metrics.csv from mr-halfcar-analyze")
    specs, duration = road_specs(args, mp.vehicle.L_f + mp.vehicle.L_r, mp.timing.dt)
    return [(s, duration) for s in specs], plant_values(specs[0], duration)
