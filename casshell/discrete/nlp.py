"""The box scheme as an IPOPT NLP (CasADi ``nlpsol``), and the KKT check of its results.

Unknowns and parameters as in :mod:`casshell.discrete.boxscheme`: ``x`` laid out by
:class:`casshell.discrete.layout.Layout`, parameters ``[per-interval data, stiffness]``.
The objective is the sum of the cell energies scaled per unit length and divided by the
model's stiffness (so that its gradients stay O(1)); the constraints are the
compatibility residuals per unit length.  The MX graph and IPOPT itself are built on
first use: most solves never need IPOPT (Newton's method on the KKT equations,
:mod:`casshell.solvers`, does the work), and SX expansion makes IPOPT's evaluations
3.9-5.3x faster than MX here.
"""
from __future__ import annotations

import math
import time
from functools import cached_property
import weakref
from typing import Mapping

import casadi as ca
import numpy as np

from ..errors import InputError
from ..kernels import BufferedFunction
from ..problem.scene import casadi_name
from .boxscheme import Discretisation, cell_functions, stationarity_units
from .layout import LOCAL

__all__ = ["IpoptNLP", "DEFAULT_IPOPT", "ipopt_nlp"]

DEFAULT_IPOPT = {
    "tol": 1e-12,
    "constr_viol_tol": 1e-10,
    # stiff scenes (|eta| -> 1, fine meshes) have a rounding floor above tol: stop there
    # after four acceptable iterations; casshell's own KKT check then decides convergence
    "acceptable_tol": 1e-9,
    "acceptable_iter": 4,
    "acceptable_constr_viol_tol": 1e-10,
    "max_iter": 500,
    "print_level": 0,
    "sb": "yes",
    "linear_solver": "mumps",
    "nlp_scaling_method": "none",  # casshell scales the NLP itself, independent of x0
}


class IpoptNLP:
    """IPOPT on the NLP of one :class:`Discretisation`."""

    def __init__(self, disc: Discretisation, expand: bool = True):
        self.disc, self.expand = disc, expand
        self.build_seconds = 0.0
        self.ipopt_build_seconds = math.nan  # set when IPOPT is first built
        self._solvers: dict = {}

    @cached_property
    def _graph(self) -> dict:
        """The NLP as a CasADi MX graph and the KKT-check function."""
        t0 = time.perf_counter()
        disc, lay = self.disc, self.disc.layout
        n = disc.n
        core, _ = cell_functions(disc.model)
        x = ca.MX.sym("x", lay.nx)
        geo = ca.MX.sym("geo", disc.ngeo, n)
        stiffness = ca.MX.sym("stiffness")  # largest modulus: objective O(1) at any eta
        f = lay.fields
        R, P, F = x[f["rt"]], x[f["psit"]], x[f["fs"]]
        xs = [R[:-1].T, R[1:].T, P[:-1].T, P[1:].T, F.T]  # the cells' LOCAL unknowns
        e, g = core.map(n)(*xs, geo)
        scale = disc.scale
        nlp = {"x": x, "p": ca.vertcat(ca.vec(geo), stiffness),
               "f": scale / stiffness * ca.sum2(e), "g": g.T}
        # KKT check: Lagrangian gradient and the magnitudes of the terms that cancel in it
        lam = ca.MX.sym("lam", n)
        local = ca.vertcat(*[ca.SX.sym(name) for name in LOCAL])
        gsym = ca.SX.sym("geo", disc.ngeo)
        ce, cg = core(*ca.vertsplit(local), gsym)
        cell_grads = ca.Function("cell_grads", [local, gsym],
                                 [ca.gradient(ce, local), ca.gradient(cg, local)]).map(n)
        ge, gg = cell_grads(ca.vertcat(*xs), geo)
        kkt = BufferedFunction(ca.Function(
            "kkt", [x, ca.vec(geo), stiffness, lam],
            [ca.densify(scale / stiffness * ge), ca.densify(gg * ca.repmat(lam.T, len(LOCAL), 1)),
             ca.densify(g.T)]))
        self.build_seconds += time.perf_counter() - t0
        return {"nlp": nlp, "kkt": kkt}

    def parameters(self, geo: np.ndarray) -> np.ndarray:
        """The NLP's parameter vector from the per-interval data (and the scaling)."""
        return np.append(geo.ravel(order="F"), self.disc.stiffness(geo))

    def solve(self, nodes, pvec, x0=None, lam_g0=None, options: Mapping | None = None):
        """Run IPOPT; returns (x, lam_x, lam_g, stats, seconds)."""
        solver = self.solver_with(options or {})
        lbx, ubx = self.disc.bounds(nodes)
        geo = self.disc.geometry_data(nodes, pvec)
        args = dict(x0=self.disc.initial_guess(nodes) if x0 is None else x0,
                    p=self.parameters(geo), lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        if lam_g0 is not None:
            args["lam_g0"] = lam_g0
        t0 = time.perf_counter()
        res = solver(**args)
        seconds = time.perf_counter() - t0
        return (np.asarray(res["x"]).ravel(), np.asarray(res["lam_x"]).ravel(),
                np.asarray(res["lam_g"]).ravel(), solver.stats(), seconds)

    def solver_with(self, options: Mapping) -> ca.Function:
        """IPOPT with DEFAULT_IPOPT updated by ``options``, built on first use and cached;
        a bad option is an InputError, not a CasADi error."""
        if not isinstance(options, Mapping):
            raise InputError(f"ipopt options must be a mapping, not {type(options).__name__}")
        key = tuple(sorted(options.items()))
        if key not in self._solvers:
            if len(self._solvers) >= 8:
                self._solvers.pop(next(iter(self._solvers)))
            opts = dict(DEFAULT_IPOPT)
            opts.update(dict(key))
            t0 = time.perf_counter()
            try:
                self._solvers[key] = ca.nlpsol(
                    "casshell_" + casadi_name(self.disc.scene.name), "ipopt", self._graph["nlp"],
                    {"ipopt": opts, "print_time": False, "error_on_fail": False,
                     "expand": self.expand})
            except (RuntimeError, TypeError, NotImplementedError) as exc:
                msg = str(exc).strip().splitlines()[-1]
                raise InputError(f"invalid IPOPT options {dict(options)!r}: {msg}") from None
            self.ipopt_build_seconds = time.perf_counter() - t0
        return self._solvers[key]

    def stationarity(self, nodes, pvec, x, lam_g) -> tuple[float, float]:
        """Independent KKT check of a solution: (relative stationarity, max residual).

        The gradient of the Lagrangian is assembled cell by cell; its largest entry on
        the free unknowns is divided, entry by entry, by the sum of the absolute values
        of the cell contributions that cancel in it, so the measure is scale-free and
        holds each region to its own stiffness: its floor is the rounding of those
        terms, whatever the thickness, mesh or stiffness.  The residual is that of the
        compatibility relation per unit length.
        """
        disc, lay = self.disc, self.disc.layout
        geo = disc.geometry_data(nodes, pvec)
        ge, gg, res = self._graph["kkt"](x, geo.ravel(order="F"), disc.stiffness(geo), lam_g)
        grad = lay.assemble(ge + gg)
        mag = lay.assemble(np.abs(ge) + np.abs(gg))
        lbx, ubx = disc.bounds(nodes)
        free = lbx != ubx
        rel = float(np.max(np.abs(grad[free]) / stationarity_units(mag[free])))
        return rel, float(np.max(np.abs(res)))


_NLPS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # Discretisation -> IpoptNLP


def ipopt_nlp(disc: Discretisation) -> IpoptNLP:
    """The IPOPT NLP of ``disc``, built on first use and kept while ``disc`` lives."""
    nlp = _NLPS.get(disc)
    if nlp is None:
        nlp = _NLPS[disc] = IpoptNLP(disc)
    return nlp
