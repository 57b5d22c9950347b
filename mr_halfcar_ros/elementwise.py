"""The elementwise choice `cond ? a : b` that the shared formulas (model/, control/) are written
with: `np.where` on rows of N scenarios (the numpy path). The compiled kernels (accel/kernels.py)
compile copies of those formulas whose `select` is a plain scalar branch instead, because numba's
`np.where` on scalars makes 0-d arrays (~50x slower); this module is never changed by that."""
from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np

select = np.where

# What the shared formulas' elementwise arguments and results are annotated with: a float inside
# a compiled kernel, a row of N scenarios (an ndarray) on the numpy path, or a mix of both with
# Python floats. One type cannot say "float or ndarray, whichever came in", so it is Any: mypy
# checks the formulas' callers, and numba, which ignores annotations, types each compiled copy
# from its call.
Elem: TypeAlias = Any
