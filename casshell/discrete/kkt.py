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
never expanded into one large graph) and assembled by fixed index sums (:class:`Gather`)
into the nonzeros of J's fixed pattern, so that building costs milliseconds and an
evaluation well under one; a scipy sparse matrix is made only where one is asked for
(:attr:`KKTPoint.J`, :meth:`KKTSystem.bordered`: scipy is not loaded by a solve).
Newton's method on F follows unstable equilibria as readily as stable ones, which is
what continuation needs; IPOPT, a minimiser, finds the starting points.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:  # annotations only: a solve does not load scipy
    import scipy.sparse

from ..errors import InputError
from ..jit import compiled
from ..kernels import HotMap
from ..linalg.banded import BandLayout
from ..linalg.inertia import Inertia
from ..numerics import rounding_floor
from .assembly import Gather, csc_assembly
from .boxscheme import Discretisation, cell_functions, geometry_function, stationarity_units
from .layout import LOCAL, Blocks, KKTLayout

__all__ = ["KKTSystem", "get_kkt", "KKTPoint", "Factored", "Gather", "CELL_ROWS"]

NL = len(LOCAL)
#: rows of the per-cell KKT kernels: Lagrangian gradient, constraint, Hessian (column
#: major), constraint gradient, then the derivative of the gradient along the data
#: (continuation) or the cell energy (fixed parameters)
CELL_ROWS = {
    "full": Blocks(("grad", NL), ("g", 1), ("hess", NL * NL), ("dg", NL), ("dgrad", NL)),
    "fixed": Blocks(("grad", NL), ("g", 1), ("hess", NL * NL), ("dg", NL), ("energy", 1)),
    "residual": Blocks(("grad", NL), ("g", 1), ("energy", 1), ("dg", NL)),
}


class KKTPoint:
    """F, J = dF/dz and dF/dmu at one (z, mu).  J can be given as the nonzeros of the
    system's fixed pattern (``data``, ``pattern``); the scipy matrix is then built only
    if asked for (Newton's banded solves need the nonzeros alone).  ``cells`` holds
    the per-cell (Lagrangian gradient, constraint gradient, multiplier) of the
    stationarity measure, ``energies`` the cell energies where computed."""

    def __init__(self, F: np.ndarray, J: scipy.sparse.csc_matrix | None = None,
                 Fmu: np.ndarray | None = None, vals: np.ndarray | None = None,
                 cells: tuple | None = None, data: np.ndarray | None = None, pattern=None,
                 energies: np.ndarray | None = None, source: tuple | None = None):
        self.F, self.Fmu = F, Fmu
        self.vals = vals  # the triplet values J was assembled from
        self.cells = cells
        self.energies = energies
        self._J, self._data, self._pattern = J, data, pattern
        # (gather, x): J's nonzeros are gather @ x, summed when first asked for (a
        # banded factorisation assembles its band from x directly)
        self.source = source

    @property
    def data(self) -> np.ndarray:
        """J's nonzeros (CSC order of its pattern)."""
        if self._data is None and self._J is None and self.source is not None:
            gather, x = self.source
            self._data = gather @ x
        return self._data if self._data is not None else self._J.data

    @property
    def J(self) -> scipy.sparse.csc_matrix:
        if self._J is None:
            import scipy.sparse as sps  # deferred (casshell._layers.DEFERRED)

            ind, ptr, shape = self._pattern
            self._J = sps.csc_matrix((self.data, ind, ptr), shape=shape)
        return self._J


@dataclass(eq=False)
class KKTSystem:
    """KKT equations of ``disc`` with scene parameter ``param`` as continuation unknown;
    ``fixed`` marks the unknowns fixed by boundary conditions (pole nodes)."""

    disc: Discretisation
    param: str
    fixed: np.ndarray
    z: KKTLayout = field(init=False)

    def __post_init__(self):
        disc, n = self.disc, self.disc.n
        names = disc.scene.names
        if self.param not in names:
            raise InputError(f"unknown continuation parameter {self.param!r}; "
                             f"scene {disc.scene.name!r} has {', '.join(names)}")
        self.index = names.index(self.param)
        kernels = _cell_kernels(disc.model)  # (SX, compiled) pairs
        self.cells = HotMap(kernels["full"][0], n, kernels["full"][1])
        self.cells_fixed = HotMap(kernels["fixed"][0], n, kernels["fixed"][1])
        self.cells_residual = HotMap(kernels["residual"][0], n, kernels["residual"][1])
        geometry, geometry_fixed = _geometry_kernels(disc.scene, disc.model)
        self._unit = np.eye(len(names))[self.index]  # default direction: param alone
        self.geometry = HotMap(geometry[0], n, geometry[1])
        self.geometry_fixed = HotMap(geometry_fixed[0], n, geometry_fixed[1])
        self.z = zl = KKTLayout(disc.layout, self.fixed)
        self.nf, self.m, self.free_idx, self.fix_idx = zl.nf, zl.m, zl.free_idx, zl.fix_idx
        cz = zl.cell_z  # (5, n)
        # the cell Hessian is stored column-major: entry (a, b) at row b*5 + a
        rows_h = np.stack([cz[a] for b in range(NL) for a in range(NL)])
        cols_h = np.stack([cz[b] for b in range(NL) for a in range(NL)])
        keep = cz >= 0
        kh = (rows_h >= 0) & (cols_h >= 0)
        lam_rows = np.broadcast_to(zl.lam_idx, cz.shape)
        rows = np.concatenate([rows_h[kh], cz[keep], lam_rows[keep]])
        cols = np.concatenate([cols_h[kh], lam_rows[keep], cz[keep]])
        self._keep = keep
        self._keep_flat = np.flatnonzero(keep.ravel())
        self._keep_z = cz.ravel()[self._keep_flat]
        # z = (x_free, lam) and the fixed values side by side, zx = [z[:nf], xfix]: where
        # each unknown of x is in zx, and each cell's local unknowns
        self._x_in_zx = np.empty(disc.layout.nx, dtype=np.intp)
        self._x_in_zx[self.free_idx] = np.arange(self.nf)
        self._x_in_zx[self.fix_idx] = self.nf + np.arange(len(self.fix_idx))
        self._cells_in_zx = self._x_in_zx[disc.layout.cell_dofs]
        N = zl.N
        self._J_asm = csc_assembly(rows, cols, N, N)
        self._band = BandLayout(self._J_asm[1], self._J_asm[2], zl.band_keys(), N)
        self._triplets = (rows, cols)
        # from the cell outputs (flattened row by row) to F, the nonzeros of J and
        # dF/dmu: fixed sparse products
        full = CELL_ROWS["full"]
        self._vals_idx = np.concatenate([full.flat("hess", n)[kh], full.flat("dg", n)[keep],
                                         full.flat("dg", n)[keep]])
        A = self._J_asm[0]
        self._head = full["dg"].stop * n  # Hessian and constraint gradient: the same
        #                                   rows of the full and the fixed kernels
        self._to_J = A.then(self._vals_idx)
        # the same sums straight into the band of a factorisation (compiled only)
        self._J_terms = self._band.terms(np.concatenate([r for r, _ in self._to_J._groups]),
                                         np.concatenate([c for _, c in self._to_J._groups]))
        rows_f = np.concatenate([cz[keep], zl.lam_idx])
        self._to_F = {kind: Gather(rows_f, np.concatenate([b.flat("grad", n)[keep],
                                                           b.flat("g", n)[0]]), N)
                      for kind, b in CELL_ROWS.items()}
        self._to_Fmu = Gather(cz[keep], full.flat("dgrad", n)[keep], N)

    def cell_hessian_data(self, hess: np.ndarray) -> np.ndarray:
        """J's nonzeros (in the order of :attr:`KKTPoint.data`) of extra per-cell terms
        of the Hessian of the Lagrangian, ``hess`` of shape (5, 5, n) in the cells'
        local order :data:`LOCAL` (a contact constraint's curvature)."""
        full = CELL_ROWS["full"]
        out = np.zeros((full["dg"].stop, self.disc.n))
        out[full["hess"]] = np.asarray(hess).transpose(1, 0, 2).reshape(NL * NL, -1)
        return self._to_J @ out.ravel()

    def units(self, P: KKTPoint) -> np.ndarray:
        """Per free unknown: the unit of its entry of F in the relative stationarity
        measure (the magnitudes of the terms that cancel in it)."""
        return self._units(P)

    def factor(self, P: KKTPoint) -> "Factored":
        """P.J ready to solve with (see :class:`Factored`)."""
        return Factored(self, P)

    def negative_curvature(self, P: KKTPoint) -> int:
        """Number of negative eigenvalues of the reduced Hessian at P (inertia of J,
        Gould's theorem): by banded LDL^T in the midline ordering where its pivots are
        clearly away from zero, else by a sparse LDL^T with the symbolic factorisation of
        J's fixed pattern done once; -1 if undetermined."""
        neg = self._band.negative_pivots(P.data)
        if neg >= 0:
            return neg - self.m
        if "_inertia" not in self.__dict__:
            _, indices, indptr, shape = self._J_asm
            self._inertia = Inertia(indices, indptr, shape)
        return self._inertia.negative(P.data, self.m)

    # ----------------------------------------------------------- evaluation
    def data(self, nodes, pvec, derivative: bool = True, direction=None):
        """(geo, dgeo/dmu) on the nodes for the parameter vector pvec (dgeo None
        without ``derivative``); ``direction``: d pvec/d mu (default the unit vector of
        the parameter; with derived parameters following it, theirs too)."""
        if not derivative:
            geo = self.geometry_fixed(nodes[:-1][None], nodes[1:][None], pvec)
            self.disc.remember_geometry(nodes, pvec, geo)
            return geo, None
        out = self.geometry(nodes[:-1][None], nodes[1:][None], pvec,
                            self._unit if direction is None else direction)
        ngeo = self.disc.ngeo
        geo = out[:ngeo]
        self.disc.remember_geometry(nodes, pvec, geo)
        return geo, out[ngeo:]

    def _local(self, z, xfix):
        nf = self.nf
        zx = np.concatenate((z[:nf], xfix))
        return zx[self._cells_in_zx], z[nf: self.z.N]

    def x_part(self, z: np.ndarray, xfix: np.ndarray, where: slice) -> np.ndarray:
        """``x_from(z, xfix)[where]`` without building x."""
        return np.concatenate((z[: self.nf], xfix))[self._x_in_zx[where]]

    def evaluate(self, z, geo, dgeo, scale: float, xfix) -> KKTPoint:
        """F, J, dF/dmu at z for per-interval data geo (its mu-derivative dgeo; None:
        a fixed parameter, and dF/dmu is not computed)."""
        u, lam = self._local(z, xfix)
        kind = "fixed" if dgeo is None else "full"
        rows = CELL_ROWS[kind]
        if dgeo is None:
            out = self.cells_fixed(u, lam[None], geo, scale)
        else:
            out = self.cells(u, lam[None], geo, dgeo, scale)
        flat = out.ravel()
        Fmu = vals = energies = None
        if dgeo is not None:  # continuation: dF/dmu, and the values for bordered matrices
            Fmu = self._to_Fmu @ flat
            vals = flat[self._vals_idx]
        else:
            energies = out[rows.row("energy")]  # the NLP's cells before scaling
        _, ind, ptr, shape = self._J_asm
        return KKTPoint(self._to_F[kind] @ flat, None, Fmu, vals,
                        (out[rows["grad"]], out[rows["dg"]], lam),
                        pattern=(ind, ptr, shape), energies=energies,
                        source=(self._to_J, flat[: self._head]))

    def residual(self, z, geo, scale: float, xfix) -> KKTPoint:
        """F alone at z (no Jacobian: a Newton iteration's final check, enough for
        :meth:`stationarity`), with the cell energies."""
        u, lam = self._local(z, xfix)
        rows = CELL_ROWS["residual"]
        out = self.cells_residual(u, lam[None], geo, scale)
        return KKTPoint(self._to_F["residual"] @ out.ravel(),
                        cells=(out[rows["grad"]], out[rows["dg"]], lam),
                        energies=out[rows.row("energy")])

    def _units(self, P: KKTPoint) -> np.ndarray:
        """Per free unknown: the unit of its entry of F in the relative stationarity
        measure (:func:`casshell.discrete.boxscheme.stationarity_units`), from the energy
        and constraint terms of the cells."""
        grad, dg, lam = P.cells
        gg = dg * lam[None, :]
        terms = np.abs(grad - gg)
        terms += np.abs(gg)
        mag = np.bincount(self._keep_z, weights=terms.ravel()[self._keep_flat],
                          minlength=self.z.N)[: self.nf]
        return stationarity_units(mag)

    def stationarity_floor(self, z, geo, scale: float, xfix) -> float:
        """The rounding floor of :meth:`stationarity` at z: how much the measure moves
        when z is perturbed by a few ulps (:func:`casshell.numerics.rounding_floor`)."""
        P0 = self.evaluate(z, geo, None, scale, xfix)
        units, nf = self._units(P0), self.nf
        return rounding_floor(lambda zp: np.max(np.abs(
            self.evaluate(zp, geo, None, scale, xfix).F[:nf] - P0.F[:nf]) / units), z)

    def stationarity(self, P: KKTPoint) -> tuple[float, float]:
        """The KKT check of :meth:`IpoptNLP.stationarity` (per-unknown relative
        stationarity, max compatibility residual) from the cell terms of P: each
        entry of the Lagrangian gradient against the sum of the absolute values of the
        energy and constraint terms that cancel in it."""
        F, nf = P.F, self.nf
        rel = float((np.abs(F[:nf]) / self._units(P)).max())
        return rel, float(np.abs(F[nf:]).max())

    def bordered(self, P: KKTPoint, row: np.ndarray) -> scipy.sparse.csc_matrix:
        """[[J, F_mu], [row]] of pseudo-arclength continuation, on a fixed pattern."""
        import scipy.sparse as sps  # deferred (casshell._layers.DEFERRED)

        A, ind, ptr, shape = self._bordered_assembly()
        return sps.csc_matrix((A @ np.concatenate([P.vals, P.Fmu, row]), ind, ptr), shape=shape)

    def _bordered_assembly(self):
        """The fixed pattern of [[J, F_mu], [row]] (built on first use: only SuperLU's
        fallback for bordered systems needs the matrix)."""
        if "_B_asm" not in self.__dict__:
            rows, cols = self._triplets
            N = self.z.N
            rb = np.concatenate([rows, np.arange(N), np.full(N + 1, N)])
            cb = np.concatenate([cols, np.full(N, N), np.arange(N + 1)])
            self._B_asm = csc_assembly(rb, cb, N + 1, N + 1)
        return self._B_asm

    # ----------------------------------------------------------- conversions
    def z_from(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        return self.z.z_from(x, lam)

    def x_from(self, z: np.ndarray, xfix: np.ndarray) -> np.ndarray:
        return self.z.x_from(z, xfix)

    def weights(self) -> np.ndarray:
        return self.z.weights()


class Factored:
    """J of one KKT point, factorised once for all its solves: banded LU with partial
    pivoting in the midline ordering (half-bandwidth 5; :mod:`casshell.linalg.banded`),
    backward error at rounding level (CasADi's LDL^T and QR, tried, were not: residuals
    1e-3 and 1e-6), a fraction of a millisecond at n = 400 against 1.3 ms for SuperLU.
    A point evaluated by its system has its band assembled from the cell outputs
    directly (the same sums as its nonzeros, which are then not formed)."""

    def __init__(self, system: KKTSystem, P: KKTPoint):
        self.P = P
        source = getattr(P, "source", None)
        if system._J_terms is not None and source is not None and source[0] is system._to_J \
                and P._data is None and P._J is None:
            self.lu = system._band.factor_sum(system._J_terms, source[1])
        else:
            self.lu = system._band.factor(P.data)
        self._y_mu = None  # (Fmu, J^-1 Fmu) of the bordered solves

    def solve(self, b: np.ndarray) -> np.ndarray:
        """J^-1 b for b of shape (N,) or (N, k)."""
        return self.lu.solve(b)

    def solve_bordered(self, Fmu: np.ndarray, row: np.ndarray, rhs: np.ndarray,
                       refinements: int = 1) -> np.ndarray:
        """Solve [[J, Fmu], [row]] w = rhs by block elimination and ``refinements`` steps
        of iterative refinement on the bordered residual (which repair the elimination's
        loss of accuracy as J becomes singular at a fold).  LinAlgError if singular."""
        if not np.any(row[:-1]) and row[-1] != 0:  # the parameter is fixed: one solve
            wm = rhs[-1] / row[-1]
            if Fmu is None:  # not computed: a step at a fixed parameter (wm at rounding)
                return np.append(self.solve(rhs[:-1]), wm)
            return np.append(self.solve(rhs[:-1] - Fmu * wm), wm)

        def eliminate(r):
            if self._y_mu is not None and self._y_mu[0] is Fmu:  # J^-1 Fmu: solved once
                y1 = self._y_mu[1]
                y0 = self.solve(r[:-1]) if np.any(r[:-1]) else np.zeros_like(y1)
            else:
                y = self.solve(np.stack([r[:-1], Fmu], axis=1))
                y0, y1 = y[:, 0], y[:, 1]
                self._y_mu = (Fmu, y1)
            denom = row[-1] - row[:-1] @ y1
            if denom == 0 or not np.isfinite(denom):
                raise np.linalg.LinAlgError("singular bordered matrix")
            wm = (r[-1] - row[:-1] @ y0) / denom
            return np.append(y0 - y1 * wm, wm)

        w = eliminate(rhs)
        for _ in range(refinements):
            J = self.P.J
            w = w + eliminate(rhs - np.append(J @ w[:-1] + Fmu * w[-1], row @ w))
        return w


@lru_cache(maxsize=8)
def _cell_kernels(model) -> dict:
    """One interval's KKT terms (rows :data:`CELL_ROWS`), compiled (per model, once per
    process), each as a pair (SX function, compiled copy)."""
    core, _ = cell_functions(model)
    ngeo = core.size1_in(NL)
    u = ca.SX.sym("u", NL)
    lam = ca.SX.sym("lam")
    geo = ca.SX.sym("geo", ngeo)
    dgeo = ca.SX.sym("dgeo", ngeo)
    c = ca.SX.sym("c")
    e, g = core(*ca.vertsplit(u), geo)
    ell = c * e + lam * g
    grad = ca.gradient(ell, u)
    terms = {"grad": grad, "g": g, "hess": ca.vec(ca.densify(ca.jacobian(grad, u))),
             "dg": ca.gradient(g, u), "dgrad": ca.jtimes(grad, geo, dgeo), "energy": e}

    def stacked(kind):
        return ca.densify(ca.vertcat(*[terms[name] for name in CELL_ROWS[kind].names]))

    sx = {"full": ca.Function("kkt_cells", [u, lam, geo, dgeo, c], [stacked("full")]),
          "fixed": ca.Function("kkt_cells_fixed", [u, lam, geo, c], [stacked("fixed")]),
          # F alone (and the cell energy): the check that ends a Newton iteration
          "residual": ca.Function("kkt_residual", [u, lam, geo, c], [stacked("residual")])}
    return {k: (f, compiled(f)) for k, f in sx.items()}


@lru_cache(maxsize=32)
def _geometry_kernels(scene, model) -> tuple:
    """One interval's data and its derivative along a direction ``dp`` in the scene
    parameters (an input), and the data alone, as (SX function, compiled copy) pairs
    (per scene and model, once per process)."""
    sa, sb = ca.SX.sym("sa"), ca.SX.sym("sb")
    pv = ca.SX.sym("p", len(scene.names))
    dp = ca.SX.sym("dp", len(scene.names))
    out = geometry_function(scene, model)(sa, sb, pv)
    dout = ca.jtimes(out, pv, dp)
    f = ca.Function("kkt_geometry", [sa, sb, pv, dp], [ca.densify(ca.vertcat(out, dout))])
    f_fixed = ca.Function("kkt_geometry_fixed", [sa, sb, pv], [ca.densify(out)])
    return (f, compiled(f)), (f_fixed, compiled(f_fixed))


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
