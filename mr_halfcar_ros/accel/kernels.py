"""The per-sample arithmetic compiled by numba: the SAME functions that the numpy path runs on
rows of N scenarios, each compiled with its helpers rebound to their compiled versions; the
kernels just loop over scenarios. Plant: half_car_rhs, rk4_step, sample_signals (halfcar.py) with
the damper and road formulas (road.py's bump train and track.py's sampled tracks, picked per
scenario by roads.py, evaluated once per step at all of RK4's times before the substeps).
Controller: the plausibility check (safety.py), the estimator
(estimator.py), the FxLMS filter and its secondary path (fxlms.py), the inverse tanh model
(damper.py). One scenario's numbers do not depend on how many run beside it.

Compiled code is cached on disk under a directory keyed by a hash of the compiled formulas'
source and of the compiled loops' files (`_cache_dir`), so an edit to any of them recompiles
instead of reusing stale code, and an edit to anything else does not. The formulas' own
`select` is np.where (elementwise.py); each is compiled here as a copy (`_rebind`) whose
`select` is the scalar branch below: no module's globals are changed."""
from __future__ import annotations

import hashlib
import inspect
import os
import types
from pathlib import Path

# numba's OpenMP threads: idle threads sleep instead of spinning (unless the user chose). With
# GNU OpenMP's default, the spinning threads of every short parallel region take the CPU the
# working thread needs as soon as another process is busy on the machine: a 370-scenario sweep
# took 66 s on 2 threads against 7.6 s on one with one other CPU-bound process beside it, and
# 6.7 s with passive waiting (BENCHMARKS.md). Read by libgomp when numba first loads its
# OpenMP pool, which is after this import.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import numba  # noqa: E402
import numpy as np  # noqa: E402

from mr_halfcar_ros.control import estimator, fxlms, laws, safety
from mr_halfcar_ros.entry import compiled_entry
from mr_halfcar_ros.model import damper, halfcar, road, roads, track
from mr_halfcar_ros.signals import Estimates

# The formulas compiled here, by module: the compiled cache is keyed by their source (and this
# file's), so an edit elsewhere in those modules (a class, a docstring) keeps the cache.
_FORMULAS = (
    (damper, ("cubic", "bouc_wen_force", "bouc_wen_hysteresis_rate", "inverse_tanh")),
    (road, ("road_inputs", "road_accelerations")),
    (track, ("as_index", "hermite_at", "track_inputs", "track_accelerations")),
    (roads, ("wheel_inputs_one", "wheel_accelerations_one", "wheel_points_one")),
    (halfcar, ("PlantConstants", "half_car_rhs", "rk4_times", "rk4_step", "sample_signals")),
    (safety, ("readings_plausible", "safe_current")),
    (estimator, ("EstimatorConstants", "estimator_update", "estimates_of")),
    (fxlms, ("state_space_step", "fir_output", "fxlms_update")),
    (laws, ("skyhook_forces", "skyhook2d_forces")),
)

# the Estimates fields law_currents_one reads, by their place in the estimator's `est` rows
_EST = tuple(Estimates.names().index(n) for n in ("v_s", "w_s", "v_sf", "v_sr", "v_uf",
                                                   "z_mr_f", "z_mr_r", "v_mr_f", "v_mr_r"))
_V_S, _W_S, _V_SF, _V_SR, _V_UF, _Z_F, _Z_R, _V_F, _V_R = _EST


_LOOP_FILES = ("rows.py", "closed_loop.py")     # compiled code that calls across files


def _cache_dir() -> str:
    """numba's cache directory for this source: <base>/<hash of the compiled formulas' source,
    of the constants they read as globals, of this file and of the compiled loops' files>.
    numba itself also checks each defining file's time stamp, so an edit to such a file
    recompiles its functions alone."""
    here = Path(__file__)
    digest = hashlib.sha256(here.read_bytes())
    # the compiled loops' files: numba checks the stamp of the file that defines a function,
    # not those of the functions it calls, so closed_loop.py's cached kernels would keep an
    # old rows.py's period_rows
    for name in _LOOP_FILES:
        digest.update((here.parent / name).read_bytes())
    for module, names in _FORMULAS:
        for name in names:
            digest.update(inspect.getsource(getattr(module, name)).encode())
    digest.update(repr((halfcar.N_STATE, halfcar.N_TRUTH, halfcar.N_READINGS,
                        halfcar.TRUTH_INDEX, roads.KIND_BUMPS, _EST, laws.LAW_SKYHOOK,
                        laws.LAW_SKYHOOK2D, laws.LAW_PASSIVE, laws.LAW_FXLMS)).encode())
    base = os.environ.get("MR_HALFCAR_NUMBA_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "mr_halfcar_ros", "numba")
    return os.path.join(base, digest.hexdigest()[:16])


# read by the cache locator at decoration time (numba.config makes its settings at import time,
# from the environment, so its type information does not list them)
numba.config.CACHE_DIR = _cache_dir()  # type: ignore[attr-defined]
_jit = numba.njit(cache=True)
_jit_parallel = numba.njit(cache=True, parallel=True)
# The per-scenario formulas and the row loops that call them allocate nothing: they are compiled
# without numba's reference counting (_nrt=False). With it, every array argument, view (x[j]) and
# tuple holding an array (the road's table) costs an atomic incref/decref pair per call, per
# scenario: in the serial loops that was ~45 % of the plant's time (perf), and 2.5x for sample
# (the parallel chunks escaped it: numba hands their arrays to the threads without a meminfo).
# Callers keep their references while a leaf runs, so nothing is freed under it.
_leaf = numba.njit(cache=True, _nrt=False)  # type: ignore[call-overload]  # (not in the stubs)

# Large batches run the plant kernels in chunks of scenarios on numba's threads (NUMBA_NUM_THREADS,
# default: one per core); each scenario's arithmetic is the same either way, so are its numbers.
# Small batches and the nodes' single scenario stay on the calling thread.
MIN_CHUNK = 128


def _n_chunks(n: int) -> int:
    if n < 2 * MIN_CHUNK:        # the nodes' single scenario: no call into numba's thread pool
        return 1
    return max(1, min(numba.get_num_threads(), n // MIN_CHUNK))


@_jit
def _chunk(n, n_chunks, c):
    return c * n // n_chunks, (c + 1) * n // n_chunks


def _rebind(fn, **names):
    """A copy of `fn` whose global names in `names` refer to compiled functions."""
    return types.FunctionType(fn.__code__, dict(fn.__globals__) | names, fn.__name__,
                              fn.__defaults__, fn.__closure__)


cubic = _leaf(damper.cubic)
bouc_wen_force = _leaf(damper.bouc_wen_force)
bouc_wen_hysteresis_rate = _leaf(damper.bouc_wen_hysteresis_rate)
road_inputs = _leaf(road.road_inputs)
road_accelerations = _leaf(road.road_accelerations)


@_leaf
def select(cond, a, b):
    return a if cond else b


@_leaf
def as_index(u):
    return int(u)


hermite_at = _leaf(_rebind(track.hermite_at, select=select, as_index=as_index))
track_inputs = _leaf(_rebind(track.track_inputs, hermite_at=hermite_at))
track_accelerations = _leaf(_rebind(track.track_accelerations, hermite_at=hermite_at))
wheel_inputs = _leaf(_rebind(roads.wheel_inputs_one, road_inputs=road_inputs,
                            track_inputs=track_inputs))
wheel_accelerations = _leaf(_rebind(roads.wheel_accelerations_one,
                                   road_accelerations=road_accelerations,
                                   track_accelerations=track_accelerations))
wheel_points = _leaf(_rebind(roads.wheel_points_one, road_inputs=road_inputs,
                            track_inputs=track_inputs))
half_car_rhs = _leaf(_rebind(halfcar.half_car_rhs, bouc_wen_force=bouc_wen_force,
                            bouc_wen_hysteresis_rate=bouc_wen_hysteresis_rate))
rk4_times = _leaf(halfcar.rk4_times)
rk4_step = _leaf(_rebind(halfcar.rk4_step, half_car_rhs=half_car_rhs))
sample_signals = _leaf(_rebind(halfcar.sample_signals, half_car_rhs=half_car_rhs))


@_leaf
def _one(road, j):
    """Scenario j's road (model/roads.py) from the rows of all scenarios. A leaf returning
    arrays without a reference: call it from leaves (or Python) only, never from a function
    with reference counting, which would release references it was never given."""
    kind, omega, antiphase, amplitude, row, scale, speed, wheelbase, tz, ts, dx = road
    return (kind[j], omega[j], antiphase[j], amplitude, row[j], scale[j], speed[j], wheelbase,
            tz, ts, dx)


@_jit
def _step_work(t, dt, substeps, n_state):
    """A step's work arrays: the road's evaluation times (halfcar.rk4_times), one scenario's
    road at those times (roads.wheel_points) and RK4's k1..k4, tmp."""
    times = np.empty(2 * substeps + 1)
    rk4_times(t, dt, substeps, times)
    return times, np.empty((times.shape[0], 4)), np.empty((5, n_state))


@_leaf
def _step_rows(out, a, b, times, dt, substeps, road, currents, polys, P, w, k):
    """Rows a..b of `out` (the states) from times[0] to times[0] + dt, in place; w, k: work
    arrays (_step_work)."""
    alpha_poly = (polys[0, 0], polys[0, 1], polys[0, 2], polys[0, 3])
    c_poly = (polys[1, 0], polys[1, 1], polys[1, 2], polys[1, 3])
    for j in range(a, b):
        i_f, i_r = currents[j, 0], currents[j, 1]
        wheel_points(times, _one(road, j), w)
        rk4_step(out[j], dt, substeps, w, cubic(i_f, alpha_poly), cubic(i_f, c_poly),
                 cubic(i_r, alpha_poly), cubic(i_r, c_poly), P, k[0], k[1], k[2], k[3], k[4])


@_jit
def _step_loop(x, t, dt, substeps, road, currents, polys, P):
    out = x.copy()
    times, w, k = _step_work(t, dt, substeps, x.shape[1])
    _step_rows(out, 0, x.shape[0], times, dt, substeps, road, currents, polys, P, w, k)
    return out


@_jit_parallel
def _step_chunks(x, t, dt, substeps, road, currents, polys, P, n_chunks):
    out = x.copy()
    for c in numba.prange(n_chunks):
        a, b = _chunk(x.shape[0], n_chunks, c)
        times, w, k = _step_work(t, dt, substeps, x.shape[1])
        _step_rows(out, a, b, times, dt, substeps, road, currents, polys, P, w, k)
    return out


def step(x, t, dt, substeps, road, currents, polys, P):
    """HalfCarModel.step for all scenarios: RK4 from t to t + dt, currents (N, 2) held, on the
    road tuple of model/roads.py; polys (2, 4) = the Bouc-Wen coefficient polynomials
    alpha_poly, c_poly of eq. 5."""
    n_chunks = _n_chunks(x.shape[0])
    if n_chunks > 1:
        return _step_chunks(x, float(t), dt, substeps, road, currents, polys, P, n_chunks)
    return _step_loop(x, float(t), dt, substeps, road, currents, polys, P)


@_leaf
def _sample_rows(x, a, b, t, road, currents, P, g, truth, clean, ds):
    for j in range(a, b):
        r = _one(road, j)
        z_rf, v_rf, z_rr, v_rr = wheel_inputs(t, r)
        a_rf, a_rr = wheel_accelerations(t, r)
        sample_signals(x[j], z_rf, v_rf, z_rr, v_rr, a_rf, a_rr, currents[j, 0], currents[j, 1],
                       P, g, ds, truth[j], clean[j])


@_jit
def _sample_loop(x, t, road, currents, P, g):
    truth = np.empty((x.shape[0], halfcar.N_TRUTH))
    clean = np.empty((x.shape[0], halfcar.N_READINGS))
    _sample_rows(x, 0, x.shape[0], t, road, currents, P, g, truth, clean, np.empty(x.shape[1]))
    return truth, clean


@_jit_parallel
def _sample_chunks(x, t, road, currents, P, g, n_chunks):
    truth = np.empty((x.shape[0], halfcar.N_TRUTH))
    clean = np.empty((x.shape[0], halfcar.N_READINGS))
    for c in numba.prange(n_chunks):
        a, b = _chunk(x.shape[0], n_chunks, c)
        _sample_rows(x, a, b, t, road, currents, P, g, truth, clean, np.empty(x.shape[1]))
    return truth, clean


def sample(x, t, road, currents, P, g):
    """HalfCarModel.sample for all scenarios: truth (N, 24) and clean readings (N, 7)."""
    n_chunks = _n_chunks(x.shape[0])
    if n_chunks > 1:
        return _sample_chunks(x, float(t), road, currents, P, g, n_chunks)
    return _sample_loop(x, float(t), road, currents, P, g)


@_jit
def _step_sample_into(x, t, dt, substeps, road, currents, polys, P, g, t_next, out, truth,
                      clean):
    """_step_loop from t into `out`, then _sample_loop of the new state at t_next into `truth`
    and `clean`, the same currents held: a plant period and the sample that follows it in one
    call, with the caller's arrays (out must not be x): no arrays to make and hand back to
    Python (boxing the three cost about a third of the period's RK4). t_next is the next sample's
    time exactly as its caller would pass it to `sample` ((k + 1) dt for PlantSimulator,
    which need not be the float t + dt). The numbers of _step_loop then _sample_loop."""
    out[:] = x
    times, w, k = _step_work(t, dt, substeps, x.shape[1])
    _step_rows(out, 0, x.shape[0], times, dt, substeps, road, currents, polys, P, w, k)
    _sample_rows(out, 0, x.shape[0], t_next, road, currents, P, g, truth, clean,
                 np.empty(x.shape[1]))


def pinned_plant(x, t, dt, substeps, road, currents, polys, P, g):
    """`step`, `sample` and a step followed by its sample as the compiled entry points
    (entry.py) of their one-chunk loops for the types of these arguments, called as `step(x, t,
    dt, substeps, road, currents, polys, P)`, `sample(x, t, road, currents, P, g)` and
    `step_sample(x, t, dt, substeps, road, currents, polys, P, g, t_next, out, truth, clean)`
    (_step_sample_into) with the times floats: the same machine code without numba's type
    dispatch. None for a batch that runs in chunks on numba's threads."""
    if _n_chunks(x.shape[0]) > 1:
        return None
    t = float(t)
    return (compiled_entry(_step_loop, (x, t, dt, substeps, road, currents, polys, P)),
            compiled_entry(_sample_loop, (x, t, road, currents, P, g)),
            compiled_entry(_step_sample_into,
                           (x, t, dt, substeps, road, currents, polys, P, g, t + dt, x,
                            np.empty((x.shape[0], halfcar.N_TRUTH)),
                            np.empty((x.shape[0], halfcar.N_READINGS)))))


# ------------------------------------------------------------------------------ controller
readings_plausible = _leaf(safety.readings_plausible)
safe_current = _leaf(safety.safe_current)
estimator_update = _leaf(_rebind(estimator.estimator_update, select=select))
estimates_of = _leaf(estimator.estimates_of)
state_space_step = _leaf(fxlms.state_space_step)
fir_output = _leaf(fxlms.fir_output)
fxlms_update = _leaf(fxlms.fxlms_update)
inverse_tanh = _leaf(_rebind(damper.inverse_tanh, select=select))


@_jit
def estimator_step(state, est, m, C):
    """VelocityEstimator.update for all scenarios: plausibility, update, estimates; -> valid."""
    valid = np.empty(state.shape[0], dtype=np.bool_)
    estimator_step_into(state, est, m, C, valid)
    return valid


@_jit
def estimator_step_into(state, est, m, C, valid):
    """estimator_step into the caller's (N,) bool buffer `valid`: no array to make and hand back
    to Python (VelocityEstimator.update_checked)."""
    for j in range(state.shape[0]):
        valid[j] = readings_plausible(m[j], C.a_max, C.w_max, C.z_max)
        estimator_update(state[j], m[j], valid[j], C)
        estimates_of(state[j], C, est[j])


@_jit
def state_space_steps(x, A, B, C, D, u):
    """StateSpaceFilter.step for all channels (the secondary path of eq. 19)."""
    y = np.empty(x.shape[0])
    work = np.empty(x.shape[1])
    for j in range(x.shape[0]):
        y[j] = state_space_step(x[j], A, B, C, D, u[j], work)
    return y


@_jit
def fir_outputs(h, u_buf, r_buf, u, r):
    """FxLMS.output for all channels: y = h' u (eq. 19)."""
    y = np.empty(h.shape[0])
    for j in range(h.shape[0]):
        y[j] = fir_output(h[j], u_buf[j], r_buf[j], u[j], r[j])
    return y


@_jit
def fxlms_updates(h, r_buf, e, mu, leakage, zeta, limit):
    """FxLMS.update for all channels (eq. 19); -> which filters are still sane."""
    ok = np.empty(h.shape[0], dtype=np.bool_)
    for j in range(h.shape[0]):
        ok[j] = fxlms_update(h[j], r_buf[j], e[j], mu, leakage, zeta, limit)
    return ok


skyhook_forces = _leaf(laws.skyhook_forces)
skyhook2d_forces = _leaf(laws.skyhook2d_forces)


@_jit
def law_currents_one(est, law, gains, th, i_max):
    """Controller.step of a linear law (laws.py compiled_step: formula `law`, four `gains`) for
    scenario 0 of the estimator's rows `est` (Estimates order): its forces, then eq. 7 as
    inverse_tanh_currents; (1, 2) currents, the numbers of the law's own step."""
    e = est[0]
    if law == laws.LAW_SKYHOOK:
        F_f, F_r = skyhook_forces(gains[0], gains[1], e[_V_SF], e[_V_SR])
    else:
        F_f, F_r = skyhook2d_forces(gains[0], gains[1], gains[2], gains[3], e[_V_S], e[_W_S])
    a0, a1, beta, gamma, c, k = th
    out = np.empty((1, 2))
    out[0, 0] = inverse_tanh(F_f, e[_Z_F], e[_V_F], a0, a1, beta, gamma, c, k, i_max)
    out[0, 1] = inverse_tanh(F_r, e[_Z_R], e[_V_R], a0, a1, beta, gamma, c, k, i_max)
    return out


@_jit
def fxlms_currents_one(est, g_f, c_avg, h, u_buf, r_buf, x, A, B, C, D, mu, leakage, zeta, limit,
                       th, i_max):
    """MixedFxLMS.step for scenario 0 (laws.py compiled_step): the front Skyhook force, the rear
    FIR output on v_uf (its reference through the secondary path) plus F_avg, one FxLMS update
    on w_s (eq. 19), then eq. 7; the same calls in the same order as the law's desired_forces
    and FxLMS on the kernels above. Returns the (1, 2) currents and whether the filter is sane."""
    e = est[0]
    F_f = -g_f * e[_V_SF]
    r = state_space_step(x[0], A, B, C, D, e[_V_UF], np.empty(x.shape[1]))
    F_r = fir_output(h[0], u_buf[0], r_buf[0], e[_V_UF], r) - c_avg * e[_V_R]
    ok = fxlms_update(h[0], r_buf[0], e[_W_S], mu, leakage, zeta, limit)
    a0, a1, beta, gamma, c, k = th
    out = np.empty((1, 2))
    out[0, 0] = inverse_tanh(F_f, e[_Z_F], e[_V_F], a0, a1, beta, gamma, c, k, i_max)
    out[0, 1] = inverse_tanh(F_r, e[_Z_R], e[_V_R], a0, a1, beta, gamma, c, k, i_max)
    return out, ok


@_jit
def inverse_tanh_currents(F_f, F_r, z_f, z_r, v_f, v_r, th, i_max):
    """Controller.step's currents for all scenarios: (N, 2) currents of eq. 7; th = (alpha0,
    alpha1, beta, gamma, c, k) of the tanh model."""
    out = np.empty((F_f.shape[0], 2))
    a0, a1, beta, gamma, c, k = th
    for j in range(F_f.shape[0]):
        out[j, 0] = inverse_tanh(F_f[j], z_f[j], v_f[j], a0, a1, beta, gamma, c, k, i_max)
        out[j, 1] = inverse_tanh(F_r[j], z_r[j], v_r[j], a0, a1, beta, gamma, c, k, i_max)
    return out
