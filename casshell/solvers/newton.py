"""Newton's method on the KKT equations: one loop, one rounding floor, one acceptance rule.

Every Newton iteration in casshell (a solve at fixed parameters, the homotopy from the
undeformed shape, continuation's corrector with or without the arclength row) is
:func:`newton`, given a function that linearises the equations at the current point.
The iteration stops when an update is at rounding level, or small and a hundredth of
the previous one (:func:`converged_step`), or where quadratic convergence predicts a
next update below ``PREDICTED_TOL`` and the caller's check confirms the point
(:func:`predicted_converged`); it gives up when the residual is not finite
or grows by more than ``GROWTH`` (the corrector left the basin).

A converged point is *accepted* by one rule (:func:`accept`): relative stationarity
(:meth:`casshell.discrete.kkt.KKTSystem.stationarity`) at most ``STATIONARITY_TOL`` and
compatibility residual at most ``RESIDUAL_TOL``; or, for stiff problems whose rounding
floor lies above the tolerance (|eta| -> 1, fine meshes), a stationarity within
``FLOOR_FACTOR`` of that floor, measured by :func:`rounding_floor` (the change of the
measure under a perturbation of a few ulps: an unconverged point cannot raise its own
floor), provided the floor itself is at most ``MAX_FLOOR`` (a larger floor means the
measure has no significant digits left: nothing is verified).  A state whose tangent
angle turns by more than ``MAX_TURN`` within one interval (:func:`turning`) is not a
resolved midline (a kink of the discrete problem, or rounding noise: at t = 1e-300
IPOPT returns angles of 1e9 rad) and is refused whatever its residuals.  The
independent check of :mod:`casshell.verify.stationarity` uses the same rule with its
own arithmetic.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from ..discrete.kkt import get_kkt
from ..numerics import rounding_floor

__all__ = ["newton", "converged_step", "predicted_converged", "accept", "Acceptance",
           "rounding_floor", "turning",
           "FixedProblem", "NewtonResult", "STATIONARITY_TOL", "RESIDUAL_TOL", "FLOOR_FACTOR",
           "MAX_FLOOR", "MAX_TURN"]

STATIONARITY_TOL = 1e-6  # per-unknown relative KKT residual
RESIDUAL_TOL = 1e-10  # compatibility residual per unit length
FLOOR_FACTOR = 10.0  # a stationarity above STATIONARITY_TOL is accepted within this
#                      factor of its rounding floor
GROWTH = 1e3  # a residual that grows by more than this (over max(last, 1e-3)) fails
STALL = 0.3  # with ``cycling``: a residual not below this times the first in four
#               updates fails (newton)
MAX_FLOOR = 1e-3  # the largest rounding floor at which the floor rule applies (the
#                   stiffest accepted cases of benchmarks/extreme_cases.py: 2.2e-4)
PREDICTED_TOL = 1e-12  # relative size of the next update (predicted from quadratic
#                       convergence) at which Newton's iteration stops
MAX_TURN = 1.0  # rad: the largest turn of the tangent angle within one interval of an
#                 accepted state (a smooth midline resolved by its mesh turns far less)


def _norms(dw: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """(max|dw|, 1 + max|w|): an update's size and the scale it is relative to."""
    return float(np.abs(dw).max()), 1 + float(np.abs(w).max())


def _converged(step: float, size: float, last_step: float) -> bool:
    return step <= 1e-11 * size or (step <= 1e-7 * size and step <= 1e-2 * last_step)


def _predicted(step: float, size: float, last_step: float) -> bool:
    return (last_step <= 1e-2 * size and step <= 1e-2 * last_step
            and step**3 <= PREDICTED_TOL * size * last_step**2)


def converged_step(dw: np.ndarray, w: np.ndarray, last_step: float) -> bool:
    """Whether the Newton update dw (just applied to w) ends the iteration: it is at
    rounding level, or it is small (1e-7) and at most 1e-2 of the previous update, so
    that quadratic convergence leaves an error of order its square."""
    return _converged(*_norms(dw, w), last_step)


def predicted_converged(dw: np.ndarray, w: np.ndarray, last_step: float) -> bool:
    """Whether quadratic convergence predicts that w is converged: the iteration is
    visibly in its quadratic phase (the previous update already small, 1e-2 relative,
    and this one at most 1e-2 of it) and the next update it predicts, K step^2 with
    K = step / last_step^2, is below ``PREDICTED_TOL`` relative.  Only a prediction:
    :func:`newton` stops on it only if the caller's check confirms the point (a large
    first update says nothing of K, and a system may accept more strictly)."""
    return _predicted(*_norms(dw, w), last_step)


def newton(w0: np.ndarray, linearise: Callable, max_iter: int = 8,
           loose_tol: float | None = None,
           confirm: Callable[[np.ndarray], bool] | None = None,
           scale: np.ndarray | None = None,
           cycling: float | None = None) -> tuple[np.ndarray, int] | None:
    """Newton's method from w0: ``(w, iterations)``, or None if it fails.

    ``linearise(w)`` returns ``(G, solve)``: the residual at w and a function solving the
    linearised equations, ``solve(-G)`` being the update (it may raise LinAlgError).
    ``loose_tol``: stop as soon as an update is below ``loose_tol`` relative to w (a
    loose solve on the way of a homotopy), instead of :func:`converged_step`.
    ``confirm(w)``: the caller's acceptance of a point; given, the iteration also stops
    where :func:`predicted_converged` says so and ``confirm`` accepts (one iteration
    fewer than :func:`converged_step` needs, typically), and goes on where it does not.
    ``scale``: weights of the unknowns in the step tests (0: an unknown whose update
    does not decide convergence, such as contact forces that the rounding leaves
    undetermined along a spurious mode: the residual, checked by the caller, does).
    ``cycling``: give up (None) where the residuals at a new linearisation and at the
    one before equal, to this relative tolerance, those two, three or four
    linearisations before them (one residual alone repeated that of a corrector that
    then converged): the iteration has fallen into a cycle (the same iterates again),
    which it does not leave before
    ``max_iter``; and where four updates have not brought the residual below
    ``STALL`` times the first (a cycle that does not repeat exactly, or a wandering:
    on the Volvox contact traces, w = 0.8 and 0.9 on n = 100, 200 and 400, the 88
    correctors that these two tests stop would all have failed, after up to ten
    iterations, and of those that converged the slowest was at 0.12 of its first
    residual there)."""
    w = np.array(w0, dtype=float)
    seen: list[float] = []  # the residuals at new linearisations (with ``cycling``)
    last_res, last_step = np.inf, np.inf
    for it in range(1, max_iter + 1):
        G, solve = linearise(w)
        res = float(np.abs(G).max())
        if not np.isfinite(res) or res > GROWTH * max(last_res, 1e-3):
            return None
        if cycling is not None:
            if any(abs(res - seen[-p]) <= cycling * seen[-p]
                   and abs(seen[-1] - seen[-1 - p]) <= cycling * seen[-1 - p]
                   for p in (2, 3, 4) if len(seen) > p):
                return None
            seen.append(res)
            if len(seen) >= 5 and min(seen[1:]) > STALL * seen[0]:
                return None
        try:
            dw = solve(-G)
        except (np.linalg.LinAlgError, RuntimeError):
            return None
        step = float(np.abs(dw if scale is None else dw * scale).max())  # nan if not finite
        last_res = res
        w = w + dw
        size = 1 + float(np.abs(w if scale is None else w * scale).max())
        if not math.isfinite(size):  # (nan or inf anywhere in w: 0 * inf is nan too)
            return None
        if loose_tol is not None:
            if step <= loose_tol * size:
                return w, it
        elif _converged(step, size, last_step):
            if confirm is None or confirm(w):  # (else the residual is not there yet:
                return w, it                   # unknowns left out of the step test)
        elif confirm is not None and _predicted(step, size, last_step) and confirm(w):
            return w, it
        last_step = step
    return None


@dataclass(frozen=True)
class Acceptance:
    """The verdict of :func:`accept` on a converged point, with its numbers."""

    ok: bool
    stationarity: float
    residual: float
    floor: float | None = None  # the rounding floor, where it was needed and measured
    turning: float = math.nan  # the largest turn of the tangent angle in one interval

    @property
    def at_floor(self) -> bool:
        return self.ok and self.floor is not None

    @property
    def unresolved(self) -> bool:
        """Refused because the state turns by more than MAX_TURN in one interval."""
        return not self.turning <= MAX_TURN and not math.isnan(self.turning)


def turning(psit: np.ndarray) -> float:
    """The largest change of the tangent angle over one interval (inf if not finite)."""
    psit = np.asarray(psit, dtype=float)
    if len(psit) < 2:
        return 0.0
    out = float(np.abs(psit[1:] - psit[:-1]).max())
    return out if math.isfinite(out) else math.inf


def accept(stationarity: float, residual: float, floor: Callable[[], float] | None = None,
           tol: float = STATIONARITY_TOL, residual_tol: float = RESIDUAL_TOL,
           turn: float | None = None) -> Acceptance:
    """casshell's acceptance rule (module docstring); ``floor`` measures the rounding
    floor of the stationarity measure, called only when the tolerance is not met;
    ``turn`` is the state's :func:`turning` (None: not checked).  (The independent
    check applies the same rule with its own, tighter tolerances.)"""
    turn = math.nan if turn is None else float(turn)
    if not (turn <= MAX_TURN or math.isnan(turn)):
        return Acceptance(False, stationarity, residual, turning=turn)
    if stationarity <= tol and residual <= residual_tol:
        return Acceptance(True, stationarity, residual, turning=turn)
    if floor is not None and np.isfinite(stationarity) and residual <= residual_tol:
        f = float(floor())
        ok = stationarity <= FLOOR_FACTOR * f and f <= MAX_FLOOR
        return Acceptance(bool(ok), stationarity, residual, f, turning=turn)
    return Acceptance(False, stationarity, residual, turning=turn)


class NewtonResult(NamedTuple):
    """A converged Newton solve: unknowns, multipliers, cost, the acceptance of its KKT
    check and the cell energies."""

    x: np.ndarray
    lam: np.ndarray
    iterations: int
    seconds: float
    acceptance: Acceptance
    energies: np.ndarray


class FixedProblem:
    """The KKT equations of a discretisation at fixed scene parameters on given nodes:
    what Newton's method at fixed parameters needs (system, per-interval data, the
    objective's scale, the values of the fixed unknowns)."""

    def __init__(self, disc, nodes: np.ndarray, pvec: np.ndarray):
        self.disc, self.nodes, self.pvec = disc, nodes, pvec
        self.K = K = get_kkt(disc, None, nodes)
        lbx, _ = disc.bounds(nodes)
        self.geo, _ = K.data(nodes, pvec, derivative=False)
        self.c = disc.objective_scale(self.geo)
        self.xfix = lbx[K.fix_idx]

    def z_from(self, x, lam) -> np.ndarray:
        return self.K.z_from(x, lam)

    def run(self, z0: np.ndarray, geo: np.ndarray | None = None, max_iter: int = 8,
            loose_tol: float | None = None) -> tuple[np.ndarray, int] | None:
        """:func:`newton` on these equations (per-interval data ``geo``, default the
        problem's own)."""
        K, c, xfix = self.K, self.c, self.xfix
        geo = self.geo if geo is None else geo

        def linearise(z):
            P = K.evaluate(z, geo, None, c, xfix)
            return P.F, lambda rhs: K.factor(P).solve(rhs)

        return newton(z0, linearise, max_iter, loose_tol)

    def floor(self, z: np.ndarray) -> float:
        """The rounding floor of the stationarity measure at z (:func:`rounding_floor`)."""
        return self.K.stationarity_floor(z, self.geo, self.c, self.xfix)

    def negative_curvature(self, x: np.ndarray, lam: np.ndarray) -> int:
        """The number of negative eigenvalues of the reduced Hessian at (x, lam): 0 at a
        minimum (the inertia of the KKT matrix; -1 if undetermined)."""
        P = self.K.evaluate(self.z_from(x, lam), self.geo, None, self.c, self.xfix)
        return self.K.negative_curvature(P)

    def check(self, z: np.ndarray, P=None) -> tuple[Acceptance, object]:
        """The acceptance of z (from its residual evaluation P, computed if not given)."""
        K = self.K
        P = K.residual(z, self.geo, self.c, self.xfix) if P is None else P
        turn = turning(self.disc.split(K.x_from(z, self.xfix)).psit)
        return accept(*K.stationarity(P), floor=lambda: self.floor(z), turn=turn), P

    def result(self, z: np.ndarray, iterations: int, t0: float, P=None) -> NewtonResult:
        acc, P = self.check(z, P)
        return NewtonResult(self.K.x_from(z, self.xfix), self.K.z.multipliers(z), iterations,
                            time.perf_counter() - t0, acc, P.energies)

    def solve(self, x0: np.ndarray, lam0: np.ndarray, max_iter: int = 8) -> NewtonResult | None:
        """Newton from a close starting point (an interpolated coarse solution)."""
        t0 = time.perf_counter()
        out = self.run(self.z_from(x0, lam0), max_iter=max_iter)
        if out is None:
            return None
        return self.result(out[0], out[1], t0)
