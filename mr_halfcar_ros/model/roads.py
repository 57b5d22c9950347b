"""The road of the plant, one per scenario: the plant's formulas (halfcar.rk4_step,
sample_signals) read it as one tuple `r` of per-scenario rows (or, in the compiled kernels, one
scenario's scalars):

    r = (kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx)

kind 0: the bump train of road.py (omega, antiphase, amplitude), exactly today's formula;
kind 1: a sampled track of track.py (row of the table tz/ts on the grid dx, scale, speed,
wheelbase). BumpTrain.kernel_args and TrackRoad.kernel_args build it.

`wheel_inputs` / `wheel_accelerations` evaluate both and pick per row (the numpy path, where
`select` is np.where); the compiled kernels use `wheel_inputs_one` / `wheel_accelerations_one`,
which branch on a scenario's kind and evaluate only its own road.

The integrator reads the road at all its evaluation times of a step at once, before the RK4
substeps (`wheel_points`, `wheel_points_one`: one branch on the kind per scenario and step, not
per evaluation): the derivative itself never sees the road tuple."""
from __future__ import annotations

from typing import Protocol

import numpy as np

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


def wheel_points(times: np.ndarray, r: tuple, out: np.ndarray) -> None:
    """out[m] = (z_rf, v_rf, z_rr, v_rr) at times[m] (halfcar.rk4_times), rows of scenarios of
    either kind: out is (len(times), 4, N)."""
    for m in range(times.shape[0]):
        out[m, 0], out[m, 1], out[m, 2], out[m, 3] = wheel_inputs(times[m], r)


def wheel_points_one(times: np.ndarray, r: tuple, out: np.ndarray) -> None:
    """wheel_points for one scenario (scalars; out is (len(times), 4)): one branch on its kind,
    then only its own road's formula, at each time."""
    kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx = r
    if kind == KIND_BUMPS:
        for m in range(times.shape[0]):
            out[m, 0], out[m, 1], out[m, 2], out[m, 3] = road_inputs(times[m], omega, antiphase,
                                                                     amplitude)
    else:
        for m in range(times.shape[0]):
            out[m, 0], out[m, 1], out[m, 2], out[m, 3] = track_inputs(
                times[m], row, scale, speed, wheelbase, tz, ts, dx)
