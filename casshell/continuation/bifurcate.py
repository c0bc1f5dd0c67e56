"""The location of bifurcations on a followed curve, a part of
:class:`~casshell.continuation.core.Continuer`.

Bifurcations (``follow(..., bifurcations=True)``, for systems that give the inertia,
``negative(state)``, and the eigenvalue of smallest magnitude, ``smallest(state)``, of
their reduced Hessian): the determinant of the bordered matrix [[J, F_mu], [tau^T]]
is det J / tau_mu, so it changes sign where the parity of the inertia changes without
a fold, or where the curve folds without an inertia change (a bifurcated branch
meeting its parent at a pitchfork).  Only the ends of each step are compared: two
bifurcations within one step cancel and are not seen (``max_step`` bounds the
window that can hide them).  Both are simple bifurcation points, where a
second curve crosses.  The first kind is located by regula falsi on the signed
eigenvalue (-1)^(inertia) |lambda_min|, the second like a fold.  The crossing curve
leaves along the null vector of the bordered matrix there (:meth:`Continuer.kernel`,
by inverse iteration), the direction in the null space of [J, F_mu] orthogonal to the
followed curve; :meth:`Continuer.branch_off` takes the first step along it.  A change
of the inertia by two at once without a fold (a double eigenvalue) is recorded
between its points, not located.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sps

from ..linalg.sparse import sparse_lu
from .protocol import BifurcationState, Followed, State

__all__ = ["BifurcationLocator", "illinois"]


class BifurcationLocator:
    """The bifurcation part of :class:`~casshell.continuation.core.Continuer` (module
    docstring): it uses the continuer's ``system``, ``W``, ``correct`` and ``full``."""

    def negative(self, st: State) -> int:
        """The inertia of st's reduced Hessian (the system's ``negative``), kept on st."""
        if st.negative is None:
            st.negative = int(self.system.negative(st))
        return st.negative

    def locate_bifurcation(self, st: State, tau: np.ndarray, ds: float,
                           tol: float = 1e-10) -> State | None:
        """The bifurcation between st (arclength 0) and the accepted point at ds where
        the parity of the inertia differs: the zero of (-1)^(inertia - inertia(st))
        |lambda_min| (continuous, lambda_min crossing zero there), by the Illinois
        variant of regula falsi; the corrected trial of smallest |lambda_min|.  The
        bordered systems are singular at the bifurcation itself, so the bracket stops
        at ``tol`` (relative to ds) or when a corrector fails."""
        n0 = self.negative(st)

        def test(c, nudge=0.0):
            sc = self.correct(st.w + c * tau, st.w, tau, c)
            if sc is None and nudge:  # on the bifurcation itself (singular): just beside it
                return test(c + nudge)
            if sc is None:
                return None, math.nan
            sign = 1.0 if (self.negative(sc) - n0) % 2 == 0 else -1.0
            return sc, sign * abs(float(self.system.smallest(sc)))

        a, fa = 0.0, abs(float(self.system.smallest(self.full(st))))
        b = ds
        sb, fb = test(b)
        if sb is None or not fb < 0:
            return None
        best, fbest = sb, abs(fb)
        ends = {1.0: (st, fa), -1.0: (sb, fb)}  # the latest trial on either side
        side = 0
        for _ in range(60):
            c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not (min(a, b) < c < max(a, b)):
                c = 0.5 * (a + b)
            sc, fc = test(c, 1e-6 * (b - a))
            if sc is None:  # inside the singular neighbourhood: interpolate the bracket
                return self._between(ends, best)
            ends[1.0 if fc > 0 else -1.0] = (sc, fc)
            if abs(fc) < fbest:
                best, fbest = sc, abs(fc)
            if fc == 0.0 or abs(b - a) < tol * max(1.0, abs(ds)):
                break
            a, fa, b, fb, side = illinois(a, fa, b, fb, c, fc, side)
        return best

    def _between(self, ends: dict, best: State) -> State:
        """The zero of the test function interpolated linearly between the last
        trials either side of it, where the corrector cannot converge nearer (its
        residual is second order in their distance); ``best`` if that point is not
        accepted."""
        (sp, fp), (sn, fn) = ends[1.0], ends[-1.0]
        t = fp / (fp - fn)
        w = sp.w + t * (sn.w - sp.w)
        P = self.system.evaluate(w, True)
        if not self.system.check(w, P, floor=False).ok:
            return best
        return State(w, P, 0, 0.0)

    def kernel(self, st: State, tau: np.ndarray, iterations: int = 4) -> tuple[np.ndarray, float]:
        """The direction a crossing curve leaves a bifurcation st along: the null vector
        of the bordered matrix [[J, F_mu], [W tau]] (tau the followed curve's tangent),
        by inverse iteration with a sparse LU, W-orthogonal to tau and of unit W-norm;
        and its residual |B phi|_inf / |B|_1 (small at a bifurcation)."""
        P = self.full(st).kkt
        B = sps.csc_matrix(self.system.bordered(P, self.W * tau))
        lu = sparse_lu(B)
        v = np.random.default_rng(0).standard_normal(B.shape[0])
        for _ in range(iterations):
            v = lu.solve(v / np.linalg.norm(v))
        v = v - float(v @ (self.W * tau)) * tau
        v /= math.sqrt(float(v @ (self.W * v)))
        norm = float(abs(B).sum(axis=0).max())
        return v, float(np.max(np.abs(B @ v)) / (norm * np.max(np.abs(v))))

    def branch_off(self, st: State, phi: np.ndarray, ds: float) -> State | None:
        """The first point of the curve crossing at the bifurcation st in direction phi
        (:meth:`kernel`): the corrector on the hyperplane <W phi, w - w_st> = ds from
        the predictor w_st + ds phi; None if it fails or lands farther from the
        predictor than 10 ds (a crossing curve at more than 84 degrees to phi: another
        curve)."""
        new = self.correct(st.w + ds * phi, st.w, phi, ds)
        if new is None:
            return None
        off = new.w - (st.w + ds * phi)
        if math.sqrt(float(off @ (self.W * off))) > 10 * abs(ds):
            return None
        return new

    def _bifurcation(self, st: State, tau: np.ndarray, ds: float, new: State,
                     tau_new: np.ndarray, folded: bool, out: Followed) -> None:
        """Record a bifurcation between st and new (module docstring): the parity of
        the inertia changes without a fold, or a fold leaves the inertia unchanged (that
        fold is then this bifurcation, not a fold)."""
        before, after = self.negative(st), self.negative(new)
        if before < 0 or after < 0:  # undetermined inertia: no verdict
            return
        odd = (after - before) % 2 == 1
        here = len(out.states)
        if folded and not odd:
            if out.folds and out.folds[-1].after == here:
                fs = out.folds.pop()
                out.bifurcations.append(BifurcationState(here, fs.state, tau, turns=True))
        elif odd and not folded:
            found = self.locate_bifurcation(st, tau, ds)
            out.bifurcations.append(BifurcationState(here, found, tau) if found is not None
                                    else BifurcationState(here, new, tau, located=False))
        elif after != before and not folded:  # by two at once: recorded, not located
            out.bifurcations.append(BifurcationState(here, new, tau, located=False))


def illinois(a, fa, b, fb, c, fc, side):
    """One update of the Illinois variant of regula falsi: the trial c (value fc)
    replaces the end of the bracket [a, b] with the same sign, and the other end's
    value is halved when the same end is replaced twice in a row."""
    if (fc > 0) == (fb > 0):
        if side == -1:
            fa *= 0.5
        return a, fa, c, fc, -1
    if side == 1:
        fb *= 0.5
    return c, fc, b, fb, 1
