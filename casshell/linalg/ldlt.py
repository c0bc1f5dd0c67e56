"""Banded LDL^T of symmetric indefinite matrices: inertia and solves.

For a symmetric matrix with a fixed sparsity pattern and an order of its unknowns
that makes it banded (half-bandwidth ``kl``), :class:`SymmetricBand` maps the
matrix's nonzeros into row-major storage of its lower band once, and
:meth:`SymmetricBand.factor` computes L D L^T without pivoting (C, blocked by panels of
eight pivots so that each pass over the band serves eight multiply-adds; compiled
once per machine through :mod:`casshell.jit`; about N kl^2 / 2 multiply-adds and
N (kl + 1) doubles).  The number of negative pivots is the number of negative
eigenvalues (Sylvester's law of inertia); for a KKT matrix [[H, A^T], [A, 0]] with m
independent constraints, less m it is the inertia of the reduced Hessian (Gould).

Without pivoting a factorisation exists only if every leading block of the reordered
matrix is nonsingular: an order in which each multiplier follows the unknowns it
constrains has no structural zero pivot.  A pivot within ``tol`` of zero relative to
its row makes :meth:`SymmetricBand.factor` raise :class:`SmallPivot`; callers then use
a pivoting method: :func:`dense_negative` (dense Bunch-Kaufman, small matrices) for
the inertia, a pivoting LU for solves.  Without a compiler, ``factor`` raises
:class:`SmallPivot` too (no slow Python loop is attempted).
"""
from __future__ import annotations

import ctypes
import platform
import threading
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..jit import FLAGS, c_library

__all__ = ["SymmetricBand", "BandLDLT", "SmallPivot", "dense_negative", "available"]

_SOURCE = Path(__file__).with_name("ldlt.c").read_text()
PIVOT_TOL = 1e-9  # the smallest |pivot| relative to its row's largest entry


class SmallPivot(np.linalg.LinAlgError):
    """A pivot of the factorisation without pivoting is too close to zero."""


def _flags() -> tuple:
    """-O3, with AVX2 and FMA on an x86-64 CPU that has both (its /proc/cpuinfo
    flags; the flags are part of the library's key in the cache)."""
    flags = ("-O3",) + tuple(f for f in FLAGS if f != "-O2")
    if platform.machine().lower() in ("x86_64", "amd64"):
        try:
            with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
                for line in fh:
                    if line.startswith("flags"):
                        have = line.split()
                        if "avx2" in have and "fma" in have:
                            flags += ("-mavx2", "-mfma")
                        break
        except OSError:
            pass
    return flags


@lru_cache(maxsize=1)
def _library():
    vp, ci, cd = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    return c_library("casshell_ldlt", _SOURCE,
                     {"casshell_ldlt_factor": ([vp, ci, ci, cd, vp, vp], ci),
                      "casshell_ldlt_work": ([ci], ci),
                      "casshell_ldlt_solve": ([vp, ci, ci, vp, ci], None),
                      "casshell_ldlt_rowmax": ([vp, ci, ci, vp], None)}, _flags())


def available() -> bool:
    """Whether the compiled factorisation is available."""
    return _library() is not None


class SymmetricBand:
    """The lower band of symmetric matrices with the CSC pattern (``indices``,
    ``indptr``; both triangles stored) reordered by ``keys`` (unknown i goes to
    position rank(keys[i])): built once per pattern, reused for any values."""

    def __init__(self, indices: np.ndarray, indptr: np.ndarray, keys: np.ndarray, N: int):
        order = np.argsort(keys, kind="stable")  # new position -> old index
        pos = np.empty(N, dtype=np.int64)
        pos[order] = np.arange(N)
        cols = np.repeat(np.arange(N), np.diff(indptr))
        pr, pc = pos[np.asarray(indices)], pos[cols]
        self.N, self.order, self.pos = N, order, pos
        self.kl = int(np.max(pr - pc)) if len(pr) else 0
        self.V = self.kl + 1
        low = pr >= pc  # the lower triangle (in the new order) of the stored entries
        self._low = np.flatnonzero(low)
        self.flat = pr[low] * self.V + (pc[low] - pr[low] + self.kl)
        self._scratch = threading.local()

    @property
    def bytes(self) -> int:
        """Memory of one factorisation (the band array)."""
        return 8 * self.N * self.V

    def band(self, data: np.ndarray) -> np.ndarray:
        """The (N, kl + 1) lower band array of the matrix with nonzeros ``data``."""
        ab = np.zeros((self.N, self.V))
        ab.ravel()[self.flat] = np.asarray(data, dtype=float)[self._low]
        return ab

    def factor(self, data: np.ndarray, tol: float = PIVOT_TOL) -> "BandLDLT":
        """L D L^T of the matrix with nonzeros ``data`` (CSC order of the pattern).
        Raises :class:`SmallPivot` where a pivot is within ``tol`` of zero relative to
        its row (or without a compiler)."""
        lib = _library()
        if lib is None:
            raise SmallPivot("no compiled banded LDL^T on this machine")
        ab = self.band(data)
        rmax = np.empty(self.N)
        lib.casshell_ldlt_rowmax(ab.ctypes.data, self.N, self.kl, rmax.ctypes.data)
        work = getattr(self._scratch, "work", None)
        if work is None:
            work = np.empty(lib.casshell_ldlt_work(self.kl))
            self._scratch.work = work
        info = lib.casshell_ldlt_factor(ab.ctypes.data, self.N, self.kl, float(tol),
                                        rmax.ctypes.data, work.ctypes.data)
        if info < 0:
            raise SmallPivot(f"pivot {-info - 1} of {self.N} is within {tol:g} of zero "
                             "relative to its row")
        return BandLDLT(self, ab, int(info))

    def negative(self, data: np.ndarray, tol: float = PIVOT_TOL) -> int:
        """The number of negative eigenvalues of the matrix with nonzeros ``data``;
        -1 where the factorisation without pivoting cannot decide."""
        try:
            return self.factor(data, tol).negative
        except SmallPivot:
            return -1


class BandLDLT:
    """A factorisation from :meth:`SymmetricBand.factor`: ``negative`` the number of
    negative pivots (eigenvalues), ``solve`` in the original order."""

    def __init__(self, layout: SymmetricBand, ab: np.ndarray, negative: int):
        self.layout, self.ab, self.negative = layout, ab, negative

    def solve(self, b: np.ndarray) -> np.ndarray:
        """A^-1 b for b of shape (N,) or (N, k)."""
        L = self.layout
        b = np.asarray(b, dtype=float)
        B = b.reshape(L.N, -1)[L.order]
        X = np.array(B.T, order="C")
        _library().casshell_ldlt_solve(self.ab.ctypes.data, L.N, L.kl, X.ctypes.data,
                                       X.shape[0])
        out = np.empty_like(B)
        out[L.order] = X.T
        return out.reshape(b.shape)


def dense_negative(A) -> int:
    """The number of negative eigenvalues of the symmetric matrix A (dense, or sparse
    and converted) from its Bunch-Kaufman LDL^T (the 1 x 1 and 2 x 2 blocks of D)."""
    import scipy.linalg as sla

    A = A.toarray() if hasattr(A, "toarray") else np.asarray(A, dtype=float)
    _, D, _ = sla.ldl(A)
    neg, i, n = 0, 0, len(D)
    while i < n:
        if i + 1 < n and D[i + 1, i] != 0:
            neg += int(np.sum(np.linalg.eigvalsh(D[i:i + 2, i:i + 2]) < 0))
            i += 2
        else:
            neg += int(D[i, i] < 0)
            i += 1
    return neg
