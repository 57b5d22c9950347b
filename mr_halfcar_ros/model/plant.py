"""One plant period at a time for N scenarios: the loop body shared by the plant node and the
batch engine, so that both run the very same arithmetic in the very same order."""
from __future__ import annotations

from types import ModuleType

import numpy as np

from mr_halfcar_ros.model.halfcar import N_READINGS, N_STATE, N_TRUTH, HalfCarModel
from mr_halfcar_ros.model.roads import PlantRoad
from mr_halfcar_ros.model.sensors import SensorModel
from mr_halfcar_ros.params import ModelParams
from mr_halfcar_ros.signals import GroundTruth, SensorReadings


class PlantSimulator:
    """Half car + road (the bump train or tracks, model/roads.py) + sensors. Per plant period k
    (t = k dt since the segment started):
    `sample()` gives the sensors' readings and the truth at t, `apply_currents()` sets the
    zero-order-held command, `advance()` integrates to t + dt. `kernels`: as for HalfCarModel
    (accel.backend.make_plant chooses them by name).

    `reuse_outputs`: advance() writes the state and the next sample into two sets of the
    simulator's own buffers, taking turns, instead of new arrays (where the compiled step and
    sample apply: one scenario or one chunk), about 1.3 us less a period. Then `x`, the arrays
    `sample_arrays()` returns and the records of `sample()` are overwritten by the second
    advance() after: for a caller that uses each sample before the next period (the plant
    node), not one that keeps them."""

    def __init__(self, params: ModelParams, road: PlantRoad,
                 scenario_ids: np.ndarray | None = None,
                 kernels: ModuleType | None = None, reuse_outputs: bool = False) -> None:
        self.params = params
        self.reuse_outputs = reuse_outputs
        self.model = HalfCarModel(params, kernels)
        self.n = road.n
        self.sensors = SensorModel(params, self.n, scenario_ids)
        self.dt = float(params.timing.dt)              # the types the compiled entries take
        self.substeps = int(params.timing.substeps)
        self.i_max = params.bouc_wen.i_max
        self.clipped = np.zeros(self.n, dtype=np.int64)     # commands outside [0, i_max] or NaN
        self._out: tuple = ()                   # reuse_outputs: two (x, truth, clean) buffers
        self.reset(road)

    def reset(self, road: PlantRoad | None = None) -> None:
        """Back to rest at the start of a (new) segment."""
        if road is not None:
            if road.n != self.n:
                raise ValueError("the number of scenarios cannot change on reset")
            self.road = road
        self.k = 0
        self.x = np.zeros((self.n, N_STATE))
        self.currents = np.zeros((self.n, 2))
        self.sensors.reset()
        self._next: tuple = (None, None, -1, None, None)   # advance's sample (x, currents, k)
        self._fused: tuple | None = None    # HalfCarModel.step_sample_entry; (): there is none

    @property
    def t(self) -> float:
        return self.k * self.dt

    def sample(self) -> tuple[SensorReadings, GroundTruth]:
        readings, truth = self.sample_arrays()
        return SensorReadings.from_matrix(readings), GroundTruth.from_matrix(truth)

    def sample_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """sample() as matrices: readings (N, 7) and truth (N, 24) in the records' field order.
        Called again at the same k they can be the same arrays (advance()'s sample; noise-free
        readings are the clean values' array itself): read them, do not write into them."""
        nx = self._next
        if nx[0] is self.x and nx[1] is self.currents and nx[2] == self.k:
            truth, clean = nx[3], nx[4]            # computed by advance() with these currents
        else:
            # the state and the held currents are this simulator's own (N, 12) and (N, 2)
            # C-contiguous float64 arrays (reset, advance and apply_currents make no others)
            truth, clean = self.model.sample(self.x, self.t, self.road, self.currents,
                                             own=True)
        return self.sensors.read(clean), truth

    def apply_currents(self, currents: np.ndarray) -> int:
        """Hold `currents` (N, 2), A, from now on; NaN keeps the previous command, values
        outside [0, i_max] are clipped. Returns how many entries were not usable as given."""
        currents = np.asarray(currents, dtype=float)
        if currents.shape != (self.n, 2):
            raise ValueError(f"currents of shape {currents.shape}; expected ({self.n}, 2)")
        if self.n == 1:                                 # the nodes' scenario: plain floats
            i_f, i_r = float(currents[0, 0]), float(currents[0, 1])
            usable = 0.0 <= i_f <= self.i_max and 0.0 <= i_r <= self.i_max
        else:
            usable = bool(np.all((currents >= 0.0) & (currents <= self.i_max)))
        if usable:                                      # (False for NaN either way)
            self.currents = currents.copy()
            return 0
        bad_nan = ~np.isfinite(currents)
        out_of_range = ~bad_nan & ((currents < 0.0) | (currents > self.i_max))
        n_bad = int(bad_nan.sum() + out_of_range.sum())
        if n_bad:
            self.clipped += (bad_nan | out_of_range).sum(axis=1)
            currents = np.where(bad_nan, self.currents, np.clip(currents, 0.0, self.i_max))
        self.currents = currents.copy()
        return n_bad

    def advance(self) -> None:
        """Integrate to t + dt. Where the kernels allow (one scenario or one chunk), the sample
        at t + dt comes out of the same compiled call; sample_arrays() uses it unless the
        currents have been set since (apply_currents makes a new array)."""
        k = self.k + 1
        f = self._fused
        if f is None:                # the first period of this road: look the entry up once
            f = self._fused = self.model.step_sample_entry(self.road, self.x,
                                                           self.currents) or ()
            if f and self.reuse_outputs and not self._out:
                self._out = (self._new_out(), self._new_out())
        if f:
            # x and the currents are this simulator's own (N, 12) and (N, 2) C-contiguous
            # float64 arrays (reset, the entry's outputs and apply_currents make no others);
            # the outputs are new arrays, or with reuse_outputs the buffers in turn, so that
            # this period's state is written next to the last one, not over it
            x, truth, clean = self._out[k & 1] if self._out else self._new_out()
            f[0](self.x, self.k * self.dt, self.dt, self.substeps, f[1], self.currents, f[2],
                 f[3], f[4], k * self.dt, x, truth, clean)
            self.x = x
            self._next = (x, self.currents, k, truth, clean)
        else:
            self.x = self.model.step(self.x, self.t, self.dt, self.substeps, self.road,
                                     self.currents, own=True)
        self.k = k

    def _new_out(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arrays for advance()'s state, truth and clean readings."""
        n = self.n
        return np.empty((n, N_STATE)), np.empty((n, N_TRUTH)), np.empty((n, N_READINGS))
