"""Banded LU factorisation with partial pivoting, for the KKT systems of Newton's method.

In the midline ordering the KKT matrix is banded with half-bandwidth 5
(:mod:`casshell.discrete.kkt`).
LAPACK's ``dgbtrf`` handles it correctly but, for so narrow a band, spends most of its
time in per-column BLAS calls (0.3 ms at n = 400); the same algorithm as one C loop
takes a tenth of that.  The C source below is compiled once per machine (casshell.jit);
without a compiler LAPACK is used.  Both store L unpermuted with the row interchanges
applied in order (LAPACK's convention), so the two give the same factors.
"""
from __future__ import annotations

import ctypes
import threading
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..jit import c_library

__all__ = ["band_factor", "band_solve", "compiled_available", "BandLayout", "BandedLU",
           "apply_abs", "apply_abs_csc"]

# Row-major band storage: A[i][j] at ab[i*W + (j - i + kl)], W = 2 kl + ku + 1, so
# that row i holds columns i - kl ... i + ku + kl (the extra kl for pivoting fill);
# the C source is banded.c beside this file.
_SOURCE = (Path(__file__).with_name("banded.c")).read_text()


@lru_cache(maxsize=1)
def _library():
    vp, ci = ctypes.c_void_p, ctypes.c_int  # arrays by address (C-contiguous, checked here)
    return c_library("casshell_banded", _SOURCE,
                     {"casshell_band_factor": ([vp, ci, ci, ci, vp], ci),
                      "casshell_band_solve": ([vp, ci, ci, ci, vp, vp, ci], None),
                      "casshell_band_solve_ordered": ([vp, ci, ci, ci, vp, vp, vp, vp, vp], None),
                      "casshell_band_assemble_factor": ([vp, ci, ci, ci, vp, ctypes.c_int64, vp,
                                                         vp, vp], ci),
                      "casshell_band_inertia": ([vp, ci, ci, ci, ctypes.c_double, vp], ci),
                      "casshell_csc_apply_abs": ([ci, vp, vp, vp, vp, vp, vp], None)},
                     ("-O3", "-fPIC", "-shared"))


def compiled_available() -> bool:
    """Whether the compiled routine is used (else LAPACK)."""
    return _library() is not None


def band_index(rows: np.ndarray, cols: np.ndarray, n: int, kl: int, ku: int) -> np.ndarray:
    """Flat positions of entries (rows, cols) in the band storage used here (the C
    routine's row-major layout, or LAPACK's column layout without a compiler)."""
    W = 2 * kl + ku + 1
    if compiled_available():
        return rows * W + (cols - rows + kl)
    return (kl + ku + rows - cols) + W * cols  # LAPACK ab[kl + ku + i - j, j], stored (n, W)


def band_factor(ab: np.ndarray, n: int, kl: int, ku: int):
    """Factorise the band array ``ab`` (shape (n, W), filled through band_index) in
    place; returns the pivot array.  Raises LinAlgError if the matrix is singular."""
    lib = _library()
    if lib is None:
        from scipy.linalg import lapack  # deferred: only without a compiler

        lu, piv, info = lapack.dgbtrf(ab.T, kl, ku)
        if info != 0 or not np.all(np.isfinite(lu)):
            raise np.linalg.LinAlgError("singular matrix")
        ab.T[...] = lu
        return piv
    if not (ab.flags.c_contiguous and ab.dtype == np.float64 and ab.shape == (n, 2 * kl + ku + 1)):
        raise ValueError("band array must be C-contiguous float64 of shape (n, 2 kl + ku + 1)")
    piv = np.empty(n, dtype=np.intc)
    info = lib.casshell_band_factor(ab.ctypes.data, n, kl, ku, piv.ctypes.data)
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix")
    return piv


def band_solve(ab: np.ndarray, piv: np.ndarray, n: int, kl: int, ku: int,
               b: np.ndarray) -> np.ndarray:
    """Solve with a factorisation from band_factor; b of shape (n,) or (n, k)."""
    lib = _library()
    B = np.asarray(b, dtype=float).reshape(n, -1)
    if lib is None:
        from scipy.linalg import lapack  # deferred: only without a compiler

        x, _ = lapack.dgbtrs(ab.T, kl, ku, B, piv)
        return x.reshape(np.shape(b))
    X = np.array(B.T, order="C")  # one right-hand side per row (a copy: solved in place)
    lib.casshell_band_solve(ab.ctypes.data, n, kl, ku, piv.ctypes.data, X.ctypes.data,
                            X.shape[0])
    return X.T.reshape(np.shape(b))


class BandLayout:
    """Where each stored entry of a matrix with a fixed CSC pattern (``indices``,
    ``indptr``) goes in the band storage of the matrix reordered by ``keys`` (the
    position of each unknown along the midline)."""

    def __init__(self, indices: np.ndarray, indptr: np.ndarray, keys: np.ndarray, N: int):
        order = np.argsort(keys, kind="stable")  # new position -> old index
        pos = np.empty(N, dtype=np.int64)
        pos[order] = np.arange(N)
        cols = np.repeat(np.arange(N), np.diff(indptr))
        pr, pc = pos[indices], pos[cols]
        self.kl = self.ku = int(np.max(np.abs(pr - pc)))
        self.width = 2 * self.kl + self.ku + 1
        self.flat = band_index(pr, pc, N, self.kl, self.ku)
        self.order, self.pos, self.N = order, pos, N
        self._scratch = threading.local()  # (band, work) arrays of negative_pivots
        self._order = np.ascontiguousarray(order, dtype=np.int64)  # for the compiled solve
        self.order_address = self._order.ctypes.data

    @property
    def work_address(self) -> int:
        """The address of this thread's work vector of N doubles (the compiled solve's
        reordered right-hand side)."""
        work = getattr(self._scratch, "solve", None)
        if work is None:
            a = np.empty(self.N)
            work = self._scratch.solve = (a, a.ctypes.data)
        return work[1]

    def band(self, data: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The band array of the matrix with nonzeros ``data`` (CSC order), in ``out``
        if given (overwritten)."""
        if out is None:
            ab = np.zeros((self.N, self.width))
        else:
            ab = out
            ab.fill(0.0)
        ab.ravel()[self.flat] = data
        return ab

    def factor(self, data: np.ndarray) -> "BandedLU":
        """LU of the matrix with nonzeros ``data`` (CSC order); LinAlgError if singular."""
        ab = self.band(data)
        piv = band_factor(ab, self.N, self.kl, self.ku)
        return BandedLU(self, ab, piv)

    def terms(self, entries: np.ndarray, sources: np.ndarray) -> tuple | None:
        """The assembly of :meth:`factor_sum` for a matrix whose stored entry ``e`` (CSC
        order) is the sum of ``x[sources[t]]`` over the terms t with ``entries[t] == e``,
        added in the order of t; None without a compiler."""
        if not compiled_available():
            return None
        slot = np.ascontiguousarray(self.flat[np.asarray(entries)], dtype=np.int64)
        src = np.ascontiguousarray(sources, dtype=np.int64)
        return slot, src, len(slot), slot.ctypes.data, src.ctypes.data

    def factor_sum(self, terms: tuple, x: np.ndarray) -> "BandedLU":
        """LU of the matrix assembled from ``x`` by ``terms`` (:meth:`terms`) straight
        into the band storage (the entries as :meth:`factor` of their sums would see
        them); LinAlgError if singular."""
        x = np.ascontiguousarray(x, dtype=float)
        ab = np.empty((self.N, self.width))
        piv = np.empty(self.N, dtype=np.intc)
        info = _library().casshell_band_assemble_factor(
            ab.ctypes.data, self.N, self.kl, self.ku, piv.ctypes.data, terms[2], terms[3],
            terms[4], x.ctypes.data)
        if info != 0:
            raise np.linalg.LinAlgError("singular matrix")
        return BandedLU(self, ab, piv)

    def negative_pivots(self, data: np.ndarray, tol: float = 1e-9) -> int:
        """Number of negative eigenvalues of the symmetric matrix with nonzeros ``data``,
        by banded LDL^T without pivoting (Sylvester's law of inertia); -1 if a pivot is
        within ``tol`` of zero relative to its row (then a pivoting factorisation must
        decide) or without a compiler."""
        lib = _library()
        if lib is None:
            return -1
        scratch = getattr(self._scratch, "arrays", None)  # reused (per thread): fresh
        if scratch is None:  # arrays of this size cost page faults
            scratch = (np.zeros((self.N, self.width)), np.empty(self.N * (self.kl + 1)))
            self._scratch.arrays = scratch
        ab, work = scratch
        self.band(data, out=ab)
        return int(lib.casshell_band_inertia(ab.ctypes.data, self.N, self.kl, self.ku, tol,
                                             work.ctypes.data))


class BandedLU:
    """A banded LU factorisation (partial pivoting) of a reordered matrix."""

    def __init__(self, layout: BandLayout, lu, piv):
        self.layout, self.lu, self.piv = layout, lu, piv
        if _library() is not None:  # the arrays' addresses, for the compiled solve
            self._lu_address, self._piv_address = lu.ctypes.data, piv.ctypes.data

    def solve(self, b: np.ndarray) -> np.ndarray:
        L = self.layout
        b = np.asarray(b, dtype=float)
        lib = _library()
        if lib is not None and b.shape == (L.N,):  # one right-hand side: reordered in C
            b = np.ascontiguousarray(b)
            out = np.empty(L.N)
            lib.casshell_band_solve_ordered(self._lu_address, L.N, L.kl, L.ku,
                                            self._piv_address, L.order_address,
                                            b.ctypes.data, L.work_address, out.ctypes.data)
            return out
        x = band_solve(self.lu, self.piv, L.N, L.kl, L.ku, b[L.order])
        out = np.empty_like(x)
        out[L.order] = x
        return out


def apply_abs(J, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J x, |J| |x|) for a CSC matrix J, in one pass (compiled; scipy without a
    compiler): the residual and the scale of a componentwise backward error."""
    if J.format != "csc" or J.indices.dtype != np.intc or _library() is None:
        x = np.asarray(x, dtype=float)
        return J @ x, abs(J) @ abs(x)
    return apply_abs_csc(J.data, J.indices, J.indptr, J.shape[0], x)


def apply_abs_csc(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, nrow: int,
                  x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`apply_abs` of the CSC matrix (data, indices, indptr) with nrow rows, without
    making it (int32 indices)."""
    lib = _library()
    x = np.ascontiguousarray(x, dtype=float)
    if lib is None or indices.dtype != np.intc or indptr.dtype != np.intc:
        import scipy.sparse as sps

        J = sps.csc_matrix((data, indices, indptr), shape=(nrow, len(x)))
        return J @ x, abs(J) @ abs(x)
    y, s = np.zeros(nrow), np.zeros(nrow)
    data = np.ascontiguousarray(data, dtype=float)
    lib.casshell_csc_apply_abs(len(indptr) - 1, indptr.ctypes.data, indices.ctypes.data,
                               data.ctypes.data, x.ctypes.data, y.ctypes.data, s.ctypes.data)
    return y, s
