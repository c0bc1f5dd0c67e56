"""The 3D body's KKT equations along a parameter as a continuation system.

:class:`SolidPath` implements :class:`casshell.continuation.core.ContinuationSystem`
for a :class:`~casshell.solid.system.SolidSystem` (one mesh): w = (free positions,
multipliers, mu), F the KKT residual at the parameters ``path.values(mu)``, J the KKT
matrix, dF/dmu by central differences in mu (the intrinsic geometry at the Gauss
points depends on the parameters through the scene's CasADi functions; the
difference's error, about 1e-10 relative, affects only the corrector's rate and the
tangent, not the corrected points, which satisfy F = 0 to RESIDUAL_TOL).  Solves use
the system's banded LDL^T (:meth:`SolidSystem.factor`), bordered ones by block
elimination with refinement; the inertia of a state is the system's.  The arclength
metric weighs the positions by their mean square (the multipliers not at all) and the
parameter as the continuation core scales it.
"""
from __future__ import annotations

import numpy as np

from ..continuation.core import State, bordered_matrix
from ..discrete.kkt import KKTPoint
from ..solvers.newton import Acceptance
from .solve import RESIDUAL_TOL, State3D

__all__ = ["SolidPath"]

FD_STEP = 1e-6  # relative step of the central difference dF/dmu


class _Factor:
    """The banded LDL^T (or SuperLU) of one KKT point's J, with bordered solves."""

    def __init__(self, system, P: KKTPoint):
        self.P = P
        self.f = system.factor(P.J)
        self._y_mu = None

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self.f.solve(b)

    def solve_bordered(self, Fmu, row, rhs, refinements: int = 1) -> np.ndarray:
        """[[J, Fmu], [row]]^-1 rhs by block elimination and ``refinements`` steps of
        iterative refinement; LinAlgError if singular."""
        if not np.any(row[:-1]) and row[-1] != 0:  # the parameter fixed: one solve
            wm = rhs[-1] / row[-1]
            return np.append(self.solve(rhs[:-1] - (0 if Fmu is None else Fmu * wm)), wm)

        def eliminate(r):
            if self._y_mu is None:
                self._y_mu = self.solve(Fmu)
            y1 = self._y_mu
            y0 = self.solve(r[:-1])
            denom = row[-1] - row[:-1] @ y1
            if denom == 0 or not np.isfinite(denom):
                raise np.linalg.LinAlgError("singular bordered matrix")
            wm = (r[-1] - row[:-1] @ y0) / denom
            return np.append(y0 - y1 * wm, wm)

        J = self.P.J
        w = eliminate(rhs)
        for _ in range(refinements):
            w = w + eliminate(rhs - np.append(J @ w[:-1] + Fmu * w[-1], row @ w))
        return w


class SolidPath:
    """The continuation system of ``system`` (a SolidSystem) along ``path`` (a scene
    path: parameters as functions of mu), with the fixed values ``xfix``."""

    def __init__(self, system, path, xfix: np.ndarray):
        self.sy, self.path, self.xfix = system, path, np.asarray(xfix, float)
        nf, m = system.n_free, system.m
        self.W = np.concatenate([np.full(nf, 1.0 / nf), np.zeros(m), [1.0]])
        self._mu = None

    def set(self, mu: float) -> None:
        """The system's parameters at mu (kept until another mu is asked for)."""
        mu = float(mu)
        if self._mu != mu:
            self.sy.set_params(self.path.values(mu))
            self._mu = mu

    def forget(self) -> None:
        """Another user changed the system's parameters: set them again when asked."""
        self._mu = None

    def evaluate(self, w: np.ndarray, derivative: bool = True) -> KKTPoint:
        mu, z = float(w[-1]), w[:-1]
        self.set(mu)
        e, G, K, stretch = self.sy.evaluate(z, self.xfix)
        Fmu = None
        if derivative:
            h = FD_STEP * max(1.0, abs(mu))
            self.set(mu + h)
            Gp = self.sy.evaluate(z, self.xfix)[1]
            self.set(mu - h)
            Gm = self.sy.evaluate(z, self.xfix)[1]
            self.set(mu)
            Fmu = (Gp - Gm) / (2 * h)
        P = KKTPoint(G, K, Fmu)
        P.energy, P.stretch = e, float(np.min(stretch))
        return P

    def residual(self, w: np.ndarray) -> KKTPoint:
        return self.evaluate(w, derivative=False)

    def factor(self, P: KKTPoint) -> _Factor:
        return _Factor(self.sy, P)

    def bordered(self, P: KKTPoint, row: np.ndarray):
        return bordered_matrix(P, row)

    def check(self, w: np.ndarray, P: KKTPoint, floor: bool = True) -> Acceptance:
        res = float(np.max(np.abs(P.F)))
        return Acceptance(bool(res <= RESIDUAL_TOL), res, res)

    def negative(self, st: State) -> int:
        """The inertia of the reduced Hessian at st (-1: undetermined)."""
        P = st.kkt if st.kkt.J is not None else self.evaluate(st.w, False)
        return self.sy.inertia(P.J)

    def state(self, w: np.ndarray, P: KKTPoint | None = None, iterations: int = 0,
              seconds: float = 0.0) -> State:
        """A continuation state at w (evaluated unless P is given)."""
        return State(np.asarray(w, float), self.evaluate(w) if P is None else P, iterations,
                     seconds)

    def state3d(self, st: State, n_negative: int | None = None) -> State3D:
        """The :class:`State3D` of a continuation state (the system's parameters set at
        its mu, for the quantities that read them)."""
        self.set(st.w[-1])
        P = st.kkt
        out = State3D(self.sy, st.w[:-1], self.xfix, P.energy, float(np.max(np.abs(P.F))),
                      n_negative, P.stretch, st.iterations, st.seconds)
        out.K = P.J
        return out
