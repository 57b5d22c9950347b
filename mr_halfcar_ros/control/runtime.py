"""The embedded controller's loop, shared by the controller node and the batch engine: the
velocity estimator at every plant sample, the control law at every control instant, and the
safety checks around both."""
from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

import numpy as np

from mr_halfcar_ros.control.estimator import VelocityEstimator
from mr_halfcar_ros.control.registry import make_controller
from mr_halfcar_ros.control.safety import safe_currents
from mr_halfcar_ros.params import ControllerParams, ModelParams
from mr_halfcar_ros.signals import Estimates, GroundTruth, SensorReadings

# where each Estimates field is in a GroundTruth row (ideal_sensing reads the true states)
ESTIMATES_IN_TRUTH = [GroundTruth.names().index(n) for n in Estimates.names()]


class ControllerRuntime:
    """The embedded controller's loop: at every plant sample it updates the velocity estimator;
    at every control instant (each `control_every`-th sample) it runs the control law.

    Safety (safety.py): an implausible sample is rejected per scenario (counted in `rejected`,
    the estimator holds its last good state); every command is finite and in [0, i_max] (a
    non-finite one becomes cp.failsafe_current, counted in `unsafe_outputs`); a scenario whose
    samples were all rejected for longer than cp.sensor_timeout is blind and gets the fail-safe
    current (`blind_commands`); a diverged FxLMS filter is reset (MixedFxLMS.weight_resets).
    None of it changes a fault-free run. `kernels`: the compiled kernels (accel.backend), or None
    for the numpy path; accel.backend.make_runtime chooses them by name.

    `contain` (the controller node; off in the batch engine, where a failing law is a failing
    run): a law call that raises gives cp.failsafe_current on every scenario instead, counted in
    `law_failures`, with `law_error` the traceback text of the latest failure (None once the law
    works again); every law call is timed, `slow_calls` counting the calls longer than the
    control period and `call_max_ns` the longest."""

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int,
                 kernels: ModuleType | None = None, contain: bool = False) -> None:
        self.mp, self.n, self.kernels = mp, n, kernels
        self.backend = "numba" if kernels is not None else "numpy"
        self.control_every = mp.timing.control_every
        self.estimator = VelocityEstimator(mp, cp, n, kernels)
        self.cp = cp
        self.controller = make_controller(cp, mp, n, kernels=kernels)
        self.i_max = mp.bouc_wen.i_max
        self.rejected = 0                     # scenario-samples rejected as implausible
        self.bad_run = np.zeros(n, dtype=np.int64)   # consecutive rejected samples per scenario
        self.blind_commands = 0               # commands replaced by the fail-safe current
        self.unsafe_outputs = 0               # commands that were not finite or out of range
        self.contain = contain
        self.law_failures = 0
        self.law_error: str | None = None
        self.slow_calls = 0
        self.call_max_ns = 0
        self.period_ns = int(round(1e9 / mp.timing.control_rate_hz))
        self._row = np.zeros((1, 7)) if n == 1 else None     # on_values: one scenario only
        self._law_one = self._compiled_law()

    @property
    def weight_resets(self) -> int:
        return getattr(self.controller, "weight_resets", 0)

    def set_params(self, cp: ControllerParams) -> None:
        """Takes effect at the next control instant (see make_controller for adaptive state)."""
        self.estimator.set_params(cp)
        self.controller = make_controller(cp, self.mp, self.n, previous=self.controller,
                                          kernels=self.kernels)
        self.cp = cp
        self._law_one = self._compiled_law()

    def _compiled_law(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """The law's compiled one-scenario step (Controller.compiled_step) where there is one:
        on_values then computes a command in one compiled call, the same numbers as `step`
        (test_controller_fast_paths.py)."""
        return self.controller.compiled_step() if self.n == 1 else None

    def reset(self) -> None:
        """A new segment: estimator and adaptive state from rest."""
        self.estimator.reset()
        self.controller.reset()

    def on_sample(self, k: int, readings: SensorReadings | np.ndarray | None,
                  truth: GroundTruth | None = None) -> np.ndarray | None:
        """Sample k of the segment (readings: the record or (N, 7) in its field order); returns
        currents (N, 2) at control instants, else None."""
        if self.cp.ideal_sensing:
            if truth is None:
                raise ValueError("ideal_sensing needs the ground truth")
            if k % self.control_every:
                return None
            return self.command(Estimates.from_truth(truth))
        if readings is None:
            raise ValueError("the velocity estimator needs the sensor readings")
        self.update_estimates(readings)
        if k % self.control_every:
            return None
        return self.command(self.estimator.estimates)

    def on_values(self, k: int, values: Sequence[float]) -> np.ndarray | None:
        """on_sample for one scenario (N = 1, sensor-based) from its 7 readings as floats
        (SensorReadings field order): the same numbers, without building an array per sample
        (the controller node's path)."""
        row = self._row
        if row is None:
            raise ValueError(f"on_values is for one scenario, this runtime has {self.n}")
        row[0] = values
        self._count_valid(self.estimator.update_checked(row))
        if k % self.control_every:
            return None
        law_one = self._law_one
        if law_one is None:
            return self.command(self.estimator.estimates)
        est = self.estimator.est
        return self._guarded(self._contained(law_one, est) if self.contain else law_one(est))

    def on_truth_values(self, k: int, values: Sequence[float]) -> np.ndarray | None:
        """on_sample with ideal_sensing for one scenario from its ground truth row as floats
        (GroundTruth field order): the same numbers, without a GroundTruth per sample."""
        if k % self.control_every:
            return None
        est = np.array(values, dtype=float)[ESTIMATES_IN_TRUTH, None]     # (10, 1)
        return self.command(Estimates(*est))

    def update_estimates(self, readings: SensorReadings | np.ndarray) -> None:
        """The estimator's part of a sample (each one, control instant or not); rejected samples
        are counted and timed (`blind`)."""
        self._count_valid(self.estimator.update(readings))

    def _count_valid(self, valid: np.ndarray) -> None:
        if valid[0] if self.n == 1 else valid.all():
            if self.rejected:
                self.bad_run[:] = 0
        else:
            self.rejected += int((~valid).sum())
            self.bad_run = np.where(valid, 0, self.bad_run + 1)

    def command(self, est: Estimates) -> np.ndarray:
        """The control law on `est`, through the output guard (safety.safe_currents)."""
        step = self.controller.step
        return self._guarded(self._contained(step, est) if self.contain else step(est))

    def _guarded(self, out: np.ndarray) -> np.ndarray:
        """The law's currents through the output guard and the blind check."""
        # as safe_currents sees it: an array numba made has a dtype equal to numpy's float64
        # but not the same object, and np.asarray gives a view of it, not itself
        out = np.asarray(out, dtype=float)
        safe = safe_currents(out, self.i_max, self.cp.failsafe_current)
        if safe is not out:
            self.unsafe_outputs += int(np.sum(~((out >= 0.0) & (out <= self.i_max))))
        if self.rejected:
            blind = self.blind
            if blind.any():               # only rejected samples for sensor_timeout: blind
                safe = np.where(blind[:, None], self.cp.failsafe_current, safe)
                self.blind_commands += int(blind.sum())
        return safe

    def _contained(self, law: Callable[[Any], np.ndarray], arg: Any) -> np.ndarray:
        """law(arg) (the law's step on an Estimates, or its compiled step on the estimator's
        row), timed; one that raises or returns another shape than (N, 2) gives the fail-safe
        current, counted, with its traceback in law_error."""
        t0 = time.perf_counter_ns()
        try:
            out = np.asarray(law(arg), dtype=float)
            if out.shape != (self.n, 2):
                raise ValueError(f"{type(self.controller).__name__} returned shape {out.shape}, "
                                 f"expected ({self.n}, 2)")
            self.law_error = None
        except Exception:
            self.law_failures += 1
            self.law_error = traceback.format_exc()
            out = np.full((self.n, 2), self.cp.failsafe_current)
        dt = time.perf_counter_ns() - t0
        self.call_max_ns = max(self.call_max_ns, dt)
        if dt > self.period_ns:
            self.slow_calls += 1
        return out

    @property
    def blind(self) -> np.ndarray:
        """(N,) bool: every sample of the last `sensor_timeout` s was rejected; the estimates are
        stale and the commands are the fail-safe current until a good sample comes."""
        return self.bad_run * self.mp.timing.dt > self.cp.sensor_timeout

