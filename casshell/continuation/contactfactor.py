"""Solving with the Jacobian of the contact equations (:mod:`casshell.continuation.contact`),
and the structure of its parts: the banded LU of the shell's block, the dense LU of the
Schur complement of the contact border (:class:`ContactFactor`; the complement of the
coordinates by :func:`casshell.linalg.border.border_schur`, or plainly from a block of
right-hand sides solved row by row, :func:`solve_many`), the border's small dense
algebra on one BLAS thread (:func:`one_blas_thread`), the Jacobian's sparse pattern
(:func:`jacobian_pattern`) and the gather of the coordinates' curvature into the shell's
block (:func:`cell_gather`)."""
from __future__ import annotations

import ctypes
import glob
import os
import weakref
from contextlib import contextmanager
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
from ..discrete.kkt import CELL_ROWS, NL, Factored, Gather
from ..jit import c_library
from ..linalg.banded import apply_abs_csc, compiled_available
from ..linalg.border import BorderPattern, border_schur
from ..linalg.sparse import sparse_lu, symmetric_negative
from ..numerics import unique_sorted

__all__ = ["ContactFactor", "one_blas_thread", "solve_many", "summation", "full_from_local",
           "LocalGradient", "up", "up_transpose", "cell_gather", "jacobian_pattern",
           "apply_parts"]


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


def summation(rows: np.ndarray, cols: np.ndarray, nr: int, nc: int):
    """(inv, slots, indptr, indices) of triplets (rows, cols) of an nr x nc matrix:
    ``np.bincount(inv, values, minlength=slots)`` are the CSR nonzeros (duplicates
    summed in the triplets' order) of that pattern."""
    key = rows.astype(np.int64) * max(nc, 1) + cols
    order = np.argsort(key, kind="stable")
    first = np.concatenate([[True], np.diff(key[order]) != 0]) if len(key) else np.zeros(0, bool)
    slots = key[order][first]
    inv = np.empty(len(key), dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    counts = np.bincount(slots // max(nc, 1), minlength=nr) if len(slots) else np.zeros(nr, int)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    return inv, len(slots), indptr, (slots % max(nc, 1)).astype(np.int32)


def full_from_local(rows, cols, lptr, lind, k: int) -> list:
    """Index arrays into the nonzeros of the local part Dl (CSR lptr, lind) of the
    coordinates' gradient, with a zero appended, whose sum gives those (rows, cols) of
    D = U Dl (:func:`up`): an rt row's entry is Dl's, a zt row's the sum of Dl's in its
    column on its row and the zt rows after it (two at most)."""
    lr = np.repeat(np.arange(k), np.diff(lptr))
    odd = lr % 2 == 1
    # Dl's entries by (column, row parity, row); D's entries look up their column
    order = np.lexsort((lr, odd, lind))
    lo_r, lo_c, lo_odd = lr[order], lind[order], odd[order]
    grp = lo_c.astype(np.int64) * 2 + lo_odd
    grp_r = cols.astype(np.int64) * 2 + (rows % 2 == 1)
    start = np.searchsorted(grp, grp_r, side="left")
    stop = np.searchsorted(grp, grp_r, side="right")
    out = []
    for off in range(int(np.max(stop - start)) if len(rows) else 0):
        i = start + off
        ok = i < stop
        ii = np.minimum(i, len(order) - 1)
        ok &= np.where(rows % 2 == 1, lo_r[ii] >= rows, lo_r[ii] == rows)
        out.append(np.where(ok, order[ii], len(lind)))
    return out


_CELL_GATHERS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def cell_gather(kkt, n: int) -> Gather:
    """The part of ``kkt.cell_hessian_data`` that the curvature of zt fills: from the
    two per-cell arrays (psit, psit) and (psit, fs) of a cell Hessian (the (fs, fs) entry
    is zero) to J's nonzeros, the terms in the order that method sums them in (the
    others add zeros there), so that the values are the same (kept per KKT system)."""
    g = _CELL_GATHERS.get(kkt)
    if g is None:
        full = kkt._to_J
        row, cell = np.divmod(full.cols, n)
        q = row - CELL_ROWS["full"]["hess"].start
        i, j = np.divmod(q, NL)  # (entry i, j of the cell Hessian, in the LOCAL order)
        keep = ((q >= 0) & (q < NL * NL) & (i >= NL - 3) & (j >= NL - 3)
                & ~((i == NL - 1) & (j == NL - 1)))
        which = np.where((i < NL - 1) & (j < NL - 1), 0, 1)  # (psit, psit) or (psit, fs)
        g = _CELL_GATHERS[kkt] = Gather(full.rows[keep], (which * n + cell)[keep], full.size)
    return g


def jacobian_pattern(system, hb):
    """The structure of a ContactSystem's J (``ContactSystem._jacobian``) for the shell
    block's pattern: the order of the parts' values in its CSC data, its indices and
    indptr, and the positions taken from S and from Gp (and the gaps' rows): every entry
    the structure of the gaps can fill, zero or not."""
    N, k, mc, o = system.N, system.k, system.mc, system.o
    ind, ptr, _ = hb._pattern
    sP, sPi, sNu = N, N + k, N + 2 * k
    Dr, Dc = system._D_rows, system._D_indices
    ar = np.arange(k)
    iS, jS, aG, cG = [np.zeros(0, int)] * 4
    if system._kinds:
        C_all = [C for _, _, C, _ in system._kinds]
        iS = np.concatenate([np.broadcast_to(C[:, :, None], C.shape + C.shape[1:]).ravel()
                             for C in C_all])
        jS = np.concatenate([np.broadcast_to(C[:, None, :], C.shape + C.shape[1:]).ravel()
                             for C in C_all])
        key = unique_sorted(iS.astype(np.int64) * max(k, 1) + jS)
        iS, jS = key // max(k, 1), key % max(k, 1)
        aG = np.concatenate([np.broadcast_to(idx[:, None], C.shape).ravel()
                             for _, idx, C, _ in system._kinds])
        cG = np.concatenate([C.ravel() for C in C_all])
    am = np.arange(mc)
    rows = [ind, Dc, sP + iS, sP + ar, sP + cG, sPi + Dr, sPi + ar, sNu + aG]
    cols = [np.repeat(np.arange(N), np.diff(ptr)), sPi + Dr, sP + jS, sPi + ar, sNu + aG,
            Dc, sP + ar, sP + cG]
    if system.smoothing is not None:
        rows.append(sNu + am), cols.append(sNu + am)
    if o:
        iu = np.flatnonzero(system.uz)
        rows += [sPi + iu, np.full(len(iu), system.size - 1)]
        cols += [np.full(len(iu), system.size - 1), sPi + iu]
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    key = cols.astype(np.int64) * system.size + rows
    perm = np.argsort(key, kind="stable")
    if np.any(np.diff(key[perm]) == 0):
        raise RuntimeError("the contact Jacobian's parts overlap")
    counts = np.bincount(cols, minlength=system.size)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    return perm, rows[perm].astype(np.int32), indptr, (iS, jS), (aG, cG)


class LocalGradient:
    """The local part Dl of the coordinates' gradient (k x N, :mod:`.contact`) of one
    evaluation: its nonzeros ``data`` on the system's pattern ``(rows, cols, R, shape)``
    (CSR order; R sums a block of nonzero products by rows)."""

    __slots__ = ("data", "pattern")

    def __init__(self, data: np.ndarray, pattern: tuple):
        self.data, self.pattern = data, pattern

    def __matmul__(self, Y: np.ndarray) -> np.ndarray:
        rows, cols, R, (k, _) = self.pattern
        if Y.ndim == 1:
            return np.bincount(rows, self.data * Y[cols], minlength=k)
        prod = self.data[:, None] * Y[cols]
        if Y.shape[1] <= 4:  # (a few columns: summed as R would, without its overhead)
            out = np.empty((k, Y.shape[1]))
            for c in range(Y.shape[1]):
                out[:, c] = np.bincount(rows, prod[:, c], minlength=k)
            return out
        return R @ prod

    def rmatvec(self, v: np.ndarray) -> np.ndarray:
        """Dl^T v."""
        rows, cols, _, (_, N) = self.pattern
        return np.bincount(cols, self.data * v[rows], minlength=N)


def up(Y: np.ndarray) -> np.ndarray:
    """U Y: rows 1, 3, ... (the zt coordinates, points in ascending node order) summed
    over the points from each one on; the others unchanged (a new array)."""
    Y = np.array(Y, dtype=float)
    Y[1::2] = np.cumsum(Y[1::2][::-1], axis=0)[::-1]
    return Y


def up_transpose(y: np.ndarray) -> np.ndarray:
    """U^T y (:func:`up`): the zt entries summed over the points up to each one."""
    y = np.array(y, dtype=float)
    y[1::2] = np.cumsum(y[1::2], axis=0)
    return y


def _up_both(T: np.ndarray) -> np.ndarray:
    """U T U^T (:func:`up` on the rows, then on the columns), in place of T: the same
    sums as ``up(up(T).T).T``."""
    T[1::2] = np.cumsum(T[1::2][::-1], axis=0)[::-1]
    T[:, 1::2] = np.cumsum(T[:, 1::2][:, ::-1], axis=1)[:, ::-1]
    return T


def apply_parts(system, P, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J v, |J| |v|) of an evaluation P of a ContactSystem from the blocks of its
    ``_jacobian`` (the same terms, summed in another order), with the coordinates'
    gradient as the solves use it, D = U Dl, so |D| = U |Dl| (a bound on |U Dl|: the two
    terms a zt row may have in one cell can cancel): the backward error with respect to
    the entries of Dl."""
    N, k, mc = system.N, system.k, system.mc
    v = np.asarray(v, dtype=float)
    av = np.abs(v)
    z, Pv, piv, nuv = v[:N], v[system.sP], v[system.sPi], v[system.sNu]
    ind, ptr, _ = P.hb._pattern
    y, s = np.empty(system.size), np.empty(system.size)
    y[:N], s[:N] = apply_abs_csc(P.hb.data, ind, ptr, N, z)
    if k:
        Dl = P.Dl
        aDl = LocalGradient(np.abs(Dl.data), Dl.pattern)
        aP, api, anu = av[system.sP], av[system.sPi], av[system.sNu]
        y[:N] += Dl.rmatvec(up_transpose(piv))
        s[:N] += aDl.rmatvec(up_transpose(api))
        y[system.sP] = P.S @ Pv - piv - P.Gp.T @ nuv
        s[system.sP] = np.abs(P.S) @ aP + api + np.abs(P.Gp.T) @ anu
        y[system.sPi] = up(Dl @ z) - Pv
        s[system.sPi] = up(aDl @ av[:N]) + aP
        if mc:
            y[system.sNu] = P.row_gap @ Pv + P.diag * nuv
            s[system.sNu] = np.abs(P.row_gap) @ aP + np.abs(P.diag) * anu
        if system.o:
            zeta = v[system.sZ][0]
            y[system.sPi] += system.uz * zeta
            s[system.sPi] += system.uz * abs(zeta)
            y[system.sZ] = system.uz @ piv
            s[system.sZ] = system.uz @ api
    return y, s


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


_GETRS = sla.get_lapack_funcs("getrs", (np.zeros(1),))
_GETRF = sla.get_lapack_funcs("getrf", (np.zeros(1),))


def _lu_factor(R: np.ndarray) -> tuple:
    """``sla.lu_factor(R, check_finite=True)`` of a float64 square R: its
    LAPACK call without the wrapper's layers (the same factors; ValueError if R is not
    finite; an exactly singular R gives a zero pivot, which the caller tests)."""
    if not np.isfinite(R).all():
        raise ValueError("array must not contain infs or NaNs")
    lu, piv, info = _GETRF(R, overwrite_a=False)
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of getrf")
    return lu, piv


def border_pattern(system) -> BorderPattern:
    """The local gradient's pattern in the band order of the shell's block (kept with the
    system's structure, for every system of the same points:
    :func:`casshell.linalg.border.border_schur`)."""
    pat = system._border[0]
    if pat is None:
        indptr, indices = system._Dl_csr
        pat = system._border[0] = BorderPattern(indptr, indices, system.base.kkt._band.pos)
    return pat


class ContactFactor:
    """A ContactPoint's Jacobian ready to solve with: the banded LU of the shell's block
    and the dense LU of the Schur complement of the contact border
    (:mod:`casshell.continuation.contact`) with the coordinates' multipliers eliminated
    (k + mc + o unknowns: dP, dnu, dzeta; dpi follows from the coordinates'
    stationarity rows, whose block in dpi is -I), the complement itself (:attr:`A`)
    formed only for the inertia; SuperLU on the whole sparse matrix if either is
    singular.  The coordinates' block T = D Hb^-1 D^T of the complement comes from
    :func:`casshell.linalg.border.border_schur` (Hb symmetric; T = U Tl U^T with Tl of
    the local part Dl, each column solved only over the band rows it reaches), so that
    no N x k block is formed and a solve takes a second banded solve for the shell's
    part instead (Hb^-1 D^T dpi); without the compiled routine, Z = Hb^-1 D^T is solved
    and kept (:func:`solve_many`)."""

    def __init__(self, system, P):
        self.system, self.P = system, P
        self._y_mu = None
        s = system
        k, mc, o = s.k, s.mc, s.o
        self.sparse = None
        self._A = None
        try:
            self.hb = s.base.kkt.factor(P.hb)
            self.Z = None  # A^-1 D^T, formed only without the compiled border routine
            if k:
                Tl = border_schur(self.hb.lu, border_pattern(s), P.Dl.data)
                if Tl is not None:  # T = U (Dl Hb^-1 Dl^T) U^T, Hb symmetric
                    self.T = _up_both(Tl)
                else:
                    Dt = np.zeros((s.N, k))
                    Dt[s._D_indices, s._D_rows] = P.Ddata
                    self.Z = solve_many(self.hb, Dt)
                    self.T = up(P.Dl @ self.Z)
            else:
                self.Z, self.T = np.zeros((s.N, 0)), np.zeros((0, 0))
            # the border [[S, -I, -Gp^T, .], [-I, -T, ., u], [Gr, ., Dn, .], [., u^T, ., .]]
            # with dpi = S dP - Gp^T dnu - r1 eliminated (its block of -I: no pivot):
            # [[-(I + T S), T Gp^T, u], [Gr, Dn, .], [u^T S, -u^T Gp^T, .]] in (dP, dnu, dzeta)
            m = k + mc + o
            R = np.zeros((m, m))
            T, S, GpT = self.T, P.S, P.Gp.T
            R[:k, :k] = -(T @ S)
            R[:k, :k][np.diag_indices(k)] -= 1.0
            R[:k, k:k + mc] = T @ GpT
            R[k:k + mc, :k] = P.row_gap
            R[k:k + mc, k:k + mc] = np.diag(P.diag)
            if o:
                R[:k, -1] = s.uz
                R[-1, :k] = s.uz @ S
                R[-1, k:k + mc] = -(s.uz @ GpT)
            self.small = _lu_factor(R) if m else None
            if m and np.min(np.abs(np.diag(self.small[0]))) <= 1e-13 * max(1.0, np.max(np.abs(R))):
                raise np.linalg.LinAlgError("singular contact border")
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            self.sparse = sparse_lu(P.J)

    @property
    def A(self) -> np.ndarray:
        """The Schur complement of the shell's block (2k + mc + o square, symmetric
        without smoothing)."""
        if self._A is None:
            s, P = self.system, self.P
            k, mc, o = s.k, s.mc, s.o
            m = 2 * k + mc + o
            A = np.zeros((m, m))
            I = np.eye(k)
            A[:k, :k] = P.S
            A[:k, k:2 * k] = -I
            A[:k, 2 * k:2 * k + mc] = -P.Gp.T
            A[k:2 * k, :k] = -I
            A[k:2 * k, k:2 * k] = -self.T
            A[2 * k:2 * k + mc, :k] = P.row_gap
            A[2 * k:2 * k + mc, 2 * k:2 * k + mc] = np.diag(P.diag)
            if o:
                A[k:2 * k, -1] = s.uz
                A[-1, k:2 * k] = s.uz
            self._A = A
        return self._A

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self.sparse is not None:
            return self.sparse.solve(b)
        s = self.system
        N, k, mc = s.N, s.k, s.mc
        one = b.ndim == 1
        B = b[:, None] if one else b
        bz = B[:N]
        y0 = self._band_solve(bz)
        if self.small is None:
            return y0[:, 0] if one else y0
        r = B[N:]
        r1, r2 = r[:k], r[k:2 * k] - up(self.P.Dl @ y0)
        rhs = np.empty((k + mc + s.o, B.shape[1]))
        rhs[:k] = r2 - self.T @ r1
        rhs[k:k + mc] = r[2 * k:2 * k + mc]
        if s.o:
            rhs[-1] = r[-1] + s.uz @ r1
        red, _ = _GETRS(*self.small, rhs)  # (sla.lu_solve's LAPACK call, without its checks)
        dP, dnu = red[:k], red[k:k + mc]
        dpi = self.P.S @ dP - self.P.Gp.T @ dnu - r1
        if self.Z is not None:
            dz = y0 - self.Z @ dpi
        else:  # y0 - Hb^-1 D^T dpi, D^T = Dl^T U^T
            dpu = up_transpose(dpi)
            Dl = self.P.Dl
            Dtp = (Dl.rmatvec(dpu) if dpu.ndim == 1 else
                   np.column_stack([Dl.rmatvec(dpu[:, c]) for c in range(dpu.shape[1])]))
            dz = y0 - self._band_solve(Dtp)
        out = np.vstack([dz, dP, dpi, red[k:]])
        return out[:, 0] if one else out

    def _band_solve(self, X: np.ndarray) -> np.ndarray:
        """Hb^-1 X: a few right-hand sides one after the other, each by the banded
        factorisation's own one-column solve (reordered in C; the same values as the
        block solve, whose copies and reorderings of the block cost more for two
        columns than a second call)."""
        if X.ndim == 2 and 1 < X.shape[1] <= 4:
            out = np.empty(X.shape)
            for c in range(X.shape[1]):
                out[:, c] = self.hb.solve(np.ascontiguousarray(X[:, c]))
            return out
        return self.hb.solve(X)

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
            neg += symmetric_negative(self.A)
        return neg
