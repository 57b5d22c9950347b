"""Which implementation runs the per-sample arithmetic, chosen per object as python-control
chooses a backend per call: the numba kernels (accel/kernels.py: the formulas of model/ and
control/ compiled per scenario) or plain numpy on rows of N scenarios (the reference path).

The model and control classes never import this module: they take `kernels` (the compiled
kernels, or None for numpy) as an argument. This module resolves a backend name to that
argument and builds the objects with it:

- `kernels_for(backend)`: "numba" (the kernels, or RuntimeError), "numpy" (None), "auto" (the
  kernels where numba imports, else None with one WARN in the log: a 1 kHz node is too slow on
  numpy, so the plant node refuses to run real time on it unless asked).
- `make_plant`, `make_runtime`: PlantSimulator and ControllerRuntime on that backend.
- `warm_up`: load (or compile) a one-scenario controller's kernels before its first sample.
"""
from __future__ import annotations

import logging
from types import ModuleType

import numpy as np

from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.model.plant import PlantSimulator
from mr_halfcar_ros.model.roads import PlantRoad
from mr_halfcar_ros.params import ControllerParams, ModelParams

BACKENDS = ("auto", "numba", "numpy")
_log = logging.getLogger("mr_halfcar_ros.accel")
_warned = False


def kernels_for(backend: str = "auto") -> ModuleType | None:
    """The compiled kernels for 'numba' (and for 'auto' where numba imports), else None."""
    global _warned
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if backend == "numpy":
        return None
    try:
        from mr_halfcar_ros.accel import kernels
    except ImportError as exc:
        if backend == "numba":
            raise RuntimeError(f"the numba backend is not available: {exc}") from None
        if not _warned:
            _log.warning("numba is not available (%s): running the numpy backend, several times "
                         "slower per scenario", exc)
            _warned = True
        return None
    return kernels


def backend_name(kernels: ModuleType | None) -> str:
    return "numba" if kernels is not None else "numpy"


def make_plant(params: ModelParams, road: PlantRoad, scenario_ids: np.ndarray | None = None,
               backend: str = "auto", reuse_outputs: bool = False) -> PlantSimulator:
    """PlantSimulator on the named backend (kernels_for)."""
    return PlantSimulator(params, road, scenario_ids, kernels=kernels_for(backend),
                          reuse_outputs=reuse_outputs)


def make_runtime(cp: ControllerParams, mp: ModelParams, n: int,
                 backend: str = "auto", contain: bool = False) -> ControllerRuntime:
    """ControllerRuntime on the named backend (kernels_for); `contain`: see ControllerRuntime."""
    return ControllerRuntime(cp, mp, n, kernels=kernels_for(backend), contain=contain)


def warm_up(mp: ModelParams, cp: ControllerParams, backend: str = "auto") -> None:
    """Load (or, on a fresh machine, compile) the kernels of a one-scenario controller before
    its first real sample, which otherwise pays for them: ~0.1 s from numba's disk cache, ~2 s
    without, longer than a plant's command timeout may allow. mixed_fxlms uses them all but
    the linear laws' one-scenario command, which a Skyhook runtime compiles as it is made
    (Controller.compiled_step)."""
    make_runtime(cp.replace(algorithm="skyhook", ideal_sensing=False), mp, 1, backend)
    rt = make_runtime(cp.replace(algorithm="mixed_fxlms", ideal_sensing=False), mp, 1, backend)
    at_rest = np.zeros((1, 7))
    at_rest[0, [0, 1, 3, 4]] = mp.vehicle.g        # the accelerometers read +g at rest
    for k in range(mp.timing.control_every + 1):   # control instants and the samples between
        rt.on_sample(k, at_rest)
