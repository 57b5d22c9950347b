"""Which implementation runs the per-sample arithmetic: the numba kernels (kernels.py, the same
source compiled per scenario) or plain numpy on rows of N scenarios (the reference path)."""
from __future__ import annotations

import numpy as np

BACKENDS = ("auto", "numba", "numpy")

# The elementwise choice `cond ? a : b` of the shared source: np.where on rows of N scenarios;
# kernels.py rebinds it to a plain scalar branch (numba's np.where makes 0-d arrays of scalars).
select = np.where


def compiled_kernels(backend: str = "auto"):
    """The kernels module for 'numba' (and for 'auto' where numba imports), else None."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if backend == "numpy":
        return None
    try:
        from . import kernels
    except ImportError:
        if backend == "numba":
            raise RuntimeError("numba is not available") from None
        return None
    return kernels
