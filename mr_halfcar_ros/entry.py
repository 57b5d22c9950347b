"""Calling a compiled kernel without numba's per-call type dispatch.

A numba dispatcher called from Python first works out the numba type of every argument, then
looks up the machine code compiled for that signature and unboxes the arguments for it. For the
nodes' single scenario the first part costs more than the kernel's arithmetic: the plant's RK4
step (8 arguments, two of them tuples of 11 and 22 entries) takes 3.5 us through the dispatcher
and 1.7 us through its compiled entry point; the estimator's 1.8 us and 0.7 us. `compiled_entry`
returns that entry point for the types of some arguments, for a hot path that calls the kernel
once a sample with arguments of the same types.

The entry point checks its arguments' dtypes but not their number of dimensions or memory
layout: an array of another shape class is read with the signature's strides. So an entry is
only called with arguments whose types the caller controls (its own buffers, or arrays checked
by `c_contiguous_2d`), and is looked up again when one of them may have changed."""
from __future__ import annotations

from typing import Any

import numpy as np


def compiled_entry(kernel: Any, args: tuple) -> Any:
    """The compiled entry point of numba dispatcher `kernel` for the types of `args` (compiled
    now if it is not yet, from numba's disk cache where it is there), or `kernel` itself where it
    is not a numba dispatcher."""
    try:
        sig = tuple(kernel.typeof_pyval(a) for a in args)
        kernel.compile(sig)
        return kernel.get_overload(sig)
    except (AttributeError, KeyError, TypeError):
        return kernel


def c_contiguous_2d(*arrays: np.ndarray) -> bool:
    """Whether every one of `arrays` is a 2-D C-contiguous ndarray (what the plant kernels'
    entries were compiled for; their dtype the entry point checks itself)."""
    for a in arrays:
        if type(a) is not np.ndarray or a.ndim != 2 or not a.flags.c_contiguous:
            return False
    return True
