"""The KKT equations of one (scene, model, parameter, mesh) as a continuation system.

:class:`ShellSystem` implements :class:`casshell.continuation.core.ContinuationSystem`
for the box scheme: evaluation through the compiled cell kernels of
:mod:`casshell.discrete.kkt`, banded factorisations, casshell's acceptance rule
(:func:`casshell.solvers.newton.accept`), starting points (Newton's homotopy from the
undeformed shape, IPOPT if that fails) and the branch quantities of a state.  The mesh
is fixed for a trace: built from the starting parameters, or given (a branch is
analysed on its own mesh).
"""
from __future__ import annotations

import math
import time
from typing import Mapping

import numpy as np

from ..discrete.boxscheme import get_discretisation
from ..discrete.kkt import KKTPoint, get_kkt
from ..discrete.mesh import MeshSpec, check_resolution, make_mesh
from ..discrete.quantities import evaluate_state
from ..errors import SolverError
from ..linalg.inertia import smallest_reduced_eigenvalue
from ..results import ErrorEstimate
from ..solvers.cascade import run_level
from ..solvers.homotopy import homotopy
from ..solvers.newton import Acceptance, accept, turning
from .branch import BranchPoint
from .core import Continuer, State

__all__ = ["ShellSystem"]


class ShellSystem:
    """KKT equations of ``scene``/``model`` on ``n`` intervals in parameter ``param``,
    the other parameters ``p``; ``nodes`` default to the mesh of ``p`` by ``mesh``."""

    def __init__(self, scene, model, param: str, p: Mapping[str, float], n: int,
                 mesh: MeshSpec = MeshSpec(), nodes: np.ndarray | None = None,
                 derived: tuple = ()):
        self.scene, self.model, self.param = scene, model, param
        self.p = dict(p)
        self.path = scene.path(p, param, derived)  # derived parameters follow param
        self.disc = get_discretisation(scene, model, n)
        self.nodes = make_mesh(scene, p, n, mesh) if nodes is None else np.asarray(nodes, float)
        check_resolution(scene, p, self.nodes)
        self.kkt = get_kkt(self.disc, param, self.nodes)
        self.nf, self.m = self.kkt.nf, self.kkt.m
        lbx, _ = self.disc.bounds(self.nodes)
        self.xfix = lbx[self.kkt.fix_idx]
        self.pbase = scene.vector(p)
        self.j = self.kkt.index
        self.W = self.kkt.weights()
        geo, _ = self.kkt.data(self.nodes, self.pbase)
        self.stiffness = self.disc.stiffness(geo)
        self.c = self.disc.scale / self.stiffness
        self._data = None  # (mu, geo, dgeo) of the last evaluation

    def pvec(self, mu: float) -> np.ndarray:
        return self.path.vector(mu)

    def _geometry(self, mu: float, derivative: bool):
        # Newton steps at a fixed parameter reuse the per-interval data
        if self._data is None or self._data[0] != mu or (derivative and self._data[2] is None):
            self._data = (mu, *self.kkt.data(self.nodes, self.pvec(mu), derivative,
                                             self.path.direction(mu)))
        return self._data[1], self._data[2]

    def evaluate(self, w: np.ndarray, derivative: bool = True) -> KKTPoint:
        """F, J (and dF/dmu with ``derivative``) at w = (z, mu)."""
        geo, dgeo = self._geometry(float(w[-1]), derivative)
        return self.kkt.evaluate(w[:-1], geo, dgeo if derivative else None, self.c, self.xfix)

    def residual(self, w: np.ndarray) -> KKTPoint:
        """F alone at w (and the cell energies), for the check ending a fixed step."""
        geo, _ = self._geometry(float(w[-1]), False)
        return self.kkt.residual(w[:-1], geo, self.c, self.xfix)

    def factor(self, P: KKTPoint):
        return self.kkt.factor(P)

    def bordered(self, P: KKTPoint, row: np.ndarray):
        return self.kkt.bordered(P, row)

    def check(self, w: np.ndarray, P: KKTPoint, floor: bool = True) -> Acceptance:
        """casshell's acceptance rule at w (the rounding floor measured if needed;
        ``floor=False``: not measured, the tolerances alone)."""
        psit = self.kkt.x_part(w[:-1], self.xfix, self.disc.layout.fields["psit"])
        return accept(*self.kkt.stationarity(P), floor=(lambda: self.floor(w)) if floor else None,
                      turn=turning(psit))

    def floor(self, w: np.ndarray) -> float:
        """Rounding floor of the stationarity measure at w (parameter held)."""
        geo, _ = self._geometry(float(w[-1]), False)
        return self.kkt.stationarity_floor(w[:-1], geo, self.c, self.xfix)

    def state_from(self, x, lam_g, mu, iterations=0, seconds=0.0) -> State:
        """A state from an IPOPT solution (its multipliers rescaled to this scaling)."""
        geo, _ = self.kkt.data(self.nodes, self.pvec(mu))
        lam = np.asarray(lam_g) * self.disc.stiffness(geo) / self.stiffness
        w = np.append(self.kkt.z_from(x, lam), mu)
        return State(w, self.evaluate(w), iterations, seconds)

    def state_at(self, x, lam, mu) -> State:
        """A state from unknowns and multipliers in this system's scaling."""
        w = np.append(self.kkt.z_from(x, lam), mu)
        return State(w, self.evaluate(w), 0, 0.0)

    def start(self, cont: Continuer, mu: float, x0=None) -> State:
        """An equilibrium at mu, a minimum: from the undeformed shape by Newton's method
        (:func:`casshell.solvers.homotopy.homotopy`) or, if that fails or x0 is given,
        IPOPT from x0; polished by Newton."""
        t0 = time.perf_counter()
        p = self.path.values(mu)
        hom = homotopy(self.disc, self.nodes, self.scene.vector(p)) if x0 is None else None
        if hom is not None and hom.acceptance.ok:
            x, lam, its = hom.x, hom.lam, hom.iterations
        else:
            run = run_level(self.scene, self.model, p, self.nodes, x0, solver="ipopt",
                            quantities=False)
            if not run.ok:
                raise SolverError(f"no converged starting solution at {self.param}={mu:g}: "
                                  f"{run.status}")
            x, lam, its = run.x, run.lam, run.iterations
        st = self.state_from(x, lam, mu)
        polished = cont.fixed(st, mu)
        if polished is None:
            raise SolverError(f"Newton polish of the starting solution at {self.param}={mu:g} failed")
        polished.iterations += its
        polished.seconds = time.perf_counter() - t0
        return polished

    def x_of(self, st: State) -> np.ndarray:
        return self.x_of_w(st.w)

    def x_of_w(self, w: np.ndarray) -> np.ndarray:
        """The unknowns x of w = (z, mu) (the fixed ones filled in)."""
        return self.kkt.x_from(w[:-1], self.xfix)

    def mass(self) -> np.ndarray:
        """The discrete L2 mass of the free unknowns over the undeformed surface,
        ``int r (du)^2 ds`` by the trapezoidal rule (nodal rt, psit: r times the
        half-sums of the adjacent intervals; fs: r at the midpoint times its interval),
        in the units of the scaled objective (the metric of the smallest eigenvalue:
        the reduced Hessian's eigenvalues then approximate those of the energy's second
        variation per unit area, independent of the mesh)."""
        if "_mass" not in self.__dict__:
            h = np.diff(self.nodes)
            r = np.abs(np.asarray(self.scene.midline(self.nodes)[0], dtype=float)).ravel()
            rm = np.abs(np.asarray(self.scene.midline(0.5 * (self.nodes[1:] + self.nodes[:-1]))[0],
                                   dtype=float)).ravel()
            nodal = r * np.concatenate([[0.5 * h[0]], 0.5 * (h[1:] + h[:-1]), [0.5 * h[-1]]])
            m = self.c * self.disc.layout.join(nodal, nodal, rm * h)
            self._mass = m[self.kkt.free_idx]
        return self._mass

    @staticmethod
    def jacobian_point(st: State):
        """The KKT point of st that carries J (the last Newton Jacobian after a step at a
        fixed parameter)."""
        return st.jac if st.jac is not None else st.kkt

    def negative(self, st: State) -> int:
        """The number of negative eigenvalues of the reduced Hessian at st (-1:
        undetermined)."""
        return self.kkt.negative_curvature(self.jacobian_point(st))

    def smallest(self, st: State) -> float:
        """The eigenvalue of smallest magnitude of the reduced Hessian at st (the
        continuation core's bifurcation test, :meth:`min_eig`)."""
        return self.min_eig(st)

    def min_eig(self, st: State) -> float:
        """The smallest eigenvalue of the reduced Hessian at st, in the mass metric."""
        P = self.jacobian_point(st)
        try:
            return smallest_reduced_eigenvalue(P.J, self.nf, self.kkt.factor(P),
                                               mass=self.mass())
        except np.linalg.LinAlgError:  # J singular: exactly at a fold
            return 0.0

    def point(self, st: State, tau: np.ndarray | None = None,
              eigenvalues: bool = False) -> tuple[BranchPoint, tuple]:
        """The branch point of a state (one mesh: its values are the mesh values, with
        no error bar) and its (x, lam)."""
        x = self.x_of(st)
        q = evaluate_state(self.disc, self.nodes, self.pvec(st.w[-1]), x)
        nneg = self.negative(st) if st.negative is None else st.negative
        mineig = self.min_eig(st) if eigenvalues else math.nan
        stationarity = self.kkt.stationarity(st.kkt)[0] if st.kkt.cells is not None else math.nan
        pt = BranchPoint(value=float(st.w[-1]), value_mesh=float(st.w[-1]), energy=q.energy,
                         d=q.d, error=ErrorEstimate(),
                         energy_mesh=q.energy, d_mesh=q.d, energy_split_mesh=q.split,
                         converged=True, iterations=st.iterations, seconds=st.seconds,
                         n_negative=nneg, min_eig=mineig,
                         dvalue=math.nan if tau is None else float(tau[-1]),
                         residual=float(np.max(np.abs(st.kkt.F))), stationarity=stationarity,
                         self_intersects=q.contact["self_intersects"],
                         interpenetrates=q.contact["interpenetrates"],
                         min_gap=q.contact["min_gap"])
        return pt, (x, self.kkt.z.multipliers(st.w[:-1]).copy())
