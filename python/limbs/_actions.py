"""Checks that turn bad actions into exceptions naming the problem, before Rust sees them."""

from __future__ import annotations

import numpy as np


def as_actions(action, shape: tuple, what: str = "action") -> np.ndarray:
    """``action`` as a C-contiguous float32 array of ``shape``.

    Accepts any real floating-point array (or nested sequence of floats); raises
    ``TypeError`` for other dtypes and ``ValueError`` for a wrong shape or non-finite values.
    """
    a = np.asarray(action)
    if a.dtype == object or not np.issubdtype(a.dtype, np.floating):
        raise TypeError(
            f"{what} has dtype {a.dtype}; expected a floating-point array "
            f"(float32) of shape {shape}"
        )
    if a.shape != tuple(shape):
        raise ValueError(
            f"{what} has shape {a.shape}; expected {tuple(shape)} "
            "(per limb: torque x, y, z in [-1, 1], link, unlink)"
        )
    a = np.ascontiguousarray(a, dtype=np.float32)
    if not np.isfinite(a).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise ValueError(f"{what} holds {a[bad]} at index {bad}: every value must be finite")
    return a
