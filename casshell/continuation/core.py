"""The predictor-corrector core of continuation, for any system of the declared protocol.

A continuation system (:class:`ContinuationSystem`) gives ``F(z; mu)``, its Jacobian
``J = dF/dz`` and ``dF/dmu`` at ``w = (z, mu)`` (a :class:`~casshell.discrete.kkt.KKTPoint`),
factorisations of J, the acceptance of a corrected point and an arclength metric ``W``.
:class:`Continuer` knows nothing else.  Pseudo-arclength continuation solves

    [ F(z, mu)                               ]
    [ <W tau, (z, mu) - (z, mu)_prev> - ds   ] = 0

by Newton's method (:func:`casshell.solvers.newton.newton`) on the bordered system,
with a tangent predictor; it goes round folds and along unstable parts in either
direction.  Steps grow after easy corrections and shrink on failure, slow convergence
or a turn of the tangent by more than ``max_angle`` (the guard against jumping to
another branch).  Folds are where the parameter component of the tangent changes sign;
each is located by the Illinois variant of regula falsi on the arclength, with a
corrector solve per trial, to ~1e-10 in mu.

Bifurcations (``follow(..., bifurcations=True)``) are detected and located by
:class:`~casshell.continuation.bifurcate.BifurcationLocator`, which :class:`Continuer`
extends; the protocol and the data of a followed curve are in
:mod:`casshell.continuation.protocol` (re-exported here).
"""
from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np

from ..discrete.kkt import KKTPoint
from ..linalg.sparse import sparse_lu
from ..solvers.newton import newton
from .bifurcate import BifurcationLocator, illinois as _illinois
from .protocol import (BifurcationState, ContinuationSystem, Followed, FoldState, SmallSystem,
                       State, _apply_abs, bordered_matrix)

__all__ = ["Continuer", "State", "ContinuationSystem", "SmallSystem", "FoldState",
           "BifurcationState", "Followed", "bordered_matrix"]

BORDERED_TOL = 1e-7  # componentwise backward error accepted of a bordered solve
CLEAN_TOL = 1e-12  # a backward error no refinement needs to improve (an elimination far
#                    from a fold: about 1e-15)
NEWTON_SOLVE_TOL = 1e-8  # enough for a corrector's update (unrefined eliminations give
#                          1e-10 to 1e-8 away from folds)
SIZE_STRIDE = 8  # the predictor's terms are compared on every 8th unknown (_extrapolate_adaptive)
NATURAL_SHARE = 0.5  # a step whose tangent lies this much along the parameter is taken
#                      at a fixed parameter value (secant tangents, no bordered solves)


class Continuer(BifurcationLocator):
    """Predictor-corrector machinery on a :class:`ContinuationSystem`.  Arclength is
    measured with the parameter divided by ``mu_scale`` (the span of a trace), so that
    steps are fractions of the interval and of the shape's RMS change."""

    def __init__(self, system: ContinuationSystem, mu_scale: float = 1.0):
        self.system = system
        self.W = np.array(system.W, dtype=float)
        self.W[-1] /= mu_scale**2  # arclength in the parameter relative to mu_scale
        self._last_factor = None  # the factorisation of the corrector's last iterate
        self._confirmed = None  # the KKT point Newton's stop was confirmed at

    def unit_mu(self) -> np.ndarray:
        e = np.zeros_like(self.W)
        e[-1] = 1.0
        return e

    def _solve_bordered(self, P: KKTPoint, row: np.ndarray, rhs: np.ndarray,
                        near=None, enough: float = CLEAN_TOL) -> np.ndarray:
        """[[J, F_mu], [row]]^-1 rhs: block elimination with the system's factorisation
        of J and iterative refinement, checked by its componentwise backward error;
        SuperLU on the bordered matrix if that fails or J itself is singular (exactly at
        a fold).  Near folds the refined elimination stagnates at backward errors of
        1e-9 to 3e-8, where SuperLU reaches no better (2e-9 to 4e-8, the solutions
        agreeing to 1e-9: measured on the Volvox S-curves), so a backward error up to
        BORDERED_TOL is accepted.

        ``near``: a factorisation of a nearby J (the last Newton iterate's, 1e-6 away or
        less) tried first instead of factorising P.J: its elimination is refined on P's
        own residual, and the result is kept only if its backward error reaches
        ``enough`` within three refinements (else P.J is factorised as above).
        ``enough``: the backward error that ends the refinement early (a Newton
        corrector's update needs NEWTON_SOLVE_TOL, not rounding: the point it reaches is
        checked on its own; tangents are solved to :attr:`tangent_tol`, CLEAN_TOL unless
        a continuer says otherwise)."""
        try:
            if near is not None and np.any(row[:-1]):
                w = near.solve_bordered(near.P.Fmu, row, rhs, 0)
                for _ in range(4):
                    error, r = self._backward_error(P, row, rhs, w)
                    if error <= enough:
                        return w
                    w = w + near.solve_bordered(near.P.Fmu, row, r, 0)
        except (np.linalg.LinAlgError, RuntimeError):
            pass
        try:
            fac = self.system.factor(P)
            self._last_factor = fac
            w = fac.solve_bordered(P.Fmu, row, rhs, 0)
            if not np.any(row[:-1]):  # fixed parameter: one backward-stable LU solve
                return w
            for refined in range(4):  # refined where a fold is near, until rounding
                error, r = self._backward_error(P, row, rhs, w)
                if error <= enough or (refined == 1 and error <= BORDERED_TOL) or refined == 3:
                    break
                w = w + fac.solve_bordered(P.Fmu, row, r, 0)
            if error <= BORDERED_TOL:
                return w
        except (np.linalg.LinAlgError, RuntimeError):
            pass
        return sparse_lu(self.system.bordered(P, row)).solve(rhs)

    @staticmethod
    def _backward_error(P: KKTPoint, row: np.ndarray, rhs: np.ndarray,
                        w: np.ndarray) -> tuple[float, np.ndarray]:
        """Componentwise backward error of w as a solution of [[J, F_mu], [row]] w = rhs,
        and the residual."""
        parts = getattr(P, "apply_abs", None)  # (a point that J need not be made for)
        Jw, scale_J = parts(w[:-1]) if parts is not None else _apply_abs(P.J, w[:-1])
        r = rhs - np.append(Jw + P.Fmu * w[-1], row @ w)
        scale = np.append(scale_J + abs(P.Fmu) * abs(w[-1]), abs(row) @ abs(w)) + abs(rhs)
        return float(np.max(np.abs(r) / (scale + 1e-300))), r

    def correct(self, w0: np.ndarray, wp: np.ndarray, tau: np.ndarray, ds: float,
                max_iter: int = 10, derivative: bool = True) -> State | None:
        """Newton on [F; <W tau, w - wp> - ds] from w0; None if it does not converge or
        its end point is not accepted."""
        row = self.W * tau
        return self._bordered_newton(w0, lambda w: (row @ (w - wp) - ds, row), max_iter,
                                     derivative, 1e-12 * (1 + abs(ds)))

    def _bordered_newton(self, w0: np.ndarray, constraint, max_iter: int, derivative: bool,
                         tol: float) -> State | None:
        """Newton on [F(z; mu); c(w)] = 0 from w0 for ``constraint(w) -> (c, dc/dw)``:
        it stops on a predicted convergence that the acceptance rule confirms with
        |c| <= tol, and the accepted state keeps the last factorisation (``near``, with
        ``derivative``) for a tangent solved next."""
        t0 = time.perf_counter()
        system = self.system
        memo = _Memo(lambda w: system.evaluate(w, derivative))

        def linearise(w):
            P = memo(w)
            c, row = constraint(w)
            return np.append(P.F, c), lambda rhs: self.update(w, self._solve_bordered(
                P, row, rhs, enough=NEWTON_SOLVE_TOL))

        def confirm(w):
            return abs(constraint(w)[0]) <= tol and self._confirm(w, memo(w))

        self._last_factor = None
        out = newton(w0, linearise, max_iter, confirm=confirm,
                     scale=getattr(system, "step_scale", None), cycling=self.cycling)
        if out is None:
            return None
        w, it = out
        st = self._accepted(w, memo(w), it, t0)
        if st is not None and derivative:
            st.near = self._last_factor
        self._last_factor = None
        return st

    #: the corrector gives up where two residuals in a row repeat, to this fraction,
    #: those two, three or four iterations before (:func:`~casshell.solvers.newton.newton`'s
    #: ``cycling``; None: never)
    cycling: float | None = None

    def update(self, w: np.ndarray, dw: np.ndarray) -> np.ndarray:
        """The corrector's Newton update dw at w as applied (a subclass may keep it in
        a domain, e.g. contact forces positive): dw itself."""
        return dw

    def _accepted(self, w: np.ndarray, P: KKTPoint, iterations: int, t0: float) -> State | None:
        if self._confirmed is P or self.system.check(w, P).ok:
            return State(w, P, iterations, time.perf_counter() - t0)
        return None

    def _confirm(self, w: np.ndarray, P: KKTPoint) -> bool:
        """Whether Newton may stop at w on a predicted convergence: the acceptance rule
        by its tolerances alone (no rounding floor is measured for a point that may
        simply need one more iteration); remembered for :meth:`_accepted`."""
        ok = self.system.check(w, P, floor=False).ok
        self._confirmed = P if ok else None
        return ok

    #: the backward error to which a curve's tangents are solved (a fold's, located
    #: from them, always to CLEAN_TOL)
    tangent_tol: float = CLEAN_TOL

    def tangent(self, st: State, tau_prev: np.ndarray, tol: float | None = None) -> np.ndarray:
        """Unit tangent (W-norm) at a state, oriented along tau_prev, solved to the
        backward error ``tol`` (default :attr:`tangent_tol`)."""
        rhs = np.zeros(len(st.w))
        rhs[-1] = 1.0
        near, st.near = st.near, None
        tau = self._solve_bordered(st.kkt, self.W * tau_prev, rhs, near=near,
                                   enough=self.tangent_tol if tol is None else tol)
        return tau / math.sqrt(float(tau @ (self.W * tau)))

    def solve_constrained(self, w0: np.ndarray, constraint, max_iter: int = 10) -> State | None:
        """Newton on [F(z; mu); c(w)] = 0 from w0, for a scalar constraint ``constraint(w)
        -> (c, dc/dw)`` that replaces the arclength row (e.g. d(z) = d*, which
        parametrises a branch by d where it folds in mu); like :meth:`correct`, the
        state keeps the last factorisation for a tangent solved next."""
        return self._bordered_newton(w0, constraint, max_iter, True, 1e-12)

    def solve_at(self, w0: np.ndarray, max_iter: int = 10) -> State | None:
        """Newton at the fixed parameter w0[-1] from w0 (no predictor)."""
        return self._newton_fixed(np.asarray(w0, dtype=float), max_iter)

    def _newton_fixed(self, w0: np.ndarray, max_iter: int = 10) -> State | None:
        """Newton on F(z; mu) = 0 at the fixed parameter w0[-1], from w0: what
        :meth:`correct` does with a parameter row, without the bordering (and without
        dF/dmu); the same loop and acceptance.  The point Newton stops at is checked
        from F alone there (:meth:`ContinuationSystem.residual`, evaluated once for
        the confirmation and the acceptance); the state's ``jac`` is the last Newton
        Jacobian (at the iterate before it)."""
        t0 = time.perf_counter()
        mu = float(w0[-1])
        system = self.system
        last = [None]  # the last linearisation's KKT point
        checked = [None, None]  # the last residual evaluation: (z, F alone at (z, mu))
        made = [None, None]  # the last (z, w = (z, mu)) made

        def at(z):  # newton() confirms and returns the same array: w made once
            if made[0] is not z:
                w = np.empty(len(z) + 1)
                w[:-1] = z
                w[-1] = mu
                made[:] = [z, w]
            return made[1]

        def residual(z):  # (and evaluated once)
            if checked[0] is not z:
                checked[:] = [z, system.residual(at(z))]
            return checked[1]

        def linearise(z):
            P = last[0] = system.evaluate(at(z), derivative=False)
            return P.F, lambda rhs: system.factor(P).solve(rhs)

        scale = getattr(system, "step_scale", None)
        out = newton(w0[:-1], linearise, max_iter,
                     confirm=lambda z: self._confirm(at(z), residual(z)),
                     scale=None if scale is None else scale[:-1], cycling=self.cycling)
        if out is None:
            return None
        w = at(out[0])
        st = self._accepted(w, residual(out[0]), out[1], t0)
        if st is not None:
            st.jac = last[0]
        return st

    def full(self, st: State) -> State:
        """st with the full KKT data (J and dF/dmu) at its point, for a tangent."""
        if not st.has_jacobian:
            st.kkt = self.system.evaluate(st.w, True)
            st.jac = None
        return st

    def fixed(self, st: State, mu: float, prev: State | Sequence[State] | None = None,
              derivative: bool = True) -> State | None:
        """The equilibrium at parameter mu reached by Newton from state st, predicted by
        the polynomial through st and the earlier states ``prev`` (one: the secant; two:
        a parabola; more: of the degree they support, :func:`_extrapolate_adaptive`: a
        history of eight on a smooth branch leaves one Newton update per step instead
        of two).  ``derivative=False``: dF/dmu is not computed, since a step at a
        fixed parameter does not need it; the state then carries F alone (its check),
        not J, and cannot give a tangent or a stability."""
        guess = _extrapolate([st] + ([prev] if isinstance(prev, State) else list(prev or ())), mu)
        guess[-1] = mu
        if not derivative:
            return self._newton_fixed(guess)
        new = self.correct(guess, st.w, self.unit_mu(), (mu - st.w[-1]) * self.W[-1],
                           derivative=derivative)
        if new is not None and abs(new.w[-1] - mu) > 1e-9 * max(1.0, abs(mu)):
            return None
        if new is not None:
            new.near = None  # kept by callers that may never ask for its tangent
        return new

    def locate_fold(self, st: State, tau: np.ndarray, ds: float, tau_end: np.ndarray,
                    tol: float = 1e-12) -> tuple[State, np.ndarray] | None:
        """Fold between st (arclength 0) and the accepted point at ds: the zero of the
        parameter component of the tangent, by the Illinois variant of regula falsi.
        The parameter is stationary there, so its error is quadratic in that of s."""
        a, fa = 0.0, float(tau[-1])
        b, fb = ds, float(tau_end[-1])
        best = None
        side = 0
        for _ in range(80):
            c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not (min(a, b) < c < max(a, b)):
                c = 0.5 * (a + b)
            sc = self.correct(st.w + c * tau, st.w, tau, c)
            if sc is None:
                return best
            tc = self.tangent(sc, tau, CLEAN_TOL)
            fc = float(tc[-1])
            best = (sc, tc)
            if fc == 0.0 or abs(b - a) < tol * max(1.0, abs(ds)):
                break
            a, fa, b, fb, side = _illinois(a, fa, b, fb, c, fc, side)
        return best

    def follow(self, st: State, direction: float, start: float, stop: float, *,
               step: float, max_step: float, min_step: float, max_points: int,
               max_angle: float, on_point=None, orient: np.ndarray | None = None,
               bifurcations: bool = False, before: tuple | None = None,
               natural: bool = True, arclength: bool = True,
               tangent: np.ndarray | None = None) -> Followed:
        """Pseudo-arclength continuation from st towards ``stop``.  ``on_point(state,
        tangent, followed)`` is called at every accepted point (not the first, nor the
        end point at ``stop``); a true return value (a reason) stops the curve there.
        ``orient``: the direction the first tangent is oriented along (default the
        parameter's ``direction``; a curve continued past a fold needs its own).
        ``bifurcations``: detect and locate bifurcations (module docstring; the system
        gives ``negative`` and ``smallest``).  ``before``: (state, tangent) of a point
        that precedes st on the curve (the bifurcation a crossing curve starts at), the
        first of the followed states.  ``natural=False``: every step by arclength (a
        branch born at a pitchfork that ends at another is steep in the parameter
        there, and a step at a fixed parameter past its end lands on the parent).
        ``arclength=False``: every step at a fixed parameter (natural-parameter
        continuation: the parameter advances by ``step * |stop - start|``, with the same
        step control; it cannot pass a fold: the step collapses before it).
        ``tangent``: the first tangent where it is known (W-unit and oriented: the same
        curve's, carried over to other equations that st solves as they are), instead of
        one solved at st."""
        span = abs(stop - start)
        cos_min = math.cos(math.radians(max_angle))
        tau = (self.tangent(self.full(st), direction * self.unit_mu() if orient is None else orient)
               if tangent is None else tangent)
        out = Followed([st], [tau]) if before is None else Followed([before[0], st], [before[1], tau])
        ds = step
        root_w = math.sqrt(self.W[-1])
        reach = 0.0  # the farthest the branch has got from start towards stop
        curvature, exact = None, True  # d tau / ds of the last step; whether tau is exact
        natural_steps = natural
        while True:
            if len(out.states) >= max_points:
                out.reason = f"stopped after max_points={max_points} points"
                break
            natural = not arclength or (natural_steps and abs(tau[-1]) * root_w > NATURAL_SHARE
                                        and len(out.states) >= 2)
            if natural:  # steep in the parameter: a step at the next value, no bordering
                mu = float(st.w[-1] + (ds * tau[-1] if arclength else direction * ds / root_w))
                if (mu - stop) * direction >= 0:
                    natural, mu = not arclength, stop
                if natural:
                    new = self.fixed(st, mu, out.states[-3:-1] or None, derivative=False)
                    tau_new = None
                    if new is not None:
                        dw = new.w - st.w
                        tau_new = dw / math.sqrt(float(dw @ (self.W * dw)))
                        if tau_new[-1] * tau[-1] <= 0:  # a fold passed: redo by arclength
                            new, natural = None, not arclength
            if not natural:
                self.full(st)
                guess = st.w + ds * tau
                if curvature is not None:  # second order: error O(ds^3), not O(ds^2)
                    guess += 0.5 * ds * ds * curvature
                new = self.correct(guess, st.w, tau, ds)
                tau_new = self.tangent(new, tau) if new is not None else None
            if new is None or float(tau_new @ (self.W * tau)) < cos_min:
                if not exact and new is not None:
                    # tau is the secant of the last natural step, which may span a
                    # sharp turn (contact starting): measure the turn from the exact
                    # tangent at st instead, at the same step
                    tau = self.tangent(self.full(st), tau)
                    exact, curvature = True, None
                    continue
                ds *= 0.5
                if ds < min_step:
                    out.reason = (f"step size collapsed at parameter {st.w[-1]:.8g}: the Newton "
                                  f"corrector failed or the tangent turned by more than "
                                  f"{max_angle:g} degrees")
                    break
                continue
            mu_new = float(new.w[-1])
            if (mu_new - stop) * direction >= 0:  # past the end: finish exactly at stop
                end = self.fixed(st, stop)
                if end is not None:
                    tau_end = self.tangent(end, tau)
                    if bifurcations:
                        dw = end.w - st.w
                        self._bifurcation(st, tau, math.sqrt(float(dw @ (self.W * dw))), end,
                                          tau_end, bool(tau[-1] * tau_end[-1] < 0), out)
                    out.states.append(end)
                    out.tangents.append(tau_end)
                    out.reason = "reached"
                    break
                ds *= 0.5
                if ds < min_step:
                    out.reason = f"could not converge at the end value {stop:g}"
                    break
                continue
            folded = tau[-1] != 0 and np.sign(tau_new[-1]) != np.sign(tau[-1])
            if folded:
                found = self.locate_fold(st, tau, ds, tau_new)
                if found is not None:
                    out.folds.append(FoldState(len(out.states), found[0], found[1]))
            if bifurcations:
                self._bifurcation(st, tau, ds, new, tau_new, folded, out)
            out.states.append(new)
            out.tangents.append(tau_new)
            if on_point is not None:
                reason = on_point(new, tau_new, out)
                if reason:
                    out.reason = reason
                    break
            reach = max(reach, (mu_new - start) * direction)  # a huge span must not let
            if (mu_new - start) * direction < -0.05 * min(span, reach):  # it wander back
                out.reason = f"branch turned back and left the interval at parameter {mu_new:.6g}"
                break
            # the curve's curvature from two exact tangents one step apart (the
            # tangent of a natural step is a secant: no curvature from it)
            curvature = (tau_new - tau) / ds if not natural and exact else None
            exact = not natural
            st, tau = new, tau_new
            if new.iterations <= 3:
                ds = min(ds * 1.5, max_step)
            elif new.iterations >= 6:
                ds *= 0.7
        return out


class _Memo:
    """The last evaluation of ``f`` at a point, reused when asked at the same point
    again (Newton's confirmation and its next linearisation, or the final check)."""

    def __init__(self, f):
        self.f, self.w, self.value = f, None, None

    def __call__(self, w: np.ndarray):
        if self.w is None or not np.array_equal(self.w, w):
            self.w, self.value = np.array(w, copy=True), self.f(w)
        return self.value


def _extrapolate(states: list[State], mu: float) -> np.ndarray:
    """Polynomial extrapolation of the states' w to parameter mu (distinct parameters):
    through all of them for up to three (Lagrange), else of the degree the states
    themselves support (:func:`_extrapolate_adaptive`)."""
    pts, seen = [], set()
    for s in states:
        v = float(s.w[-1])
        if v not in seen:
            seen.add(v)
            pts.append(s)
    if len(pts) > 3:
        return _extrapolate_adaptive(pts, mu)
    out = np.zeros_like(states[0].w)
    for i, si in enumerate(pts):
        c = 1.0
        for j, sj in enumerate(pts):
            if i != j:
                c *= (mu - sj.w[-1]) / (si.w[-1] - sj.w[-1])
        out += c * si.w
    return out


def _extrapolate_adaptive(pts: list[State], mu: float) -> np.ndarray:
    """Newton's form of the interpolating polynomial through the states, nearest mu
    first: the terms through the three nearest (the parabola), then each further
    term while its size (max norm) is below the last one's, i.e. while the series
    still converges (a term that does not shrink is dominated by the curve's
    higher derivatives or by the states' rounding, and only adds error; the sizes
    are taken over every SIZE_STRIDE-th unknown, which decides the degree as well as
    all of them do on the traces measured, at a fraction of the cost).  On a
    smooth branch with steps 0.1 (Volvox, k = 0..8) the polynomial through nine
    states predicts to 1e-11 relative (median), the parabola to 1e-6, so that one
    Newton update converges."""
    pts = sorted(pts, key=lambda s: abs(mu - float(s.w[-1])))
    x = [float(s.w[-1]) for s in pts]
    M = len(x)
    # R[m, i]: the weight of state i in the Newton term of degree m,
    # prod_{j<m} (mu - x_j) f[x_0..x_m], f[x_0..x_m] = sum_{i<=m} y_i / prod_{j<=m, j!=i} (x_i - x_j)
    rows = []
    inv = [1.0] * M  # 1 / prod_{j<=m, j!=i} (x_i - x_j), updated for each m
    lead = 1.0  # prod_{j<m} (mu - x_j)
    for m in range(M):
        xm = x[m]
        d = 1.0
        for i in range(m):
            inv[i] /= x[i] - xm
            d *= xm - x[i]
        inv[m] = 1.0 / d
        rows.append([lead * v for v in inv[: m + 1]] + [0.0] * (M - 1 - m))
        lead *= mu - xm
    R = np.array(rows)
    Y = np.stack([s.w for s in pts])
    size = np.abs(R @ Y[:, ::SIZE_STRIDE]).max(axis=1)  # (sampled: only decides the degree)
    m = 3
    while m < M and size[m] < size[m - 1]:
        m += 1
    return R[:m].sum(axis=0) @ Y
