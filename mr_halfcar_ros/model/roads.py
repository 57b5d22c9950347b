"""The road of the plant, one per scenario: the plant's formulas (halfcar.rk4_step,
sample_signals) read it as one tuple `r` of per-scenario rows (or, in the compiled kernels, one
scenario's scalars):

    r = (kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx)

kind 0: the bump train of road.py (omega, antiphase, amplitude), exactly today's formula;
kind 1: a sampled track of track.py (row of the table tz/ts on the grid dx, scale, speed,
wheelbase). BumpTrain.kernel_args and TrackRoad.kernel_args build it.

`wheel_inputs` / `wheel_accelerations` evaluate both and pick per row (the numpy path, where
`select` is np.where); the compiled kernels use `wheel_inputs_one` / `wheel_accelerations_one`,
which branch on a scenario's kind and evaluate only its own road."""
from __future__ import annotations

from typing import Protocol

from mr_halfcar_ros.elementwise import Elem, select
from mr_halfcar_ros.model.road import road_accelerations, road_inputs
from mr_halfcar_ros.model.track import track_accelerations, track_inputs

KIND_BUMPS, KIND_TRACK = 0, 1


class PlantRoad(Protocol):
    """What the plant needs of a road: the number of scenarios and the formulas' tuple."""

    @property
    def n(self) -> int: ...

    @property
    def kernel_args(self) -> tuple: ...


def wheel_inputs(t: float, r: tuple) -> tuple[Elem, Elem, Elem, Elem]:
    """(z_rf, v_rf, z_rr, v_rr) at time t, rows of scenarios of either kind."""
    kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx = r
    bump = road_inputs(t, omega, antiphase, amplitude)
    track = track_inputs(t, row, scale, speed, wheelbase, tz, ts, dx)
    on = kind == KIND_BUMPS
    return (select(on, bump[0], track[0]), select(on, bump[1], track[1]),
            select(on, bump[2], track[2]), select(on, bump[3], track[3]))


def wheel_accelerations(t: float, r: tuple) -> tuple[Elem, Elem]:
    """(a_rf, a_rr) at time t, rows of scenarios of either kind."""
    kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx = r
    bump = road_accelerations(t, omega, antiphase, amplitude)
    track = track_accelerations(t, row, scale, speed, wheelbase, tz, ts, dx)
    on = kind == KIND_BUMPS
    return select(on, bump[0], track[0]), select(on, bump[1], track[1])


def wheel_inputs_one(t: float, r: tuple) -> tuple[float, float, float, float]:
    """wheel_inputs for one scenario (scalars): only its own road's formula runs."""
    kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx = r
    if kind == KIND_BUMPS:
        return road_inputs(t, omega, antiphase, amplitude)
    return track_inputs(t, row, scale, speed, wheelbase, tz, ts, dx)


def wheel_accelerations_one(t: float, r: tuple) -> tuple[float, float]:
    """wheel_accelerations for one scenario (scalars)."""
    kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx = r
    if kind == KIND_BUMPS:
        return road_accelerations(t, omega, antiphase, amplitude)
    return track_accelerations(t, row, scale, speed, wheelbase, tz, ts, dx)
