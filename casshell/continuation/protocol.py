"""The protocol of the continuation core and its data: what a system of equations
F(z; mu) = 0 gives :class:`~casshell.continuation.core.Continuer`
(:class:`ContinuationSystem`), the defaults for small systems that provide ``evaluate``
alone (:class:`SmallSystem`), and the points, folds and bifurcations of a followed curve
(:class:`State`, :class:`FoldState`, :class:`BifurcationState`, :class:`Followed`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.sparse as sps

from ..discrete.kkt import KKTPoint
from ..linalg.banded import apply_abs
from ..linalg.sparse import sparse_lu, symmetric_eigenvalues, symmetric_negative
from ..solvers.newton import Acceptance

__all__ = ["State", "ContinuationSystem", "SmallSystem", "FoldState", "BifurcationState",
           "Followed", "bordered_matrix"]


@dataclass
class State:
    """A point of a solution curve: w = (z, mu), the KKT data there, and its cost.
    ``kkt`` is the evaluation at w (F alone after a step at a fixed parameter); ``jac``
    the last Jacobian of the Newton iteration that reached w (its inertia is w's
    unless w is exactly at a fold), where ``kkt`` has none."""

    w: np.ndarray
    kkt: KKTPoint
    iterations: int
    seconds: float
    jac: KKTPoint | None = None
    negative: int | None = None  # the inertia of its reduced Hessian, once computed
    # the factorisation of the Jacobian at the Newton iterate before w (a bordered
    # corrector's), kept only until w's tangent is computed with it (Continuer.tangent)
    near: object | None = field(default=None, repr=False)

    @property
    def has_jacobian(self) -> bool:
        return self.kkt.Fmu is not None


class ContinuationSystem(Protocol):
    """What :class:`Continuer` needs of a system of equations F(z; mu) = 0."""

    W: np.ndarray  # arclength weights of w = (z, mu)

    def evaluate(self, w: np.ndarray, derivative: bool = True) -> KKTPoint:
        """F, J and (with ``derivative``) dF/dmu at w."""

    def residual(self, w: np.ndarray) -> KKTPoint:
        """F alone at w (the check that ends a step at a fixed parameter)."""

    def factor(self, P: KKTPoint):
        """A factorisation of P.J with ``solve(b)`` and ``solve_bordered(Fmu, row, rhs)``."""

    def bordered(self, P: KKTPoint, row: np.ndarray) -> sps.spmatrix:
        """The matrix [[J, F_mu], [row]] (for the sparse fallback solve)."""

    def check(self, w: np.ndarray, P: KKTPoint, floor: bool = True) -> Acceptance:
        """Whether the corrected point w (KKT data P) is accepted (``floor=False``: by
        the tolerances alone, without measuring a rounding floor)."""


def _apply_abs(J, x):
    """(J x, |J| |x|) of any matrix J (:func:`casshell.linalg.banded.apply_abs` on its
    CSC form)."""
    return apply_abs(J if getattr(J, "format", None) == "csc" else sps.csc_matrix(J), x)


def bordered_matrix(P: KKTPoint, row: np.ndarray) -> sps.csc_matrix:
    """[[J, F_mu], [row]] assembled from the parts."""
    return sps.bmat([[sps.csc_matrix(P.J), sps.csc_matrix(P.Fmu[:, None])],
                     [sps.csr_matrix(row[None, :-1]), np.array([[row[-1]]])]], format="csc")


class _SparseFactor:
    """SuperLU of J, with the bordered solve through the assembled bordered matrix."""

    def __init__(self, P: KKTPoint):
        self.P = P
        self.lu = sparse_lu(P.J)

    def solve(self, b):
        return self.lu.solve(b)

    def solve_bordered(self, Fmu, row, rhs, refinements: int = 1):
        return sparse_lu(bordered_matrix(self.P, row)).solve(rhs)


class SmallSystem:
    """Defaults of the protocol for small systems that provide ``evaluate`` alone: sparse
    LU, the assembled bordered matrix, acceptance at ``max|F| <= tol``; for a symmetric
    J (a gradient system, F = grad E), its inertia and its eigenvalue of smallest
    magnitude by a dense eigensolver."""

    tol = 1e-10

    def negative(self, st):
        return symmetric_negative(st.kkt.J)

    def smallest(self, st):
        ev = symmetric_eigenvalues(st.kkt.J)
        return float(ev[np.argmin(np.abs(ev))])

    def residual(self, w):
        return self.evaluate(w, derivative=False)

    def factor(self, P):
        return _SparseFactor(P)

    def bordered(self, P, row):
        return bordered_matrix(P, row)

    def check(self, w, P, floor=True):
        res = float(np.max(np.abs(P.F)))
        return Acceptance(res <= self.tol, res, 0.0)


@dataclass
class FoldState:
    """A fold located between two points of a followed curve: the index of the state
    just after it, its state and its tangent."""

    after: int
    state: State
    tangent: np.ndarray


@dataclass
class BifurcationState:
    """A bifurcation located between two points of a followed curve: the index of the
    state just after it, its state and the followed curve's tangent there (at the
    point before it: the tangent is ill-determined at the bifurcation itself);
    ``turns``: the followed curve folds there (it is the crossing one's parent);
    ``located``: False where it is only known to lie between the two points (an
    inertia change by two at once, or a location that failed; ``state`` is then the
    point after it)."""

    after: int
    state: State
    tangent: np.ndarray
    turns: bool = False
    located: bool = True


@dataclass
class Followed:
    """The states of a followed curve, their tangents, the folds, the bifurcations
    (with ``bifurcations=True``) and why it ended (``"reached"`` if at the stop
    value)."""

    states: list = field(default_factory=list)
    tangents: list = field(default_factory=list)
    folds: list = field(default_factory=list)
    reason: str = ""
    bifurcations: list = field(default_factory=list)
