"""Small numerical kernels the 50 Hz loop calls several times a cycle."""

from __future__ import annotations

import numpy as np


def uniform_gradient(f: np.ndarray, dx: float) -> np.ndarray:
    """``np.gradient(f, dx, axis=0)`` for samples ``f`` (K >= 2, ...) a uniform ``dx`` apart.

    The same formulas (central differences inside, one-sided at the ends, first order), so the
    same numbers, without ``np.gradient``'s general-case set-up (a third of its cost at K = 27).
    """
    f = np.asarray(f, float)
    out = np.empty_like(f)
    out[1:-1] = (f[2:] - f[:-2]) / (2.0 * dx)
    out[0] = (f[1] - f[0]) / dx
    out[-1] = (f[-1] - f[-2]) / dx
    return out
