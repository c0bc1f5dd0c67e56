"""Small array helpers of every layer."""
from __future__ import annotations

import numpy as np

__all__ = ["unique_sorted"]


def unique_sorted(a) -> np.ndarray:
    """The sorted distinct values of ``a`` (flattened): ``np.unique(a)`` to the bit (NaNs
    kept once, at the end), without loading ``numpy.ma``, which ``np.unique`` of NumPy
    2.4 imports on its first call (a noticeable part of the command line's start)."""
    s = np.sort(np.asarray(a).ravel())
    if s.size == 0:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    if s.dtype.kind in "fc" and np.isnan(s[-1]):  # NaN != NaN: keep the first only
        keep[np.searchsorted(s, np.nan) + 1:] = False
    return s[keep]
