"""Compile every numba kernel the package runs into the on-disk cache, so that the first sweep
and the first node start on a fresh machine are as fast as later ones:

    python -m mr_halfcar_ros.offline.precompile      # scripts/setup_env runs it

Here in offline/ because the batch engine's pipelined loop (offline/pipeline.py, its kernels in
accel/rows.py) is among them. The cache is keyed by the source of the compiled formulas
(accel/kernels.py), so this is needed once per source version; a run that finds everything
cached takes well under a second.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from mr_halfcar_ros.accel.backend import make_plant, make_runtime, warm_up
from mr_halfcar_ros.model.road import BumpTrain
from mr_halfcar_ros.params import load_controller_params, load_model_params


def precompile() -> float:
    """Run each kernel once in each form it is used in; returns the wall time, s."""
    from mr_halfcar_ros.accel import kernels

    t0 = time.perf_counter()
    mp = load_model_params()
    # the plant of one scenario (the node's, and small batches) and of a batch large enough to
    # run in chunks on numba's threads
    for n in (1, 2 * kernels.MIN_CHUNK):
        plant = make_plant(mp, BumpTrain([2.0] * n, [False] * n, mp.road.amplitude),
                           backend="numba")
        for _ in range(2):
            plant.sample_arrays()
            plant.apply_currents(np.zeros((n, 2)))
            plant.advance()
    # every controller kernel, for one scenario (the node) and for rows of several (a batch
    # hands the laws column views, which numba compiles apart from contiguous arrays)
    cp = load_controller_params()
    warm_up(mp, cp, backend="numba")
    runtime = make_runtime(cp.replace(algorithm="mixed_fxlms", ideal_sensing=False), mp, 2,
                           backend="numba")
    at_rest = np.zeros((2, 7))
    at_rest[:, [0, 1, 3, 4]] = mp.vehicle.g
    for k in range(mp.timing.control_every + 1):
        runtime.on_sample(k, at_rest)
    # the batch engine's compiled closed loop (the built-in laws' sweeps) and its pipelined
    # loop (plug-in laws, replays: two groups of 2 x MIN_CHUNK scenarios, split in two, rows
    # shared with the worker thread where numba has two threads), a few samples, a trace
    from mr_halfcar_ros.offline.batch import run_batch, sweep_scenarios
    freqs = np.linspace(1.0, 10.0, kernels.MIN_CHUNK)
    scenarios = sweep_scenarios([cp.replace(algorithm="skyhook", ideal_sensing=False),
                                 cp.replace(algorithm="mixed_fxlms", ideal_sensing=False)],
                                ["in"], freqs)
    for loop in ("compiled", "pipelined"):
        run_batch(scenarios, mp, dwell=0.006, eval_window=0.002, record=("z_s",), loop=loop)
    return time.perf_counter() - t0


def main() -> int:
    try:
        seconds = precompile()
    except Exception as exc:      # a broken numba install: report it, do not fail the set-up
        print(f"precompile: the numba kernels could not be compiled: {exc}", file=sys.stderr)
        return 1
    print(f"precompile: numba kernels ready in {seconds:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
