"""Small numerical helpers of every layer."""
from __future__ import annotations

import math
import re
from typing import Callable

import numpy as np

__all__ = ["unique_sorted", "rounding_floor", "DECIMAL", "parse_decimal", "finite_or_zero"]

DECIMAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")  # 2, -0.5, 1e-3


def parse_decimal(text: str) -> float:
    """A number written as a person writes one (``2``, ``-0.5``, ``1e-3``), finite as a
    double: ValueError for Python's wider float syntax (``1_000``, ``inf``, ``nan``,
    ``0x10``) and for numbers beyond a double (``1e400``); its message leaves the text
    out (the caller names it)."""
    t = text.strip()
    if not DECIMAL.fullmatch(t):
        raise ValueError("not a number (a decimal number such as 2, -0.5 or 1e-3)")
    x = float(t)
    if not math.isfinite(x):
        raise ValueError("too large for a double")
    return x


def finite_or_zero(x) -> float:
    """``x`` as a float, or 0.0 where it is missing (None) or not finite (an error bar
    that is not there adds nothing)."""
    return 0.0 if x is None or not math.isfinite(x) else float(x)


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


def rounding_floor(change: Callable[[np.ndarray], float], z: np.ndarray, trials: int = 3,
                   ulps: float = 4.0, keep: np.ndarray | None = None, seed: int = 0) -> float:
    """The rounding level of a measure at z: the median over ``trials`` of
    ``change(z')``, the measure's change when z is perturbed relatively by ``ulps`` ulps
    with random signs (entries ``keep`` left exact)."""
    rng = np.random.default_rng(seed)
    eps = ulps * np.finfo(float).eps
    out = []
    for _ in range(trials):
        zp = z * (1 + eps * rng.choice((-1.0, 1.0), size=len(z)))
        if keep is not None:
            zp[keep] = z[keep]
        out.append(float(change(zp)))
    return float(np.median(out))
