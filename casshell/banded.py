"""Banded LU factorisation with partial pivoting, for the KKT systems of Newton's method.

In the midline ordering the KKT matrix is banded with half-bandwidth 5 (:mod:`kkt`).
LAPACK's ``dgbtrf`` handles it correctly but, for so narrow a band, spends most of its
time in per-column BLAS calls (0.3 ms at n = 400); the same algorithm as one C loop
takes a tenth of that.  The C source below is compiled once per machine (casshell.jit);
without a compiler LAPACK is used.  Both store L unpermuted with the row interchanges
applied in order (LAPACK's convention), so the two give the same factors.
"""
from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np
import scipy.linalg.lapack as lapack

from .jit import c_library

__all__ = ["band_factor", "band_solve", "compiled_available"]

# Row-major band storage: A[i][j] at ab[i*W + (j - i + kl)], W = 2 kl + ku + 1, so
# that row i holds columns i - kl ... i + ku + kl (the extra kl for pivoting fill).
_SOURCE = r"""
#include <math.h>
int casshell_band_factor(double *ab, int n, int kl, int ku, int *piv) {
  int W = 2 * kl + ku + 1, k, i, j, p;
  for (k = 0; k < n; ++k) {
    int last = k + kl < n - 1 ? k + kl : n - 1;
    int right = k + ku + kl < n - 1 ? k + ku + kl : n - 1;
    double big = fabs(ab[k * W + kl]);
    p = k;
    for (i = k + 1; i <= last; ++i) {
      double v = fabs(ab[i * W + (k - i + kl)]);
      if (v > big) { big = v; p = i; }
    }
    piv[k] = p;
    if (big == 0.0 || !isfinite(big)) return k + 1;
    if (p != k) {
      for (j = k; j <= right; ++j) {
        double t = ab[k * W + (j - k + kl)];
        ab[k * W + (j - k + kl)] = ab[p * W + (j - p + kl)];
        ab[p * W + (j - p + kl)] = t;
      }
    }
    double d = ab[k * W + kl];
    for (i = k + 1; i <= last; ++i) {
      double *row = ab + i * W + (kl - i);
      double l = row[k] / d;
      row[k] = l;
      if (l != 0.0) {
        const double *top = ab + k * W + (kl - k);
        for (j = k + 1; j <= right; ++j) row[j] -= l * top[j];
      }
    }
  }
  return 0;
}
void casshell_band_solve(const double *ab, int n, int kl, int ku, const int *piv,
                         double *b, int nrhs) {
  int W = 2 * kl + ku + 1, k, i, j, c;
  for (c = 0; c < nrhs; ++c) {
    double *x = b + (long)c * n;
    for (k = 0; k < n; ++k) {
      int last = k + kl < n - 1 ? k + kl : n - 1;
      if (piv[k] != k) { double t = x[k]; x[k] = x[piv[k]]; x[piv[k]] = t; }
      for (i = k + 1; i <= last; ++i) x[i] -= ab[i * W + (k - i + kl)] * x[k];
    }
    for (i = n - 1; i >= 0; --i) {
      int right = i + ku + kl < n - 1 ? i + ku + kl : n - 1;
      const double *row = ab + i * W + (kl - i);
      double s = x[i];
      for (j = i + 1; j <= right; ++j) s -= row[j] * x[j];
      x[i] = s / row[i];
    }
  }
}
"""


@lru_cache(maxsize=1)
def _library():
    vp, ci = ctypes.c_void_p, ctypes.c_int  # arrays by address (C-contiguous, checked here)
    return c_library("casshell_banded", _SOURCE,
                     {"casshell_band_factor": ([vp, ci, ci, ci, vp], ci),
                      "casshell_band_solve": ([vp, ci, ci, ci, vp, vp, ci], None)},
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
        x, _ = lapack.dgbtrs(ab.T, kl, ku, B, piv)
        return x.reshape(np.shape(b))
    X = np.array(B.T, order="C")  # one right-hand side per row (a copy: solved in place)
    lib.casshell_band_solve(ab.ctypes.data, n, kl, ku, piv.ctypes.data, X.ctypes.data,
                            X.shape[0])
    return X.T.reshape(np.shape(b))
