"""The misfit of a measured midline and its minimisation over the free parameters.

The unknowns of the fit are ``q = (theta, z0[, sigma])``: the free scene parameters,
the axial offset of the measured points (the pole's position along the axis, a
nuisance parameter) and, with ``scale``, a scale factor of the measured coordinates
(the computed midline in the target's units is ``sigma C + z0 e_z``).  The residual of
measured point i is its signed distance from that curve along the normal at its foot
point, times its weight (:mod:`casshell.fitting.curve`); its derivatives are exact:
the parameters' by the state's sensitivities (:class:`~casshell.fitting.shape.ShapeModel`),
the nuisance parameters' in closed form.

:func:`levenberg_marquardt` minimises half the sum of squared residuals: Gauss-Newton
steps damped by lambda diag(J^T J) (Marquardt's scaling), projected onto the bounds;
a step whose equilibrium does not converge, or leaves the scene's range, or raises the
misfit, is refused and the damping raised.  Each accepted step starts its equilibrium
from the last (Newton), so the fit stays on the branch it started on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SolverError
from .curve import Feet, Midline
from .shape import FitState, ShapeModel

__all__ = ["Misfit", "MisfitProblem", "levenberg_marquardt"]


@dataclass
class Misfit:
    """The misfit at q: the equilibrium, the feet of the points, the weighted residuals
    and half their sum of squares."""

    q: np.ndarray
    state: FitState
    feet: Feet
    residual: np.ndarray
    cost: float


class MisfitProblem:
    """The weighted point-to-curve misfit of ``points`` (m x 2, r >= 0) with
    ``weights`` (1/sigma of each point) to the equilibria of ``model``; ``scale``: the
    scale factor is an unknown; ``lower``/``upper``: bounds of theta."""

    def __init__(self, model: ShapeModel, points: np.ndarray, weights: np.ndarray,
                 scale: bool, lower: np.ndarray, upper: np.ndarray):
        self.model, self.points, self.weights = model, points, weights
        self.scale = scale
        self.k = len(model.free)
        self.lower = np.concatenate([lower, [-np.inf], [1e-6] if scale else []])
        self.upper = np.concatenate([upper, [np.inf], [np.inf] if scale else []])

    @property
    def names(self) -> tuple[str, ...]:
        return self.model.free + ("z0",) + (("scale",) if self.scale else ())

    def split(self, q) -> tuple[np.ndarray, float, float]:
        q = np.asarray(q, dtype=float)
        return q[:self.k], float(q[self.k]), float(q[self.k + 1]) if self.scale else 1.0

    def curve(self, state: FitState, q) -> Midline:
        _, z0, sigma = self.split(q)
        rt, zt, psit, f = self.model.midline_parts(state)
        return Midline(sigma * rt, sigma * zt + z0, psit, sigma * np.diff(self.model.nodes) * f)

    def at(self, q, state: FitState) -> Misfit:
        """The misfit at q for the equilibrium ``state`` (at q's theta)."""
        feet = self.curve(state, q).feet(self.points)
        r = self.weights * feet.distance
        return Misfit(np.asarray(q, dtype=float), state, feet, r, 0.5 * float(r @ r))

    def evaluate(self, q, start: FitState | None) -> Misfit:
        theta, _, _ = self.split(q)
        return self.at(q, self.model.solve(theta, start))

    def jacobian(self, m: Misfit, theta: bool = True) -> np.ndarray:
        """d residual / d q (m x len(q)), exact; ``theta=False``: the nuisance columns
        alone (the others zero: no sensitivities needed)."""
        _, z0, sigma = self.split(m.q)
        J = np.zeros((len(self.points), len(m.q)))
        if theta:
            dr, dz, dpsi, dL = self.model.sensitivities(m.state)
            mid = self.curve(m.state, m.q)
            J[:, :self.k] = -mid.motion(m.feet, sigma * dr, sigma * dz, dpsi, sigma * dL)
        J[:, self.k] = -m.feet.normal[:, 1]
        if self.scale:
            C = (m.feet.C - np.array([0.0, z0])) / sigma
            J[:, self.k + 1] = -np.sum(m.feet.normal * C, axis=1)
        return self.weights[:, None] * J


def levenberg_marquardt(problem: MisfitProblem, first: Misfit, max_iter: int = 60,
                        xtol: float = 1e-10, only_nuisance: bool = False
                        ) -> tuple[Misfit, dict]:
    """Minimise from the misfit ``first``: (the last accepted misfit, a record of the
    iteration: iterations, refused steps, why it stopped).  ``only_nuisance``: theta
    held (the equilibrium too: no solve), the offset and scale alone fitted (a start
    for the full fit)."""
    cur = first
    active = np.ones(len(first.q), dtype=bool)
    if only_nuisance:
        active[:problem.k] = False
    lam = 1e-3
    refused = 0
    why = f"max_iter={max_iter} iterations"
    it = 0
    def jac(m):
        return problem.jacobian(m, theta=not only_nuisance)[:, active]
    J = jac(cur)
    while it < max_iter:
        it += 1
        g = J.T @ cur.residual
        A = J.T @ J
        D = np.maximum(np.diag(A), 1e-12 * max(1.0, float(np.max(np.diag(A)))))
        try:
            step = np.linalg.solve(A + lam * np.diag(D), -g)
        except np.linalg.LinAlgError:
            lam *= 10
            refused += 1
            continue
        q = cur.q.copy()
        q[active] += step
        q = np.clip(q, problem.lower, problem.upper)
        taken = q[active] - cur.q[active]
        predicted = -float(g @ taken + 0.5 * taken @ (A @ taken))  # the model's decrease
        if np.all(np.abs(q - cur.q) <= xtol * (np.abs(cur.q) + xtol)) or \
                predicted <= 1e-13 * cur.cost:  # nothing left to gain: not evaluated
            why = "converged"
            break
        try:
            new = problem.at(q, cur.state) if only_nuisance else problem.evaluate(q, cur.state)
        except (SolverError, InputError):
            new = None
        if new is None or not math.isfinite(new.cost) or new.cost > cur.cost:
            refused += 1
            lam *= 10
            if lam > 1e12:
                why = "no step lowers the misfit"
                break
            continue
        cur = new
        lam = max(lam / 10, 1e-12)
        J = jac(cur)
    return cur, {"iterations": it, "refused": refused, "stopped": why}

