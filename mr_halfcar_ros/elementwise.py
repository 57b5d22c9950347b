"""The elementwise choice `cond ? a : b` that the shared formulas (model/, control/) are written
with: `np.where` on rows of N scenarios (the numpy path). The compiled kernels (accel/kernels.py)
compile copies of those formulas whose `select` is a plain scalar branch instead, because numba's
`np.where` on scalars makes 0-d arrays (~50x slower); this module is never changed by that."""
from __future__ import annotations

import numpy as np

select = np.where
