"""Batch-shape helpers shared by the control modules."""

from __future__ import annotations
import numpy as np
from pammorph_mj.core.errors import ParameterError


# ---------------------------------------------------------------------------------------------
# helpers


def _check_batch(n) -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ParameterError(f"n={n!r} must be a positive integer batch size")
    return int(n)


def _as_batch(value, n, name):
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    return arr
