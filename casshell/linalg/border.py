"""The Schur complement of a sparse border of a symmetric banded matrix.

For a symmetric A factorised by :class:`casshell.linalg.banded.BandedLU` and a sparse C
(k x N) whose rows reach only part of the band order, ``T = C A^-1 C^T`` costs k banded
solves if done plainly (all of A^-1 C^T, N x k).  :class:`BorderPattern` sorts C's rows
by their first band position once per pattern; :func:`border_schur` then solves each
column only from where it can be nonzero (the forward elimination) and only as far
back as T needs it (the backward substitution), and forms T from its lower triangle,
in one compiled call (border.c beside this file): the work of the rows' reach rather
than of N, and no N x k array handed back.  Without a compiler, or for a factorisation
in LAPACK's layout: None (the caller solves plainly).
"""
from __future__ import annotations

import ctypes
import threading
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..jit import c_library
from .banded import compiled_available
from .ldlt import _flags

__all__ = ["BorderPattern", "border_schur", "available"]

_SOURCE = Path(__file__).with_name("border.c").read_text()


@lru_cache(maxsize=1)
def _library():
    if not compiled_available():  # (LAPACK's band layout: no compiled routine either)
        return None
    vp, ci = ctypes.c_void_p, ctypes.c_int
    return c_library("casshell_border", _SOURCE,
                     {"casshell_border_schur": ([vp, ci, ci, ci, vp, ci, vp, vp, vp, vp, vp,
                                                 vp], None)},
                     _flags())  # (-O3, with AVX2 and FMA where the CPU has both)


def available() -> bool:
    """Whether :func:`border_schur` is compiled (else it returns None)."""
    return _library() is not None


class BorderPattern:
    """A border's CSR pattern (``indptr``, ``indices``: column indices in A's own order,
    k rows) in the band order of a :class:`~casshell.linalg.banded.BandLayout` ``pos``
    (unknown -> band position), its rows sorted by their first band position: built
    once per pattern, used for any values."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, pos: np.ndarray):
        indptr = np.asarray(indptr, dtype=np.int64)
        k = len(indptr) - 1
        bpos = np.asarray(pos, dtype=np.int64)[np.asarray(indices, dtype=np.int64)]
        rows = np.repeat(np.arange(k), np.diff(indptr))
        first = np.full(k, np.iinfo(np.int64).max)
        np.minimum.at(first, rows, bpos)
        empty = np.diff(indptr) == 0
        first[empty] = int(np.max(bpos)) if len(bpos) else 0  # (an empty row: anywhere)
        self.k = k
        self.order = np.argsort(first, kind="stable")  # sorted row -> original row
        counts = np.diff(indptr)[self.order]
        self.ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.intc)
        # the nonzeros of the sorted rows: where they are in the original data
        self.take = (np.concatenate([np.arange(indptr[r], indptr[r + 1]) for r in self.order])
                     if k and len(bpos) else np.zeros(0, np.int64))
        self.idx = np.ascontiguousarray(bpos[self.take], dtype=np.intc)
        self.start = np.ascontiguousarray(first[self.order], dtype=np.intc)
        self.inverse = np.empty(k, dtype=np.int64)
        self.inverse[self.order] = np.arange(k)
        self._work = threading.local()  # the work array of border_schur, per thread

    def work(self, size: int) -> np.ndarray:
        """This thread's work array of ``size`` numbers for :func:`border_schur` (kept:
        a fresh one of that size is a new mapping of memory at every call; the
        compiled routine overwrites it)."""
        X = getattr(self._work, "X", None)
        if X is None or X.size != size:
            X = self._work.X = np.empty(size)
        return X


def border_schur(lu, pattern: BorderPattern, data: np.ndarray) -> np.ndarray | None:
    """``C A^-1 C^T`` (k x k, symmetric) for the border C of nonzeros ``data`` (CSR order
    of ``pattern``) and the :class:`~casshell.linalg.banded.BandedLU` ``lu`` of a
    symmetric A; None without the compiled routine (or for LAPACK's layout)."""
    lib = _library()
    if lib is None or not hasattr(lu, "piv") or lu.piv.dtype != np.intc:
        return None
    L = lu.layout
    k = pattern.k
    if k == 0:
        return np.zeros((0, 0))
    val = np.ascontiguousarray(np.asarray(data, dtype=float)[pattern.take])
    k0 = max(int(pattern.start[0]) - L.kl, 0)
    X = pattern.work((L.N - k0) * k)
    T = np.empty((k, k))
    lib.casshell_border_schur(lu.lu.ctypes.data, L.N, L.kl, L.ku, lu.piv.ctypes.data, k,
                              pattern.start.ctypes.data, pattern.ptr.ctypes.data,
                              pattern.idx.ctypes.data, val.ctypes.data, X.ctypes.data,
                              T.ctypes.data)
    inv = pattern.inverse
    return T[np.ix_(inv, inv)]
