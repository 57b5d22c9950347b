"""The road options of mr-halfcar-sweep and their checks: every bad value is one UsageError
naming the option and what it allows, raised before anything runs or is written."""
from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from mr_halfcar_ros.model.iso8608 import N_MAX, N_MIN, ROAD_CLASSES
from mr_halfcar_ros.model.profile_csv import ProfileError, read_profile_csv
from mr_halfcar_ros.model.roadspec import MAX_SPEED, ROADS, RoadSpec
from mr_halfcar_ros.offline.cli import UsageError


def add_road_arguments(p: argparse.ArgumentParser, run: bool = False) -> None:
    """The road options; `run`: of mr-halfcar-run (one segment per road, analysed from the
    bag), else of mr-halfcar-sweep."""
    g = p.add_argument_group(
        "roads (docs/roads.md); any road but 'bumps' runs one segment of --duration s per "
        "road x class x speed x seed instead of --phases x --freqs (record a --bag: "
        "mr-halfcar-analyze gives its metrics.csv)" if run else
        "roads (docs/roads.md); any road but 'bumps' writes metrics.csv, summary.csv and "
        "their plots instead of the transmissibilities")
    g.add_argument("--road", default="bumps", metavar="ROAD",
                   help=f"one of {', '.join(ROADS)} (default bumps: the paper's sweep)")
    g.add_argument("--road-class", default="C", metavar="LIST",
                   help="iso8608: comma list of ISO 8608 classes A-H (default C)")
    g.add_argument("--speed", default="20", metavar="LIST",
                   help=f"comma list of speeds, m/s, in (0, {MAX_SPEED:g}] (default 20)")
    g.add_argument("--seeds", default="1", metavar="N",
                   help="iso8608: profiles from seeds 0 .. N-1, N >= 1 (default 1)")
    g.add_argument("--duration", default="20", metavar="S",
                   help="simulated seconds per scenario, from rest (default 20)")
    g.add_argument("--n-band", default=f"{N_MIN}:{N_MAX}", metavar="LO:HI",
                   help=f"iso8608 spatial band, cycles/m (default {N_MIN}:{N_MAX})")
    g.add_argument("--obstacle-height", default="0.05", metavar="M",
                   help="bump height or pothole depth, m (default 0.05)")
    g.add_argument("--obstacle-length", default="0.5", metavar="M",
                   help="obstacle length along the road, m (default 0.5)")
    g.add_argument("--obstacle-position", default="10", metavar="M",
                   help="where the obstacle starts, m ahead of the front wheel (default 10)")
    g.add_argument("--profile-file", default="", metavar="CSV",
                   help="profile: distance, elevation (m) per line")


def _number(option: str, text: str, lo: float, hi: float, lo_open: bool = True) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{option} {text!r}: not a number") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        raise UsageError(f"{option} {text!r}: must be in {'(' if lo_open else '['}{lo:g}, "
                         f"{hi:g}]")
    return v


def _list(option: str, text: str) -> list[str]:
    items = list(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    if not items:
        raise UsageError(f"{option}: empty list")
    return items


def road_specs(args: argparse.Namespace, wheelbase: float, dt: float
               ) -> tuple[list[RoadSpec], float]:
    """(one RoadSpec per road x class x speed x seed, the duration in s) from the options."""
    if args.road not in ROADS:
        raise UsageError(f"--road {args.road!r}: unknown; choose from {', '.join(ROADS)}")
    duration = _number("--duration", args.duration, 0.0, 3600.0)
    speeds = [_number("--speed", s, 0.0, MAX_SPEED) for s in _list("--speed", args.speed)]
    if duration < dt:
        raise UsageError(f"--duration {duration:g}: at least one plant period ({dt:g} s)")
    slowest = min(speeds)
    if duration < wheelbase / slowest:
        raise UsageError(f"--duration {duration:g}: shorter than the wheelbase delay "
                         f"(L_f + L_r) / speed = {wheelbase / slowest:.4g} s at "
                         f"{slowest:g} m/s")
    kw: dict = {}
    classes: Sequence[str] = ("",)
    seeds: Sequence[int] = (0,)
    if args.road == "iso8608":
        classes = _list("--road-class", args.road_class)
        bad = [c for c in classes if c not in tuple(ROAD_CLASSES)]
        if bad:
            raise UsageError(f"--road-class: unknown {', '.join(bad)}; choose from "
                             f"{', '.join(ROAD_CLASSES)}")
        try:
            n_seeds = int(args.seeds)
        except ValueError:
            raise UsageError(f"--seeds {args.seeds!r}: not an integer") from None
        if not 1 <= n_seeds <= 10000:
            raise UsageError(f"--seeds {n_seeds}: must be in [1, 10000]")
        seeds = range(n_seeds)
        lo, sep, hi = args.n_band.partition(":")
        if not sep:
            raise UsageError(f"--n-band {args.n_band!r}: expected LO:HI in cycles/m")
        band = (_number("--n-band LO", lo, 0.0, 1e3), _number("--n-band HI", hi, 0.0, 1e3))
        if not band[0] < band[1] <= 1.0 / (6.0 * 0.02):
            raise UsageError(f"--n-band {args.n_band!r}: need LO < HI <= 8.333 cycles/m "
                             f"(6 grid points of 0.02 m per shortest wavelength)")
        kw["n_band"] = band
    elif args.road in ("bump", "pothole"):
        kw["height"] = _number("--obstacle-height", args.obstacle_height, 0.0, 0.5)
        kw["length"] = _number("--obstacle-length", args.obstacle_length, 0.1, 100.0,
                               lo_open=False)
        kw["position"] = _number("--obstacle-position", args.obstacle_position, 0.0, 1e4,
                                 lo_open=False)
        far = kw["position"] + kw["length"] + wheelbase
        if duration * slowest < far:
            raise UsageError(f"--duration {duration:g}: at {slowest:g} m/s the rear wheel "
                             f"does not pass the obstacle (needs {far / slowest:.4g} s)")
    elif args.road == "profile":
        if not args.profile_file:
            raise UsageError("--profile-file: needed with --road profile")
        try:
            x, _ = read_profile_csv(args.profile_file)
        except ProfileError as exc:
            raise UsageError(f"--profile-file: {exc}") from None
        if x[-1] < max(speeds) * duration:
            raise UsageError(f"--profile-file {args.profile_file}: {x[-1]:g} m long, shorter "
                             f"than the run ({max(speeds):g} m/s x {duration:g} s = "
                             f"{max(speeds) * duration:g} m)")
        kw["profile_file"] = args.profile_file
    if args.road == "bumps":
        raise UsageError("--road bumps is the frequency sweep (no road options)")
    specs = [RoadSpec(args.road, c, v, s, **kw) for c in classes for v in speeds for s in seeds]
    return specs, duration
