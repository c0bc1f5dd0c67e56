"""The first-order (KKT) equations of a discretised problem, for Newton's method.

For a :class:`~casshell.discretisation.Discretisation` on fixed nodes, the unknowns
are ``z = (x_free, lam)``: the unknowns not fixed by the pole conditions and the
multipliers of the compatibility constraints.  The equations are

    F(z; mu) = [ grad_x L(x, lam; mu) restricted to x_free ;  g(x) ] = 0,
    L = c * sum_i e_i + sum_i lam_i g_i   (the NLP's scaled objective and constraints),

with ``mu`` one scene parameter (``k``, ``w``, ...) as an extra unknown.  ``J = dF/dz``
is the symmetric KKT matrix; its inertia gives the stability of an equilibrium: the
number of negative eigenvalues of the Hessian of the Lagrangian reduced to the null
space of the constraint Jacobian is ``neig(J) - m`` for ``m`` constraints (Gould's
inertia theorem).  ``dF/dmu`` is exact: the intrinsic geometry and the moduli are
differentiated with respect to the scene parameter by CasADi.

Everything is evaluated cell by cell (one small SX function mapped over the intervals,
never expanded into one large graph) and assembled into scipy sparse matrices, so that
building costs milliseconds and an evaluation well under one.  Newton's method on F
follows unstable equilibria as readily as stable ones, which is what continuation
needs; IPOPT, a minimiser, finds the starting points.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .banded import band_factor, band_index, band_solve
from .discretisation import (Discretisation, cell_functions, geometry_function,
                             stationarity_units)
from .errors import InputError
from .jit import BufferedFunction, HotMap, compiled

__all__ = ["KKTSystem", "get_kkt", "KKTPoint", "Factored", "converged_step", "reduced_inertia",
           "smallest_reduced_eigenvalue"]


class KKTPoint:
    """F, J = dF/dz and dF/dmu at one (z, mu).  J can be given as the nonzeros of the
    system's fixed pattern (``data``, ``pattern``); the scipy matrix is then built only
    if asked for (Newton's banded solves need the nonzeros alone)."""

    def __init__(self, F: np.ndarray, J: sps.csc_matrix | None = None,
                 Fmu: np.ndarray | None = None, vals: np.ndarray | None = None,
                 cells: tuple | None = None, data: np.ndarray | None = None, pattern=None):
        self.F, self.Fmu = F, Fmu
        self.vals = vals  # the triplet values J was assembled from
        self.cells = cells  # per-interval (Lagrangian gradient, constraint gradient, lam)
        self._J, self._data, self._pattern = J, data, pattern

    @property
    def data(self) -> np.ndarray:
        """J's nonzeros (CSC order of its pattern)."""
        return self._data if self._data is not None else self._J.data

    @property
    def J(self) -> sps.csc_matrix:
        if self._J is None:
            ind, ptr, shape = self._pattern
            self._J = sps.csc_matrix((self._data, ind, ptr), shape=shape)
        return self._J


@dataclass(eq=False)
class KKTSystem:
    """KKT equations of ``disc`` with scene parameter ``param`` as continuation unknown;
    ``fixed`` marks the unknowns fixed by boundary conditions (pole nodes)."""

    disc: Discretisation
    param: str
    fixed: np.ndarray
    cells: ca.Function = field(init=False, repr=False)

    def __post_init__(self):
        disc, n = self.disc, self.disc.n
        names = disc.scene.names
        if self.param not in names:
            raise InputError(f"unknown continuation parameter {self.param!r}; "
                             f"scene {disc.scene.name!r} has {', '.join(names)}")
        self.index = names.index(self.param)
        kernels = _cell_kernels(disc.model)  # (SX, compiled) pairs
        # one stacked output (5 + 1 + 25 + 5 + 5 rows): one conversion to numpy per call
        self.cells = HotMap(kernels[0][0], n, kernels[0][1])
        self.cells_fixed = HotMap(kernels[1][0], n, kernels[1][1])  # without dF/dmu
        self.cells_residual = HotMap(kernels[2][0], n, kernels[2][1])  # F, cell energies
        geometry, geometry_fixed, self._ngeo = _geometry_kernels(disc.scene, disc.model,
                                                                 self.index)
        self.geometry = HotMap(geometry[0], n, geometry[1])
        self.geometry_fixed = HotMap(geometry_fixed[0], n, geometry_fixed[1])
        # index maps: cell-local unknown -> global x index -> z index (-1: fixed)
        i = np.arange(n)
        self.local = np.stack([i, i + 1, n + 1 + i, n + 2 + i, 2 * n + 2 + i])  # (5, n)
        free = np.flatnonzero(~self.fixed)
        self.free_idx, self.fix_idx = free, np.flatnonzero(self.fixed)
        self.nf, self.m = len(free), n
        zmap = -np.ones(disc.nx, dtype=int)
        zmap[free] = np.arange(self.nf)
        zl = zmap[self.local]  # (5, n)
        self._zl = zl
        # the cell Hessian is stored column-major: entry (a, b) at row b*5 + a
        rows_h = np.stack([zl[a] for b in range(5) for a in range(5)])
        cols_h = np.stack([zl[b] for b in range(5) for a in range(5)])
        lam_idx = self.nf + i
        self._pattern = (rows_h, cols_h, lam_idx)
        # fixed sparsity: assemble the values of J (duplicates summed) with one sparse
        # product, and the same for the bordered matrix [[J, F_mu], [row]]
        keep = zl >= 0
        kh = (rows_h >= 0) & (cols_h >= 0)
        lam_rows = np.broadcast_to(lam_idx, zl.shape)
        rows = np.concatenate([rows_h[kh], zl[keep], lam_rows[keep]])
        cols = np.concatenate([cols_h[kh], lam_rows[keep], zl[keep]])
        self._keep, self._kh = keep, kh
        N = self.nf + self.m
        self._J_asm = self._assembly(rows, cols, N, N)
        self._band = _BandLayout(self._J_asm, self._order_keys(), N)
        self._triplets = (rows, cols)
        # from the cell outputs (rows: grad 0-4, g 5, hess 6-30, dg 31-35, dgrad 36-40;
        # flattened row by row) to F, the nonzeros of J and dF/dmu: sparse products
        ar = np.arange(n)
        flat = lambda first, count: (first + np.arange(count))[:, None] * n + ar[None, :]
        self._vals_idx = np.concatenate([flat(6, 25)[kh], flat(31, 5)[keep], flat(31, 5)[keep]])
        A = self._J_asm[0]
        S = sps.csr_matrix((np.ones(len(self._vals_idx)), (np.arange(len(self._vals_idx)),
                                                           self._vals_idx)), shape=(A.shape[1], 36 * n))
        self._to_J = (A @ S).tocsr()
        rows_f = np.concatenate([zl[keep], self.nf + ar])
        cols_f = np.concatenate([flat(0, 5)[keep], 5 * n + ar])
        self._to_F = sps.csr_matrix((np.ones(len(rows_f)), (rows_f, cols_f)), shape=(N, 36 * n))
        self._to_F_only = sps.csr_matrix((np.ones(len(rows_f)), (rows_f, cols_f)),
                                         shape=(N, 12 * n))
        self._to_Fmu = sps.csr_matrix((np.ones(keep.sum()), (zl[keep], flat(36, 5)[keep])),
                                      shape=(N, 41 * n))

    def _order_keys(self) -> np.ndarray:
        """Position of each unknown of z along the midline: node i's rt and psit, then
        interval i's fs and multiplier.  In this order J is banded (half-bandwidth 5)."""
        n = self.disc.n
        i = np.arange(n + 1)
        kx = np.concatenate([4 * i, 4 * i + 1, 4 * i[:-1] + 2])
        return np.concatenate([kx[self.free_idx], 4 * np.arange(n) + 3])

    def factor(self, P: KKTPoint) -> "Factored":
        """P.J ready to solve with (see :class:`Factored`)."""
        return Factored(self, P)

    def negative_curvature(self, P: KKTPoint) -> int:
        """Number of negative eigenvalues of the reduced Hessian at P (see
        :func:`reduced_inertia`), with the symbolic LDL^T factorisation of J's fixed
        pattern done once; -1 if undetermined."""
        if "_inertia" not in self.__dict__:
            _, indices, indptr, shape = self._J_asm
            self._inertia = _Inertia(ca.Sparsity(shape[0], shape[1], indptr.tolist(),
                                                 indices.tolist()))
        return self._inertia.negative(P.data, self.m)

    @staticmethod
    def _assembly(rows, cols, nr, nc):
        """(matrix mapping triplet values to CSC data, indices, indptr) of a pattern."""
        M = sps.csc_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)), shape=(nr, nc))
        M.sum_duplicates()
        # which triplets land in which stored entry: rebuild with 0/1 weights
        key = cols.astype(np.int64) * nr + rows
        order_keys = np.unique(key)
        slot = np.searchsorted(order_keys, key)
        A = sps.csr_matrix((np.ones(len(rows)), (slot, np.arange(len(rows)))),
                           shape=(len(order_keys), len(rows)))
        indices = (order_keys % nr).astype(np.int32)
        cols_sorted = order_keys // nr
        indptr = np.searchsorted(cols_sorted, np.arange(nc + 1)).astype(np.int32)
        return A, indices, indptr, (nr, nc)

    # ----------------------------------------------------------- evaluation
    def data(self, nodes, pvec, derivative: bool = True):
        """(geo, dgeo/dmu) on the nodes for the parameter vector pvec (dgeo None
        without ``derivative``)."""
        if not derivative:
            geo = self.geometry_fixed(nodes[:-1][None], nodes[1:][None], pvec)
            self.disc.remember_geometry(nodes, pvec, geo)
            return geo, None
        out = self.geometry(nodes[:-1][None], nodes[1:][None], pvec)
        geo = out[: self._ngeo]
        self.disc.remember_geometry(nodes, pvec, geo)
        return geo, out[self._ngeo:]

    def evaluate(self, z, geo, dgeo, scale: float, xfix) -> KKTPoint:
        """F, J, dF/dmu at z for per-interval data geo (its mu-derivative dgeo; None:
        a fixed parameter, and dF/dmu is not computed)."""
        x = self.x_from(z, xfix)
        lam = z[self.nf:]
        u = x[self.local]
        if dgeo is None:
            out = self.cells_fixed(u, lam[None], geo, scale)
        else:
            out = self.cells(u, lam[None], geo, dgeo, scale)
        flat = out.ravel()
        head = flat[: 36 * self.disc.n]
        F = self._to_F @ head
        Fmu = vals = None
        if dgeo is not None:  # continuation: dF/dmu, and the values for bordered matrices
            Fmu = self._to_Fmu @ flat
            vals = flat[self._vals_idx]
        _, ind, ptr, shape = self._J_asm
        P = KKTPoint(F, None, Fmu, vals, (out[:5], out[31:36], lam), data=self._to_J @ head,
                     pattern=(ind, ptr, shape))
        if dgeo is None:
            P.energies = out[36]  # the cell energies (the NLP's cells before scaling)
        return P

    def rounding_floor(self, z: np.ndarray, geo, c: float, xfix, trials: int = 3,
                       ulps: float = 4.0) -> float:
        """How much the stationarity residual moves, in the units of
        :meth:`stationarity`, when z is perturbed by a few ulps (median of ``trials``):
        the level below which a residual is rounding, not an unconverged solution."""
        P0 = self.evaluate(z, geo, None, c, xfix)
        units = self._units(P0)
        rng = np.random.default_rng(0)
        eps = ulps * np.finfo(float).eps
        out = []
        for _ in range(trials):
            P = self.evaluate(z * (1 + eps * rng.choice((-1.0, 1.0), size=len(z))), geo,
                              None, c, xfix)
            out.append(float(np.max(np.abs(P.F[: self.nf] - P0.F[: self.nf]) / units)))
        return float(np.median(out))

    def _units(self, P: KKTPoint) -> np.ndarray:
        """Per free unknown: the unit of its entry of F in the relative stationarity
        measure (:func:`casshell.discretisation.stationarity_units`), from the energy
        and constraint terms of the cells."""
        grad, dg, lam = P.cells
        gg = dg * lam[None, :]
        keep = self._keep
        mag = np.bincount(self._zl[keep], weights=(np.abs(grad - gg) + np.abs(gg))[keep],
                          minlength=self.nf + self.m)[: self.nf]
        return stationarity_units(mag)

    def residual(self, z, geo, scale: float, xfix) -> KKTPoint:
        """F alone at z (no Jacobian: a Newton iteration's final check, enough for
        :meth:`stationarity`), with the cell energies (the NLP's cells before
        scaling, ``energies``)."""
        x = self.x_from(z, xfix)
        lam = z[self.nf:]
        out = self.cells_residual(x[self.local], lam[None], geo, scale)
        P = KKTPoint(self._to_F_only @ out.ravel(), cells=(out[:5], out[7:12], lam))
        P.energies = out[6]
        return P

    def stationarity(self, P: KKTPoint) -> tuple[float, float]:
        """The KKT check of :meth:`Discretisation.stationarity` (per-unknown relative
        stationarity, max compatibility residual) from the cell terms of P: each
        entry of the Lagrangian gradient against the sum of the absolute values of the
        energy and constraint terms that cancel in it."""
        rel = float(np.max(np.abs(P.F[: self.nf]) / self._units(P)))
        return rel, float(np.max(np.abs(P.F[self.nf:])))

    def bordered(self, P: KKTPoint, row: np.ndarray) -> sps.csc_matrix:
        """[[J, F_mu], [row]] of pseudo-arclength continuation, on a fixed pattern."""
        A, ind, ptr, shape = self._bordered_assembly()
        return sps.csc_matrix((A @ np.concatenate([P.vals, P.Fmu, row]), ind, ptr), shape=shape)

    def _bordered_assembly(self):
        """The fixed pattern of [[J, F_mu], [row]] (built on first use: only SuperLU's
        fallback for bordered systems needs the matrix)."""
        if "_B_asm" not in self.__dict__:
            rows, cols = self._triplets
            N = self.nf + self.m
            rb = np.concatenate([rows, np.arange(N), np.full(N + 1, N)])
            cb = np.concatenate([cols, np.full(N, N), np.arange(N + 1)])
            self._B_asm = self._assembly(rb, cb, N + 1, N + 1)
        return self._B_asm

    # ----------------------------------------------------------- conversions
    def z_from(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(x)[self.free_idx], np.asarray(lam)])

    def x_from(self, z: np.ndarray, xfix: np.ndarray) -> np.ndarray:
        x = np.empty(self.disc.nx)
        x[self.free_idx] = z[: self.nf]
        x[self.fix_idx] = xfix
        return x

    def weights(self) -> np.ndarray:
        """Arclength metric on w = (z, mu): RMS of the shape unknowns and the parameter;
        the multipliers do not count."""
        w = np.zeros(self.nf + self.m + 1)
        w[: self.nf] = 1.0 / self.nf
        w[-1] = 1.0
        return w


class _BandLayout:
    """Where each stored entry of J (fixed CSC pattern) goes in the band storage of the
    matrix reordered along the midline (casshell.banded)."""

    def __init__(self, asm, keys: np.ndarray, N: int):
        _, indices, indptr, _ = asm
        order = np.argsort(keys, kind="stable")  # new position -> z index
        pos = np.empty(N, dtype=np.int64)
        pos[order] = np.arange(N)
        cols = np.repeat(np.arange(N), np.diff(indptr))
        pr, pc = pos[indices], pos[cols]
        self.kl = self.ku = int(np.max(np.abs(pr - pc)))
        self.width = 2 * self.kl + self.ku + 1
        self.flat = band_index(pr, pc, N, self.kl, self.ku)
        self.order, self.pos, self.N = order, pos, N

    def factor(self, data: np.ndarray) -> "BandedLU":
        ab = np.zeros((self.N, self.width))
        ab.ravel()[self.flat] = data
        piv = band_factor(ab, self.N, self.kl, self.ku)
        return BandedLU(self, ab, piv)


class BandedLU:
    """A banded LU factorisation (partial pivoting) of a reordered KKT matrix."""

    def __init__(self, layout: _BandLayout, lu, piv):
        self.layout, self.lu, self.piv = layout, lu, piv

    def solve(self, b: np.ndarray) -> np.ndarray:
        L = self.layout
        b = np.asarray(b, dtype=float)
        x = band_solve(self.lu, self.piv, L.N, L.kl, L.ku, b[L.order])
        out = np.empty_like(x)
        out[L.order] = x
        return out


class Factored:
    """J of one KKT point, factorised once for all its solves: banded LU with partial
    pivoting in the midline ordering (half-bandwidth 5; casshell.banded), backward
    error at rounding level (CasADi's LDL^T and QR, tried, were not: residuals 1e-3
    and 1e-6), a fraction of a millisecond at n = 400 against 1.3 ms for SuperLU."""

    def __init__(self, system: KKTSystem, P: KKTPoint):
        self.P = P
        self.lu = system._band.factor(P.data)

    def solve(self, b: np.ndarray) -> np.ndarray:
        """J^-1 b for b of shape (N,) or (N, k)."""
        return self.lu.solve(b)

    def solve_bordered(self, Fmu: np.ndarray, row: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """Solve [[J, Fmu], [row]] w = rhs by block elimination and one step of iterative
        refinement on the bordered residual (which repairs the elimination's loss of
        accuracy as J becomes singular at a fold).  LinAlgError if singular."""
        if not np.any(row[:-1]) and row[-1] != 0:  # the parameter is fixed: one solve
            wm = rhs[-1] / row[-1]
            if Fmu is None:  # not computed: a step at a fixed parameter (wm at rounding)
                return np.append(self.solve(rhs[:-1]), wm)
            return np.append(self.solve(rhs[:-1] - Fmu * wm), wm)

        J = self.P.J

        def eliminate(r):
            y = self.solve(np.stack([r[:-1], Fmu], axis=1))
            denom = row[-1] - row[:-1] @ y[:, 1]
            if denom == 0 or not np.isfinite(denom):
                raise np.linalg.LinAlgError("singular bordered matrix")
            wm = (r[-1] - row[:-1] @ y[:, 0]) / denom
            return np.append(y[:, 0] - y[:, 1] * wm, wm)

        w = eliminate(rhs)
        w = w + eliminate(rhs - np.append(J @ w[:-1] + Fmu * w[-1], row @ w))
        return w


def converged_step(dw: np.ndarray, w: np.ndarray, last_step: float) -> bool:
    """Whether the Newton update dw (just applied to w) ends the iteration: it is at
    rounding level, or it is small (1e-7) and at most 1e-2 of the previous update, so
    that quadratic convergence leaves an error of order its square."""
    step = float(np.max(np.abs(dw)))
    size = 1 + float(np.max(np.abs(w)))
    return step <= 1e-11 * size or (step <= 1e-7 * size and step <= 1e-2 * last_step)


class _Inertia:
    """CasADi's sparse LDL^T on a fixed pattern (symbolic factorisation done once): the
    inertia of a KKT matrix J = [[H, A^T], [A, 0]] gives the number of negative
    eigenvalues of the reduced Hessian, neig(J) - m for m constraints (Gould)."""

    def __init__(self, sp: ca.Sparsity):
        self.sp = sp
        self.ldl = ca.Linsol("kkt_ldl", "ldl", sp)
        self.ldl.sfact(ca.DM(sp, 1.0))

    def negative(self, data: np.ndarray, m: int) -> int:
        """neig(J) - m for J with nonzeros ``data`` (CSC order); -1 if undetermined."""
        try:
            A = ca.DM(self.sp, data)
            self.ldl.nfact(A)
            return int(self.ldl.neig(A)) - m
        except RuntimeError:
            return -1


def reduced_inertia(J: sps.spmatrix, m: int) -> int:
    """Number of negative eigenvalues of the reduced Hessian, from the inertia of the
    KKT matrix J = [[H, A^T], [A, 0]] (m constraints): neig(J) - m; -1 if undetermined."""
    Jc = sps.csc_matrix(J)
    Jc.sort_indices()
    sp = ca.Sparsity(Jc.shape[0], Jc.shape[1], Jc.indptr.tolist(), Jc.indices.tolist())
    try:
        inertia = _Inertia(sp)
    except RuntimeError:
        return -1
    return inertia.negative(Jc.data, m)


def smallest_reduced_eigenvalue(J: sps.spmatrix, nf: int, lu=None, iterations: int = 50,
                                rtol: float = 1e-10) -> float:
    """Eigenvalue of smallest magnitude of the reduced Hessian (Euclidean metric on the
    first nf unknowns of J = [[H, A^T], [A, 0]]), by inverse iteration with KKT solves:
    solving J [v; y] = [u; 0] gives v = Z (Z^T H Z)^-1 Z^T u for an orthonormal null-space
    basis Z of A.  ``lu``: a factorisation of J with ``solve`` (:meth:`KKTSystem.factor`),
    else SuperLU's.  Returns 0 if J is singular."""
    if lu is None:
        try:
            lu = spla.splu(sps.csc_matrix(J))
        except RuntimeError:
            return 0.0
    H = sps.csr_matrix(J)[:nf, :nf]
    v = np.random.default_rng(0).standard_normal(nf)
    lam_old, lam = np.inf, 0.0
    rhs = np.zeros(J.shape[0])
    for _ in range(iterations):
        rhs[:nf] = v / np.linalg.norm(v)
        v = lu.solve(rhs)[:nf]
        if not np.all(np.isfinite(v)) or not np.any(v):
            return 0.0
        v /= np.linalg.norm(v)
        lam = float(v @ (H @ v))
        if abs(lam - lam_old) <= rtol * abs(lam):
            break
        lam_old = lam
    return lam


@lru_cache(maxsize=8)
def _cell_kernels(model) -> tuple:
    """One interval's KKT terms, compiled (per model, once per process): gradient of the
    Lagrangian, constraint, Hessian, constraint gradient, and (first function only)
    the derivative of the gradient along the per-interval data (for dF/dmu); third,
    the gradient, constraint, energy and constraint gradient alone.  Each as a pair
    (SX function, compiled copy)."""
    core, _ = cell_functions(model)
    ngeo = core.size1_in(5)
    u = ca.SX.sym("u", 5)
    lam = ca.SX.sym("lam")
    geo = ca.SX.sym("geo", ngeo)
    dgeo = ca.SX.sym("dgeo", ngeo)
    c = ca.SX.sym("c")
    e, g = core(*ca.vertsplit(u), geo)
    ell = c * e + lam * g
    grad = ca.gradient(ell, u)
    hess = ca.jacobian(grad, u)
    dg = ca.gradient(g, u)
    dgrad = ca.jtimes(grad, geo, dgeo)
    rows = [grad, g, ca.vec(ca.densify(hess)), dg]
    sx = (ca.Function("kkt_cells", [u, lam, geo, dgeo, c], [ca.densify(ca.vertcat(*rows, dgrad))]),
          ca.Function("kkt_cells_fixed", [u, lam, geo, c],
                      [ca.densify(ca.vertcat(*rows, e))]),  # + the cell energy
          # F alone (and the cell energy): the check that ends a Newton iteration
          ca.Function("kkt_residual", [u, lam, geo, c], [ca.densify(ca.vertcat(grad, g, e, dg))]))
    return tuple((f, compiled(f)) for f in sx)


@lru_cache(maxsize=32)
def _geometry_kernels(scene, model, index: int) -> tuple:
    """One interval's data and its derivative along scene parameter ``index``, and the
    data alone, as (SX function, compiled copy) pairs (per scene, model and parameter,
    once per process), and the number of data rows."""
    sa, sb = ca.SX.sym("sa"), ca.SX.sym("sb")
    pv = ca.SX.sym("p", len(scene.names))
    out = geometry_function(scene, model)(sa, sb, pv)
    dout = ca.jacobian(out, pv)[:, index]
    f = ca.Function("kkt_geometry", [sa, sb, pv], [ca.densify(ca.vertcat(out, dout))])
    f_fixed = ca.Function("kkt_geometry_fixed", [sa, sb, pv], [ca.densify(out)])
    return (f, compiled(f)), (f_fixed, compiled(f_fixed)), out.numel()


@lru_cache(maxsize=32)
def _cached(disc: Discretisation, param: str, fixed_key: bytes) -> KKTSystem:
    return KKTSystem(disc, param, np.frombuffer(fixed_key, dtype=bool).copy())


_ANY_PARAMETER: dict = {}  # (disc, fixed pattern) -> a KKT system in some parameter


def clear_caches() -> None:
    """Forget every cached KKT system (benchmarks of first-call costs)."""
    _cached.cache_clear()
    _ANY_PARAMETER.clear()


def get_kkt(disc: Discretisation, param: str | None, nodes: np.ndarray) -> KKTSystem:
    """The cached KKT system of ``disc`` for continuation in ``param``; ``None``: for
    Newton's method at fixed parameters, where the continued parameter does not matter
    (any system already built for this mesh pattern serves)."""
    lbx, ubx = disc.bounds(nodes)
    key = (lbx == ubx).tobytes()
    if param is None:
        K = _ANY_PARAMETER.get((disc, key))
        if K is not None:
            return K
        param = disc.scene.names[0]
    K = _cached(disc, param, key)
    if len(_ANY_PARAMETER) > 64:
        _ANY_PARAMETER.clear()
    _ANY_PARAMETER[(disc, key)] = K
    return K
