"""The walk along a fold curve in two parameters, on one mesh.

The fold curve is the zero set of g(c, param2) = k'(c), the slope of the one-parameter
branch in ``param`` (k) parametrised by the branch coordinate c (d, or the mean radius
r where d is stationary along the branch), at the second parameter param2 (w): a
continuation system of one unknown, z = c, with mu = param2 (:class:`FoldSystem`),
whose F is one probe (:meth:`ShellFamily.probe`: a Newton solve at fixed (c, param2)
with k free, and one bordered solve [J, F_k; grad c, 0] tau = e for k'(c) = tau_k) and
whose derivatives are differences of probes.  :class:`~casshell.continuation.core.Continuer`
follows it by pseudo-arclength with its own step control (:func:`_walk`), so the walk
passes the turning points of the curve in param2 (the cusps), which the continuer's
fold detection locates (the cusp between the two starting folds is one).  A single
fold at a given c (a start, a coarse mesh's point, a vertex of a parabola) is the root
in param2 of g by the secant method (:func:`_fold_at`); a cusp from computed points
alone (a coarse mesh's, or where the continuation located none) is the extremum of
param2 over d, refined by parabola vertices (:func:`_extremum`).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.sparse as sps

from ..discrete.kkt import KKTPoint
from ..errors import CasshellWarning, SolverError
from ..solvers.newton import Acceptance
from .core import Continuer, SmallSystem, State
from .curves import _SECANT_ITER
from .family import Probe, probe_near

__all__ = ["FoldSystem"]

_SECANT_TOL = 1e-11  # estimated relative error of param2 that ends the secant iteration
_COARSE_TOL = 1e-9  # the same on the coarse meshes: their values enter the extrapolation
#                      only through differences of 1e-7 and more (the error bars)


def _secant(fam, g_at, seed: Probe, a: float = 0.0, b: float = 1e-4,
            reach: float = 0.2, rate: float = math.nan, coord: str = "d",
            tol: float = _SECANT_TOL) -> Probe | None:
    """The root of the fold condition k'(c) = 0 along a line of (c, param2) points
    ``g_at(sigma) -> (c, param2)`` (c: the branch coordinate ``coord``) by the secant
    method in sigma (solves from seed).
    The second point is b, or the Newton step from a if ``rate`` (an estimate of
    d slope / d sigma, from a neighbouring search) is given."""
    da, va = g_at(a)
    # the search's param2 component per unit sigma: with the search along the gradient
    # of k'(c) (a fold search in param2, or a walk's search normal to the curve) the
    # rate in param2 at fixed c is rate times it
    nw = g_at(a + 1.0)[1] - va

    def found_at(p, r):
        p.rate = r
        p.rate_v2 = r * nw if nw else math.nan
        return p

    pa = fam.probe(va, seed, da, coord)
    if pa is None:
        return None
    if math.isfinite(rate) and rate != 0:
        step = -pa.slope / rate
        if 0 < abs(step) <= reach:
            b = a + step
        if pa.slope == 0:
            return found_at(pa, rate)
    db, vb = g_at(b)
    pb = fam.probe(vb, pa, db, coord)
    if pb is None:
        return None
    sa, sb = a, b
    found = math.nan  # the rate of the last pair whose slopes differ well beyond their
    for _ in range(_SECANT_ITER):  # rounding (1e-9): the closest pairs give only noise
        if pb.slope == pa.slope:
            return None
        if abs(pb.slope - pa.slope) >= 1e-6:
            found = (pb.slope - pa.slope) / (sb - sa)
        sc = sb - pb.slope * (sb - sa) / (pb.slope - pa.slope)
        if not math.isfinite(sc) or abs(sc) > reach:
            return None
        dc, vc = g_at(sc)
        if abs(vc - g_at(sb)[1]) + abs(dc - g_at(sb)[0]) <= tol * (1 + abs(vc)):
            # the next step, pb's error, is below tol
            return found_at(pb, found if math.isfinite(found) else rate)
        # the start: the states of a and b extrapolated linearly in sigma to sc (on one
        # mesh size, node by node: the nodes move smoothly with param2)
        wa, wb = pa.state.w, pb.state.w
        start = wb + (wb - wa) * ((sc - sb) / (sb - sa)) if len(wa) == len(wb) else None
        pc = fam.probe(vc, pb, dc, coord, start=start)
        if pc is None and start is not None:  # the extrapolation overshot: from b
            pc = fam.probe(vc, pb, dc, coord)
        if pc is None:
            return None
        step, prev = abs(sc - sb), abs(sb - sa)
        sa, pa, sb, pb = sb, pb, sc, pc
        # the secant method's error after a step is about step^2 / previous step (its
        # order is 1.6): sc is accepted once that, not the step itself, is below tol
        if step * min(1.0, step / prev if prev else 1.0) <= tol * (1 + abs(vc)) \
                or pb.slope == 0:
            return found_at(pb, found if math.isfinite(found) else rate)
    return None


def _fold_at(fam, d: float, v2a: float, v2b: float, seed: Probe,
             rate: float = math.nan, coord: str = "d", tol: float = _SECANT_TOL) -> Probe | None:
    """The fold at coordinate ``coord`` = d: the root in param2 of k'(d; param2), from
    v2a and v2b (or from v2a with the slope's rate of change in param2, ``rate``)."""
    return _secant(fam, lambda sg: (d, v2a + sg), seed, 0.0, v2b - v2a, rate=rate,
                   coord=coord, tol=tol)


_H = 1e-6  # the finite-difference step (relative) of the derivatives of k'(c)
_MAX_ANGLE = 30.0  # degrees the curve's tangent may turn in one step


class FoldSystem(SmallSystem):
    """The fold condition as a continuation system of one unknown: F(z; mu) = k'(c), the
    slope of the one-parameter branch at the branch coordinate z = c (``coord``) and
    the second parameter mu = param2, from one probe of the family (a solve at fixed
    (c, param2), k free, and one bordered solve: :meth:`ShellFamily.probe`).  Its zero
    set is the fold curve.  J = dF/dc and dF/dmu are forward differences of probes a
    relative 1e-6 away (their error, 1e-6 relative, slows Newton's convergence only
    in the sixth digit; the zero found is that of F itself).  A point is accepted
    where the distance |F| / |grad F| from the curve it estimates is at most ``tol``
    (1 + |param2|), the secant search's tolerance (at a fixed param2: |F| / |dF/dc|,
    the error in c).  Each probe starts from the
    nearest one made, moved along its branch tangent and its derivative in param2 (a
    start that fails is retried from that probe's state)."""

    W = (1.0, 1.0)  # arclength in the (c, param2) plane

    def __init__(self, fam, seed: Probe, coord: str, tol: float = _SECANT_TOL):
        self.fam, self.coord, self.tol = fam, coord, tol
        self._probes: dict[tuple[float, float], Probe] = {}  # the last 64 made
        self._pinned: dict[tuple[float, float], Probe] = {}  # those of the curve's points
        self._pinned[(float(seed.at(coord)), float(seed.v2))] = seed

    def _keep(self, key, p: Probe) -> None:
        self._probes[key] = p
        if len(self._probes) > 64:
            self._probes.pop(next(iter(self._probes)))

    def probe_at(self, c: float, v2: float) -> Probe | None:
        """The probe at (c, param2 = v2), made once."""
        key = (float(c), float(v2))
        if key in self._pinned or key in self._probes:
            return self._pinned.get(key) or self._probes[key]
        base = min([*self._probes.values(), *self._pinned.values()],
                   key=lambda p: math.hypot(p.at(self.coord) - c, p.v2 - v2))
        p = probe_near(self.fam, base, v2, c, self.coord)
        if p is not None:
            self._keep(key, p)
        return p

    def probe_of(self, w: np.ndarray) -> Probe:
        """The probe of an evaluated point w = (c, param2) of the curve, kept."""
        key = (float(w[0]), float(w[1]))
        if key not in self._pinned:
            self._pinned[key] = self._probes.get(key) or self.probe_at(*key)
        return self._pinned[key]

    def _difference(self, p: Probe, c: float, v2: float, axis: int) -> tuple[float, Probe] | None:
        """The forward (else backward) difference of the slope along c (axis 0) or
        param2 (axis 1), and the probe it used."""
        x = (c, v2)[axis]
        for h in (_H * (1 + abs(x)), -_H * (1 + abs(x))):
            q = self.probe_at(c + h, v2) if axis == 0 else self.probe_at(c, v2 + h)
            if q is not None:
                return (q.slope - p.slope) / h, q
        return None

    def evaluate(self, w, derivative=True):
        c, v2 = float(w[0]), float(w[1])
        nan = np.array([math.nan])
        p = self.probe_at(c, v2)
        dc = self._difference(p, c, v2, 0) if p is not None else None
        dv = self._difference(p, c, v2, 1) if dc is not None and derivative else None
        if dc is None or (derivative and dv is None):
            return KKTPoint(nan, sps.csc_matrix(nan[:, None]), nan if derivative else None)
        p.rate_c = abs(dc[0])
        if dv is not None:
            h = dv[1].v2 - v2
            if len(dv[1].state.w) == len(p.state.w):  # node by node: the nodes move
                p.dw = (dv[1].state.w - p.state.w) / h  # smoothly with param2
            p.rate, p.rate_v2 = math.hypot(dc[0], dv[0]), dv[0]
        return KKTPoint(np.array([p.slope]), sps.csc_matrix(np.array([[dc[0]]])),
                        np.array([dv[0]]) if derivative else None)

    def factor(self, P):
        return _Dense(P)

    def residual(self, w):
        p = self.probe_at(float(w[0]), float(w[1]))
        return KKTPoint(np.array([math.nan if p is None else p.slope]),
                        sps.csc_matrix(np.array([[math.nan]])))

    def check(self, w, P, floor=True):
        return curve_acceptance(
            P, self.tol * (1 + abs(float(w[1]))),
            [*self._probes.values(), *self._pinned.values()],
            lambda p: math.hypot(p.at(self.coord) - w[0], p.v2 - w[1]), "rate_c")


def curve_acceptance(P: KKTPoint, tol: float, made: list, distance, rate: str) -> Acceptance:
    """The acceptance of a point of a one-unknown curve system (:class:`FoldSystem`,
    the Maxwell curve's): the distance |F| / |grad F| from the curve it estimates at
    most ``tol``; at a fixed param2 (no dF/dmu) the gradient is the derivative in the
    unknown (attribute ``rate``) of the nearest by ``distance`` of the probes ``made``
    that has it (the last iterate's)."""
    res = abs(float(P.F[0]))
    if P.Fmu is not None:
        grad = math.hypot(float(P.J[0, 0]), float(P.Fmu[0]))
    else:
        near = [p for p in made if math.isfinite(getattr(p, rate))]
        grad = getattr(min(near, key=distance), rate) if near else 1.0
    return Acceptance(math.isfinite(res) and res <= tol * grad, res, 0.0)


class _Dense:
    """The factorisation of FoldSystem's 1 x 1 J: its bordered system is 2 x 2."""

    def __init__(self, P: KKTPoint):
        self.P, self.j = P, float(P.J[0, 0])

    def solve(self, b):
        if self.j == 0 or not math.isfinite(self.j):
            raise np.linalg.LinAlgError("singular")
        return np.asarray(b, dtype=float) / self.j

    def solve_bordered(self, Fmu, row, rhs, refinements: int = 1):
        return np.linalg.solve(np.array([[self.j, float(Fmu[0])], list(row)]), rhs)


class _FoldContinuer(Continuer):
    """The continuer of a fold curve: its folds (the cusps) located to 1e-8 of the step
    in arclength (param2 is stationary there: its error is quadratic in that)."""

    def locate_fold(self, st, tau, ds, tau_end, tol=1e-8):
        return super().locate_fold(st, tau, ds, tau_end, tol)


_SWITCH = 1.0  # |d(other coordinate)/d(coordinate)| along the branch that switches
_SINGULAR, _GROWTH = 1e3, 1.8  # |grad k'(c)| above _SINGULAR, grown by _GROWTH at each
#                                of the last two to four points, or past its peak there,
#                                ends a side


def _walk(fam, start: Probe, direction: tuple, lo: float, hi: float, step: float,
          target: Probe | None = None, max_points: int = 400,
          cusps: list | None = None) -> tuple[list[Probe], str]:
    """One side of a fold curve from ``start`` (to ``target`` if given): the zero set of
    :class:`FoldSystem` followed by :meth:`Continuer.follow` (pseudo-arclength in the
    (c, param2) plane, steps up to ``step``, down to 1e-3 of it; it passes turning
    points in param2, the cusps, which its fold detection locates and appends to
    ``cusps``), oriented along ``direction`` in (c, param2) at the start.  c is the
    branch coordinate d, or the mean radius r where d is nearly stationary along the
    branch (|dr/dd| > 1 switches to r, |dd/dr| > 1 back: a new follow in the other
    coordinate from the point solved again there).  Returns the points and why the
    side ended: ``"range"`` (a last point at param2 = lo or hi, solved at that value),
    ``"singular"`` (the solves at fixed (c, param2) become singular: |grad k'(c)|
    grows geometrically, by 1.8 or more per point at the last two to four points,
    beyond 1e3, or has passed a peak above 1e3 (the point after the peak is dropped),
    as where the fold curve meets a branch point of the one-parameter branches and
    turns back in param2 at nearly fixed c while k still moves), ``"target"``, or
    ``"failed"`` (the step fell below 1e-3 of ``step``, or ``max_points``)."""
    pts = [start]
    coord = start.coord
    orient = np.array(direction, dtype=float)
    while True:
        system = FoldSystem(fam, pts[-1], coord)
        cont = _FoldContinuer(system)
        last = pts[-1]
        w0 = np.array([last.at(coord), last.v2])
        st0 = State(w0, system.evaluate(w0), 0, 0.0)
        if not np.all(np.isfinite(st0.kkt.F)):
            return pts, "failed"
        ended = {}

        def on_point(st, tau, out):
            p = system.probe_of(st.w)
            prev = system.probe_of(out.states[-2].w)
            if not math.isfinite(p.rate):  # (a step at fixed param2: F and dF/dc alone)
                system.evaluate(st.w, True)
            if p.v2 < lo:
                ended["below"] = out.states[-2]
                return "below"
            if target is not None and coord == "d":
                gap = math.hypot(target.d - p.d, target.v2 - p.v2)
                chord = math.hypot(p.d - prev.d, p.v2 - prev.v2)
                ahead = ((target.d - prev.d) * (p.d - prev.d)
                         + (target.v2 - prev.v2) * (p.v2 - prev.v2))
                if 0 < ahead < chord**2 and gap < chord:  # passed it: the target instead
                    ended["passed"] = True
                    return "target"
                if gap < 1.5 * chord:
                    return "target"
            if abs(p.cross) > _SWITCH and len(pts) + len(out.states) > 2:
                return "switch"
            seen = pts[:-1] + [system.probe_of(s.w) for s in out.states]
            rates = [abs(q.rate) for q in seen[-5:]]
            if len(rates) >= 3 and rates[-1] > _SINGULAR and \
                    all(b >= _GROWTH * a for a, b in zip(rates[:-1], rates[1:])):
                return "singular"
            if rates[-2] > _SINGULAR and rates[-1] < rates[-2]:  # stepped past its peak
                ended["passed"] = True
                return "singular"
            return None

        out = cont.follow(st0, 1.0, lo, hi, step=step, max_step=step, min_step=1e-3 * step,
                          max_points=max_points - len(pts) + 1, max_angle=_MAX_ANGLE,
                          on_point=on_point, orient=orient)
        if cusps is not None:
            cusps.extend(system.probe_of(f.state.w) for f in out.folds)
        states = out.states[1:]
        if ended.get("passed"):
            states.pop()
        if out.reason == "below":  # the end at param2 = lo: solved at that value
            states.pop()
            end = cont.fixed(ended["below"], lo, out.states[-1])
            if end is not None:
                states.append(end)
        new = [system.probe_of(s.w) for s in states]
        if out.reason == "reached" and len(new) and \
                abs(new[-1].v2 - last.v2) + abs(new[-1].at(coord) - last.at(coord)) < 1e-9:
            new.pop()  # (already there: a start at param2 = hi)
        pts += new
        if out.reason == "target":
            pts.append(target)
            return pts, "target"
        if out.reason in ("reached", "below"):
            return pts, "range"
        if out.reason == "singular":
            return pts, "singular"
        if out.reason != "switch":
            return pts, "failed"
        other = "r" if coord == "d" else "d"  # the other coordinate moves faster
        p, prev = pts[-1], pts[-2]
        redo = _fold_at(fam, p.at(other), p.v2, p.v2 + 1e-6, p, coord=other)
        if redo is None:
            return pts, "failed"
        pts[-1] = redo
        orient = np.array([redo.at(other) - prev.at(other), redo.v2 - prev.v2])
        coord = other


def _end(p: Probe, reason: str) -> dict:
    return {"reason": reason, "d": p.d, "value": p.k, "value2": p.v2}


def _march(fam, seeds: list[Probe], lo: float, hi: float, step: float,
           max_points: int = 400, cusps: list | None = None
           ) -> tuple[list[Probe], tuple[float, float], list[dict]]:
    """The fold curve through the cusp on one mesh: from the two seed folds towards each
    other (through the cusp) and outwards from each (:func:`_walk`).  Returns the
    points by arclength, the d range between the seeds, and how its two ends ended;
    the cusps the continuation located go to ``cusps``."""
    a, b = sorted(seeds, key=lambda p: p.d)
    a0 = _fold_at(fam, a.d, a.v2, a.v2 + 1e-4, a)
    b0 = _fold_at(fam, b.d, b.v2, b.v2 + 1e-4, b)
    if a0 is None or b0 is None:
        raise SolverError("the folds of the starting branch could not be solved on the "
                          "fold curve's system")
    inner, _ = _walk(fam, a0, (1.0, 0.0), lo, hi, step, target=b0, max_points=max_points,
                     cusps=cusps)
    if inner[-1] is not b0:
        raise SolverError("the fold curve between the two folds could not be followed")
    left, why_l = _walk(fam, a0, (-1.0, 0.0), lo, hi, step, max_points=max_points, cusps=cusps)
    right, why_r = _walk(fam, b0, (1.0, 0.0), lo, hi, step, max_points=max_points, cusps=cusps)
    return (left[::-1][:-1] + inner + right[1:], (a0.d, b0.d),
            [_end(left[-1], why_l), _end(right[-1], why_r)])


def _piece(fam, seed: Probe, lo: float, hi: float, step: float,
           max_points: int = 400) -> tuple[list[Probe], list[dict]]:
    """A fold curve without a cusp between its seeds, from one fold both ways."""
    p0 = _fold_at(fam, seed.d, seed.v2, seed.v2 + 1e-4, seed)
    if p0 is None:
        raise SolverError(f"the fold at d = {seed.d:.6g} could not be solved on the fold "
                          "curve's system")
    left, why_l = _walk(fam, p0, (-1.0, 0.0), lo, hi, step, max_points=max_points)
    right, why_r = _walk(fam, p0, (1.0, 0.0), lo, hi, step, max_points=max_points)
    return left[::-1][:-1] + right, [_end(left[-1], why_l), _end(right[-1], why_r)]


def _extremum(fam, pts: list[Probe], tol: float = 1e-6,
              between: tuple[float, float] | None = None) -> Probe | None:
    """The extremum of param2 over d (the cusp) near the extreme computed point between
    the two folds it joins (``between``: their d): parabola vertices, each solved
    again, until d moves by less than tol (param2 is quadratic in d there: a d off by
    1e-6 moves it by about 1e-12, and d itself is determined to about the square root of
    param2's accuracy)."""
    if between is not None:
        pts = sorted((p for p in pts if between[0] - 1e-12 <= p.d <= between[1] + 1e-12
                      and p.coord == "d"), key=lambda p: p.d)
    if len(pts) < 3:
        return None
    w = np.array([p.v2 for p in pts])
    interior = w[1:-1]
    i = 1 + int(np.argmin(interior)) if np.min(interior) < min(w[0], w[-1]) else None
    if i is None:
        i = 1 + int(np.argmax(interior)) if np.max(interior) > max(w[0], w[-1]) else None
    if i is None:
        return None
    trio, last = [pts[i - 1], pts[i], pts[i + 1]], pts[i]
    for _ in range(12):
        d = np.array([p.d for p in trio])
        v = np.array([p.v2 for p in trio])
        c2, c1, _ = np.polyfit(d - d[1], v, 2)
        if c2 == 0:
            return None
        dv = d[1] - c1 / (2 * c2)
        if not min(d) - (max(d) - min(d)) <= dv <= max(d) + (max(d) - min(d)):
            return None
        new = _fold_at(fam, dv, last.v2, last.v2 + 1e-5, last)
        if new is None:
            return None
        moved = abs(dv - last.d)
        # the next parabola through the three points nearest the vertex (superlinear;
        # a window kept around it by d held on to the far points, converging linearly)
        trio = sorted(sorted(trio + [new], key=lambda p: abs(p.d - dv))[:3], key=lambda p: p.d)
        last = new
        if moved < tol:
            return new
    warnings.warn(f"fold curve: the cusp's d did not settle to {tol:g} in 12 vertex steps "
                  f"(last at d = {last.d:.8g})", CasshellWarning, stacklevel=3)
    return last


def _cusp_near(fam, seed: Probe, d0: float, v20: float, delta: float) -> Probe | None:
    """The cusp of this family's fold curve near (d0, param2 = v20): folds at d0 and
    d0 +- delta (more outwards until the extreme one is inside), then parabola
    vertices (:func:`_extremum`)."""
    pts, last = [], seed
    for d in (d0 - delta, d0, d0 + delta):
        q = _fold_at(fam, d, last.v2 if pts else v20, (last.v2 if pts else v20) + 1e-4, last)
        if q is None:
            return None
        pts.append(q)
        last = q
    for _ in range(8):
        w = [p.v2 for p in pts]
        minimum = w[1] < w[0] or w[-2] < w[-1]
        i = int(np.argmin(w) if minimum else np.argmax(w))
        if 0 < i < len(pts) - 1:
            return _extremum(fam, pts)
        edge = pts[i]
        d = edge.d + (delta if i else -delta)
        q = _fold_at(fam, d, edge.v2, edge.v2 + 1e-4, edge)
        if q is None:
            return None
        pts = pts + [q] if i else [q] + pts
    return None
