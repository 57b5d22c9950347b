"""The plant's equations compiled by numba: the SAME functions that halfcar.py runs on numpy
arrays (half_car_rhs, rk4_step, sample_signals, the damper and road formulas), each compiled
with its helpers rebound to their compiled versions; the kernels just loop over scenarios.

Compiled code is cached on disk under a directory keyed by a hash of the source files involved,
so an edit to any of them (not only to this file) recompiles instead of reusing stale code."""
from __future__ import annotations

import hashlib
import os
import types
from pathlib import Path

import numba
import numpy as np

from . import damper, halfcar, road

def _cache_dir() -> str:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in ("damper.py", "road.py", "halfcar.py", "kernels.py"):
        digest.update((here / name).read_bytes())
    base = os.environ.get("MR_HALFCAR_NUMBA_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "mr_halfcar_ros", "numba")
    return os.path.join(base, digest.hexdigest()[:16])


numba.config.CACHE_DIR = _cache_dir()          # read by the cache locator at decoration time
_jit = numba.njit(cache=True)


def _rebind(fn, **names):
    """A copy of `fn` whose global names in `names` refer to compiled functions."""
    return types.FunctionType(fn.__code__, dict(fn.__globals__) | names, fn.__name__,
                              fn.__defaults__, fn.__closure__)


bouc_wen_force = _jit(damper.bouc_wen_force)
bouc_wen_hysteresis_rate = _jit(damper.bouc_wen_hysteresis_rate)
road_inputs = _jit(road.road_inputs)
road_accelerations = _jit(road.road_accelerations)
half_car_rhs = _jit(_rebind(halfcar.half_car_rhs, bouc_wen_force=bouc_wen_force,
                            bouc_wen_hysteresis_rate=bouc_wen_hysteresis_rate))
rk4_step = _jit(_rebind(halfcar.rk4_step, road_inputs=road_inputs, half_car_rhs=half_car_rhs))
sample_signals = _jit(_rebind(halfcar.sample_signals, road_inputs=road_inputs,
                              road_accelerations=road_accelerations, half_car_rhs=half_car_rhs))


@_jit
def _step_loop(x, t, dt, substeps, omega, antiphase, amplitude, alpha_bw, c_bw, P):
    # One scenario after the other. (A numba prange over scenarios gave no speed-up on the
    # 2-core machines here: the per-scenario work arrays serialise on the allocator.)
    out = x.copy()
    n = x.shape[1]
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for j in range(x.shape[0]):
        rk4_step(out[j], t, dt, substeps, omega[j], antiphase[j], amplitude,
                 alpha_bw[j, 0], c_bw[j, 0], alpha_bw[j, 1], c_bw[j, 1], P, k1, k2, k3, k4, tmp)
    return out


def step(x, t, dt, substeps, omega, antiphase, amplitude, alpha_bw, c_bw, P):
    """HalfCarModel.step for all scenarios: RK4 from t to t + dt."""
    return _step_loop(x, float(t), dt, substeps, omega, antiphase, amplitude, alpha_bw, c_bw, P)


@_jit
def _sample_loop(x, t, omega, antiphase, amplitude, currents, P, g):
    truth = np.empty((x.shape[0], halfcar.N_TRUTH))
    clean = np.empty((x.shape[0], halfcar.N_READINGS))
    ds = np.empty(x.shape[1])
    for j in range(x.shape[0]):
        sample_signals(x[j], t, omega[j], antiphase[j], amplitude, currents[j, 0], currents[j, 1],
                       P, g, ds, truth[j], clean[j])
    return truth, clean


def sample(x, t, omega, antiphase, amplitude, currents, P, g):
    """HalfCarModel.sample for all scenarios: truth (N, 24) and clean readings (N, 7)."""
    return _sample_loop(x, float(t), omega, antiphase, amplitude, currents, P, g)
