"""Solving with the Jacobian of the contact equations (:mod:`casshell.continuation.contact`):
the banded LU of the shell's block, the dense LU of the Schur complement of the contact
border (:class:`ContactFactor`), the block of right-hand sides of that complement solved
row by row (:func:`solve_many`), and the border's small dense algebra on one BLAS thread
(:func:`one_blas_thread`)."""
from __future__ import annotations

import ctypes
import glob
import os
from contextlib import contextmanager
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
from ..discrete.kkt import Factored
from ..jit import c_library
from ..linalg.banded import compiled_available

__all__ = ["ContactFactor", "one_blas_thread", "solve_many"]


@lru_cache(maxsize=1)
def _openblas_threads() -> tuple:
    """(get, set) of the thread count of each OpenBLAS that numpy and scipy bundle
    (none found: an empty tuple)."""
    import scipy

    out = []
    for mod in (np, scipy):
        top = os.path.dirname(os.path.dirname(os.path.abspath(mod.__file__)))
        pkg = mod.__name__
        for path in glob.glob(os.path.join(top, f"{pkg}.libs", "*openblas*")):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for suffix in ("64_", ""):
                get = getattr(lib, f"scipy_openblas_get_num_threads{suffix}", None)
                put = getattr(lib, f"scipy_openblas_set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    get.restype, put.argtypes = ctypes.c_int, [ctypes.c_int]
                    out.append((get, put))
                    break
    return tuple(out)


_MANY_SOURCE = r"""
/* Solve with a banded LU of casshell.linalg.banded (row-major band storage, L
   unpermuted, row interchanges in order) for m right-hand sides stored row by row:
   x[i * m + c] is unknown i of right-hand side c.  Each right-hand side sees the same
   operations in the same order as casshell_band_solve's, the loops over the
   right-hand sides innermost (contiguous). */
void casshell_band_solve_rows(const double *ab, int n, int kl, int ku, const int *piv,
                              double *x, int m) {
  int W = 2 * kl + ku + 1, k, i, j, c;
  for (k = 0; k < n; ++k) {
    int last = k + kl < n - 1 ? k + kl : n - 1;
    double *xk = x + (long)k * m;
    if (piv[k] != k) {
      double *xp = x + (long)piv[k] * m;
      for (c = 0; c < m; ++c) { double t = xk[c]; xk[c] = xp[c]; xp[c] = t; }
    }
    for (i = k + 1; i <= last; ++i) {
      double l = ab[i * W + (k - i + kl)];
      double *xi = x + (long)i * m;
      for (c = 0; c < m; ++c) xi[c] -= l * xk[c];
    }
  }
  for (i = n - 1; i >= 0; --i) {
    int right = i + ku + kl < n - 1 ? i + ku + kl : n - 1;
    const double *row = ab + i * W + (kl - i);
    double *xi = x + (long)i * m;
    for (j = i + 1; j <= right; ++j) {
      double r = row[j];
      const double *xj = x + (long)j * m;
      for (c = 0; c < m; ++c) xi[c] -= r * xj[c];
    }
    for (c = 0; c < m; ++c) xi[c] /= row[i];
  }
}
"""


@lru_cache(maxsize=1)
def _many_library():

    if not compiled_available():  # (LAPACK's band layout: its own solve)
        return None
    vp, ci = ctypes.c_void_p, ctypes.c_int
    return c_library("casshell_band_rows", _MANY_SOURCE,
                     {"casshell_band_solve_rows": ([vp, ci, ci, ci, vp, vp, ci], None)},
                     ("-O3", "-fPIC", "-shared"))


def solve_many(factored, B: np.ndarray) -> np.ndarray:
    """``factored.solve(B)`` (a :class:`casshell.discrete.kkt.Factored`) for a block B
    of many right-hand sides, with them stored row by row (the same results, a few
    times faster than one right-hand side after the other)."""
    lib = _many_library()
    lu = getattr(factored, "lu", None)
    if lib is None or B.ndim != 2 or not hasattr(lu, "piv"):
        return factored.solve(B)
    L = lu.layout
    X = np.ascontiguousarray(B[L.order], dtype=float)
    lib.casshell_band_solve_rows(lu.lu.ctypes.data, L.N, L.kl, L.ku, lu.piv.ctypes.data,
                                 X.ctypes.data, X.shape[1])
    out = np.empty_like(X)
    out[L.order] = X
    return out


@contextmanager
def one_blas_thread():
    """OpenBLAS on one thread inside: the dense matrices of the contact border are
    small (a few hundred rows), where threads gain nothing and, on a loaded machine,
    contend (a 230 x 230 LU measured at 41 ms with the default threads against 1 ms on
    one).  Without a bundled OpenBLAS: nothing changes."""
    libs = _openblas_threads()
    saved = [get() for get, _ in libs]
    for _, put in libs:
        put(1)
    try:
        yield
    finally:
        for (_, put), n in zip(libs, saved):
            put(n)


class ContactFactor:
    """A ContactPoint's Jacobian ready to solve with: the banded LU of the shell's block
    and the dense LU of the Schur complement of the contact border
    (:mod:`casshell.continuation.contact`); SuperLU on the whole sparse matrix if either
    is singular."""

    def __init__(self, system, P):
        self.system, self.P = system, P
        self._y_mu = None
        s = system
        k, mc, o = s.k, s.mc, s.o
        self.sparse = None
        try:
            self.hb = s.base.kkt.factor(P.hb)
            if k:
                Dt = P.D.T.toarray()
                self.Z = solve_many(self.hb, Dt)
                T = P.D @ self.Z
            else:
                self.Z, T = np.zeros((s.N, 0)), np.zeros((0, 0))
            m = 2 * k + mc + o
            A = np.zeros((m, m))
            I = np.eye(k)
            A[:k, :k] = P.S
            A[:k, k:2 * k] = -I
            A[:k, 2 * k:2 * k + mc] = -P.Gp.T
            A[k:2 * k, :k] = -I
            A[k:2 * k, k:2 * k] = -T
            A[2 * k:2 * k + mc, :k] = P.row_gap
            A[2 * k:2 * k + mc, 2 * k:2 * k + mc] = np.diag(P.diag)
            if o:
                A[k:2 * k, -1] = s.uz
                A[-1, k:2 * k] = s.uz
            self.A = A
            self.small = sla.lu_factor(A, check_finite=True) if m else None
            if m and np.min(np.abs(np.diag(self.small[0]))) <= 1e-13 * max(1.0, np.max(np.abs(A))):
                raise np.linalg.LinAlgError("singular contact border")
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            import scipy.sparse.linalg as spla

            self.sparse = spla.splu(sps.csc_matrix(P.J))

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self.sparse is not None:
            return self.sparse.solve(b)
        s = self.system
        N, k = s.N, s.k
        one = b.ndim == 1
        B = b[:, None] if one else b
        bz = B[:N]
        y0 = self.hb.solve(bz)
        if self.small is None:
            return y0[:, 0] if one else y0
        rhs = B[N:].copy()
        rhs[k:2 * k] -= self.P.D @ y0
        sol = sla.lu_solve(self.small, rhs)
        dpi = sol[k:2 * k]
        dz = y0 - self.Z @ dpi
        out = np.vstack([dz, sol])
        return out[:, 0] if one else out

    def solve_bordered(self, Fmu, row, rhs, refinements: int = 1):
        return Factored.solve_bordered(self, Fmu, row, rhs, refinements)

    def negative(self) -> int:
        """Negative eigenvalues of the Jacobian: the banded block's and the Schur
        complement's (Haynsworth)."""
        if self.sparse is not None:
            raise np.linalg.LinAlgError("no inertia from the sparse fallback")
        K = self.system.base.kkt
        neg = K.negative_curvature(self.P.hb)
        if neg < 0:
            raise np.linalg.LinAlgError("undetermined inertia of the shell block")
        neg += self.system.m
        if self.A.size:
            neg += int(np.sum(np.linalg.eigvalsh(self.A) < 0))
        return neg
