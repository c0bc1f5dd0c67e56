"""Fold curves in two parameters, and their cusps.

A fold of the branch in ``param`` (k) at a fixed second parameter ``param2`` (w) is
where the branch, parametrised by d, has k'(d) = 0.  In the (d, param2) plane the folds
of all values of param2 lie on one smooth curve param2_f(d): the two folds of an S-curve
are its two sides, and the cusp where they are born is its extremum (the critical
width w* is the minimum of w_f(d)).  So the fold curve is computed at a sequence of d:

* at each d, param2 is the root of g(param2) = k'(d; param2) by the secant method; one
  evaluation of g is a Newton solve of the equilibrium at fixed d with k free (from the
  nearest point already found, interpolated to this param2's mesh) and one bordered
  solve [J, F_k; grad d, 0] tau = e for the exact k'(d) = tau_k (the minimally augmented
  fold condition, with param2 found by secant rather than by its derivative);
* the march in d starts at the two folds of a one-parameter trace at ``through``
  (param2 = 0.8 by default), crosses the cusp between them and goes outwards on both
  sides until param2 leaves ``[lo, hi]``;
* the cusp is the extremum of param2_f(d): parabola vertices through the three
  extreme points, each vertex solved again, until d moves by less than 1e-6.

Every point and the cusp are computed on the nested meshes n, n/2, n/4 at the same d
(the coarse meshes every other node of the finer, at each level's own param2) and
extrapolated like solve()'s values (``extrapolate``), with error bars.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..discrete.mesh import MeshSpec, check_resolution, coarsen, make_mesh
from ..errors import CasshellWarning, InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..results import ErrorEstimate, versions
from ..solvers.cascade import DEFAULT_N, check_n
from ..solvers.extrapolation import extrapolate
from .curves import _SECANT_ITER, Cusp, CuspCurve, FoldCurve, FoldCurvePoint
from .events import after_folds
from .levels import LevelSystem
from .system import ShellSystem
from .trace import trace

__all__ = ["FoldCurve", "FoldCurvePoint", "Cusp", "CuspCurve", "fold_curve", "cusp_of",
           "cusp_curve", "ShellFamily"]

_SECANT_TOL = 1e-11  # estimated relative error of param2 that ends the secant iteration
_COARSE_TOL = 1e-9  # the same on the coarse meshes: their values enter the extrapolation
#                      only through differences of 1e-7 and more (the error bars)


@dataclass
class Probe:
    """One solve at (param2, c) for the branch coordinate c = ``coord`` (d or r): k,
    k'(c), the energy, d and r, d(other coordinate)/dc along the branch (``cross``), and
    the state to start from."""

    v2: float
    d: float
    k: float
    slope: float
    energy: float
    ctx: object = None
    state: object = None
    rate: float = math.nan  # d slope / d sigma of the secant search that found it
    rate_v2: float = math.nan  # d slope / d param2 at fixed c, estimated from rate
    coord: str = "d"
    r: float = math.nan
    cross: float = 0.0

    def at(self, coord: str) -> float:
        """The value of a branch coordinate."""
        return self.d if coord == "d" else self.r


def start_on(lv: LevelSystem, ctx: LevelSystem, st) -> np.ndarray:
    """w on lv from a state st of ctx: the same w, or interpolated to lv's mesh."""
    if ctx is lv:
        return st.w.copy()
    s = ctx.system
    return LevelSystem(lv.system, fine=s).restrict(s.x_of(st), s.kkt.z.multipliers(st.w[:-1]))


class ShellFamily:
    """The scene's continuation systems in ``param`` at values of ``param2``, on the
    mesh ``level`` (0: n intervals, 1: n/2, 2: n/4; nested at each param2)."""

    def __init__(self, scene, model, param: str, param2: str, params: dict, n: int,
                 level: int = 0, mesh: MeshSpec = MeshSpec()):
        self.scene, self.model, self.param, self.param2 = scene, model, param, param2
        self.params, self.n, self.level, self.mesh = dict(params), n, level, mesh
        self.derived = scene.derived([*params, param, param2])
        self._cache: dict[float, LevelSystem] = {}
        self.probes = 0  # solves made, for the cost report

    def context(self, v2: float) -> LevelSystem:
        if v2 not in self._cache:
            p = self.scene.resolve(self.params, **{self.param2: v2, self.param: 0.0})
            nodes = make_mesh(self.scene, p, self.n, self.mesh)
            for _ in range(self.level):  # nested: every other node of the finer mesh
                nodes = coarsen(nodes)
            check_resolution(self.scene, p, nodes)
            system = ShellSystem(self.scene, self.model, self.param, p, len(nodes) - 1,
                                 nodes=nodes, derived=self.derived)
            if len(self._cache) > 8:
                self._cache.pop(next(iter(self._cache)))
            self._cache[v2] = LevelSystem(system)
        return self._cache[v2]

    def probe(self, v2: float, seed: Probe, c: float, coord: str = "d",
              start: np.ndarray | None = None) -> Probe | None:
        """The solve at (param2 = v2, coord = c) from the state of ``seed``, or from
        ``start`` (w on this family's mesh, e.g. extrapolated from two probes)."""
        self.probes += 1
        try:
            lv = self.context(v2)
        except InputError:  # param2 out of the scene's range, or a mesh that does not
            return None     # resolve the scene there
        if start is None:
            st = lv.at_coordinate(start_on(lv, seed.ctx, seed.state), seed.k, coord, c)
        else:
            st = lv.at_coordinate(start, float(start[-1]), coord, c)
        if st is None:
            return None
        try:
            tau = lv.tangent_in(st, coord)
        except (np.linalg.LinAlgError, RuntimeError):
            return None
        lev = lv.level(st)
        s = lv.system
        x = s.x_of(st)
        r, _ = lv.coordinate("r", x)
        _, grad = lv.coordinate("r" if coord == "d" else "d", x)
        cross = float(grad[s.kkt.free_idx] @ tau[:s.nf])
        return Probe(v2, lev.d, float(st.w[-1]), float(tau[-1]), lev.energy, lv, st,
                     coord=coord, r=r, cross=cross)

    def first_folds(self, through: float, stop: float) -> list[Probe]:
        """Probes at the first two folds of the one-parameter trace at param2 = through."""
        out = self.folds_of(through, stop, count=2)
        if len(out) < 2:
            raise SolverError(f"the branch at {self.param2} = {through:g} has "
                              f"{len(out)} fold(s): start the fold curve where it has two")
        return out[:2]

    def folds_of(self, through: float, stop: float, count: int | None = None) -> list[Probe]:
        """Probes at the folds of the one-parameter trace at param2 = through (from 0 to
        ``stop`` in param, or to its ``count``-th fold), on this family's mesh."""
        br = trace(self.scene, self.model, self.param, 0.0, stop, n=self.n,
                   params={**self.params, self.param2: through}, levels=1, progress=False,
                   contact=False, stop_when=[after_folds(count)] if count else ())
        lv = self.context(through)
        out = []
        for f in br.folds:
            i = int(np.argmin([abs(p.d - f.d) + abs(p.value - f.value) for p in br.points]))
            x, lam = br.states[i]
            st = lv.at_d(np.append(lv.system.kkt.z_from(x, lam), 0.0), br.points[i].value, f.d)
            if st is None:
                raise SolverError(f"could not solve at the fold d = {f.d:.6g}")
            out.append(Probe(through, f.d, float(st.w[-1]), 0.0, math.nan, lv, st))
        return out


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


_SWITCH = 1.0  # |d(other coordinate)/d(coordinate)| along the branch that switches
_SINGULAR, _GROWTH = 1e3, 1.8  # |d slope/d sigma| above _SINGULAR, grown by _GROWTH
#                                at each of four points in a row, ends a side


def _walk(fam, start: Probe, direction: tuple, lo: float, hi: float, step: float,
          target: Probe | None = None, max_points: int = 400) -> tuple[list[Probe], str]:
    """One side of a fold curve by pseudo-arclength in the (c, param2) plane from
    ``start`` (to ``target`` if given), c the branch coordinate: d, or the mean radius r
    where d is nearly stationary along the branch (|dr/dd| > 1 switches to r,
    |dd/dr| > 1 back); each step a secant search along the normal of the secant
    direction.  Returns the points and why the side ended: ``"range"`` (a last point
    at param2 = lo or hi, found by a search in c at that value), ``"turn"`` (param2 turns back towards where it came from: another
    cusp, beyond which the folds need not be those of the starting branch),
    ``"singular"`` (the solves at fixed (c, param2) become singular: the rate of change
    of k'(c) along the search grows geometrically, by 1.8 or more per point at four
    points in a row, beyond 1e3, as where the fold curve meets a branch point of the
    one-parameter branches and turns back in param2 at nearly fixed c while k still
    moves), ``"target"``, or ``"failed"`` (the step fell below 1e-3 of
    ``step``)."""
    pts, ds = [start], step
    coord = start.coord
    t = np.array(direction, dtype=float)
    rate0 = math.nan
    if math.isfinite(start.rate):  # the curve's tangent at the start, normal to the
        eps = 1e-4                 # gradient of k'(c): its w part is the start's rate
        side = fam.probe(start.v2, start, start.at(coord) + eps, coord)  # (a fold search
        if side is not None:                                             # in param2)
            grad = np.array([(side.slope - start.slope) / eps, start.rate])
            if np.all(np.isfinite(grad)) and np.any(grad):
                tan = np.array([grad[1], -grad[0]]) / np.hypot(*grad)
                t = tan if tan @ t >= 0 else -tan
                rate0 = float(np.hypot(*grad))  # along the first search's direction
    while len(pts) < max_points:
        last = pts[-1]
        if abs(last.cross) > _SWITCH and len(pts) >= 2:  # the other coordinate moves
            coord = "r" if coord == "d" else "d"          # faster: switch to it
            redo = _fold_at(fam, last.at(coord), last.v2, last.v2 + 1e-6, last, coord=coord)
            if redo is None:
                return pts, "failed"
            pts[-1] = last = redo
        if len(pts) >= 2:
            chord = np.array([last.at(coord) - pts[-2].at(coord), last.v2 - pts[-2].v2])
            t = chord / np.hypot(*chord)
        if target is not None and coord == "d":
            gap = np.array([target.d - last.d, target.v2 - last.v2])
            if np.hypot(*gap) < 1.5 * ds:
                pts.append(target)
                return pts, "target"
        base = np.array([last.at(coord), last.v2]) + ds * t
        nrm = np.array([-t[1], t[0]])
        new = _secant(fam, lambda sg: tuple(base + sg * nrm), last, 0.0, 1e-4,
                      reach=0.2 if len(pts) < 2 else 2 * ds,
                      rate=(rate0 if len(pts) == 1 else last.rate) if last.coord == coord
                      else math.nan, coord=coord)
        if new is None:
            ds *= 0.5
            if ds < step * 1e-3:
                return pts, "failed"
            continue
        if target is None and not lo <= new.v2 <= hi:  # the end at param2 = lo or hi:
            bound = hi if new.v2 > hi else lo               # a search in c at fixed param2
            u = (bound - last.v2) / (new.v2 - last.v2)
            c0 = last.at(coord) + u * (new.at(coord) - last.at(coord))
            if abs(last.v2 - bound) > 1e-9 * (1 + abs(bound)):  # (not already there)
                end = _secant(fam, lambda sg: (c0 + sg, bound), new if u > 0.5 else last,
                              0.0, 1e-4, reach=ds, coord=coord)
                pts.append(end if end is not None else new)
            return pts, "range"
        pts.append(new)
        if target is None and len(pts) >= 3 and (new.v2 - last.v2) * (pts[1].v2 - pts[0].v2) < 0:
            return pts, "turn"
        rates = [abs(p.rate) for p in pts[-5:]]
        if len(rates) == 5 and rates[-1] > _SINGULAR and \
                all(b >= _GROWTH * a for a, b in zip(rates[:-1], rates[1:])):
            return pts, "singular"
        ds = min(ds * 1.5, step)
    return pts, "failed"


def _end(p: Probe, reason: str) -> dict:
    return {"reason": reason, "d": p.d, "value": p.k, "value2": p.v2}


def _march(fam, seeds: list[Probe], lo: float, hi: float, step: float,
           max_points: int = 400) -> tuple[list[Probe], tuple[float, float], list[dict]]:
    """The fold curve through the cusp on one mesh: from the two seed folds towards each
    other (through the cusp) and outwards from each (:func:`_walk`).  Returns the
    points by arclength, the d range between the seeds, and how its two ends ended."""
    a, b = sorted(seeds, key=lambda p: p.d)
    a0 = _fold_at(fam, a.d, a.v2, a.v2 + 1e-4, a)
    b0 = _fold_at(fam, b.d, b.v2, b.v2 + 1e-4, b)
    if a0 is None or b0 is None:
        raise SolverError("the folds of the starting branch could not be solved on the "
                          "fold curve's system")
    inner, _ = _walk(fam, a0, (1.0, 0.0), lo, hi, step, target=b0, max_points=max_points)
    if inner[-1] is not b0:
        raise SolverError("the fold curve between the two folds could not be followed")
    left, why_l = _walk(fam, a0, (-1.0, 0.0), lo, hi, step, max_points=max_points)
    right, why_r = _walk(fam, b0, (1.0, 0.0), lo, hi, step, max_points=max_points)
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


def _point(levels: list[Probe], cls=FoldCurvePoint) -> FoldCurvePoint:
    fine = levels[0]
    k, ek, method = extrapolate([p.k for p in levels])
    w, ew, _ = extrapolate([p.v2 for p in levels])
    e, ee, _ = extrapolate([p.energy for p in levels])
    d, ed, _ = extrapolate([p.d for p in levels])  # the same d, except at the cusp
    return cls(d=d, value=k, value2=w, energy=e,
               error=ErrorEstimate.bars(method, value=ek, value2=ew, energy=ee, d=ed),
               value_mesh=fine.k, value2_mesh=fine.v2)


def checked_curve_input(what, scene, model, param, param2, n, levels, params, lo, through,
                        hi, step):
    """The validated input of a curve in two parameters (fold or Maxwell curve):
    (n, scene, model, params, lo, through, hi, step), or InputError naming the problem."""
    n = check_n(n)
    sc, md = get_scene(scene), get_model(model)
    for name in (param, param2):
        if name not in sc.names:
            raise InputError(f"scene {sc.name!r} has no parameter {name!r}")
    if param == param2:
        raise InputError(f"the two parameters of a {what} must differ")
    params = dict(params or {})
    for name in (param, param2):
        if name in params:
            raise InputError(f"parameter {name!r} is varied by the {what}; do not set it")
    if levels not in (1, 2, 3):
        raise InputError("levels must be 1, 2 or 3")
    lo = 0.0 if lo is None else float(lo)
    through, hi, step = float(through), float(hi), float(step)
    if not all(math.isfinite(v) for v in (lo, hi, through)) or not lo < through <= hi:
        raise InputError(f"need finite lo < through <= hi, not lo={lo:g}, through="
                         f"{through:g}, hi={hi:g}")
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"step must be > 0, not {step!r}")
    return n, sc, md, params, lo, through, hi, step


def fold_curve(scene="volvox", model=DEFAULT_MODEL, param: str = "k", param2: str = "w", *,
               n: int = DEFAULT_N, params: dict | None = None, options=None,
               through: float = 0.8, lo: float | None = None, hi: float = 0.9,
               step: float = 0.1, levels: int = 3, stop: float = 12.0,
               others: bool = True) -> FoldCurve:
    """The fold curves of the branches in ``param`` over ``param2`` (module docstring),
    computed while param2 stays in [lo, hi] (lo default 0), every ``step`` in the branch
    coordinate (finer where needed), on ``levels`` nested meshes (3: extrapolated with
    error bars).  Piece 0 starts at the first two folds of the branch at
    ``param2 = through`` and runs through the cusp between them; with ``others``, every
    fold of the branch at ``param2 = hi`` not on piece 0 starts a further piece (a fold
    curve that reaches the branch from a part of the solution set not connected to it
    at ``through``).  Each side ends at param2 = lo or hi (a last fold found at that
    value), where param2 turns back (a second cusp), where the
    solves become singular (a branch point), or where it cannot be followed: ``ends``
    says which.  ``model`` defaults to ``"large-bending"`` (as every analysis);
    ``params``: the other scene parameters; ``options``: the keywords from ``through``
    on as one mapping.  Contact-free."""
    through, lo, hi, step, levels, stop, others = merged_options("fold_curve", options, dict(
        through=through, lo=lo, hi=hi, step=step, levels=levels, stop=stop, others=others),
        dict(through=0.8, lo=None, hi=0.9, step=0.1, levels=3, stop=12.0, others=True)).values()
    t0 = time.perf_counter()
    n, sc, md, params, lo, through, hi, step = checked_curve_input(
        "fold curve", scene, model, param, param2, n, levels, params, lo, through, hi, step)
    p0 = sc.resolve(params, **{param2: through, param: 0.0})
    nodes = make_mesh(sc, p0, n)
    coarse = []
    for j in range(1, levels):  # the coarse meshes must exist and resolve the scene
        if (len(nodes) - 1) % 2 or (len(nodes) - 1) // 2 < 16:
            raise InputError(f"{levels} nested meshes need n divisible by {2**(levels - 1)} "
                             f"with n/{2**(levels - 1)} >= 16 (n = {n}); or fewer levels")
        nodes = coarsen(nodes)
        coarse.append((j, nodes))
    for j, nodes_j in reversed(coarse):  # the coarsest first: its advice is the binding one
        try:  # (the advice names the n to ask for: factor 2**j)
            check_resolution(sc, p0, nodes_j, factor=2**j,
                             remesh=lambda m, f=2**j: make_mesh(sc, p0, m)[::f])
        except InputError as exc:
            raise InputError(f"level {j + 1} of {levels} (n/{2**j}) does not resolve the "
                             f"scene: {exc}; or fewer levels") from None
    fams = [ShellFamily(sc, md, param, param2, params, n, j) for j in range(levels)]
    seeds = fams[0].first_folds(float(through), stop)
    main, between, main_ends = _march(fams[0], seeds, lo, float(hi), float(step))
    pieces, ends = [main], [dict(e, piece=0) for e in main_ends]
    if others and hi > through:
        for f in fams[0].folds_of(hi, stop):
            if any(_on_piece(piece, f) for piece in pieces):
                continue
            pts, why = _piece(fams[0], f, lo, float(hi), float(step))
            ends += [dict(e, piece=len(pieces)) for e in why]
            pieces.append(pts)
    cusp_fine = _extremum(fams[0], main, between=between)
    if cusp_fine is not None:  # a point of the curve too: brackets on either side of it
        for i, (a, b) in enumerate(zip(main[:-1], main[1:])):
            if a.coord == b.coord == "d" and min(a.d, b.d) < cusp_fine.d < max(a.d, b.d):
                main.insert(i + 1, cusp_fine)
                break
    per_point = [[p] for p in main]
    where = [0] * len(main) + [i for i, pc in enumerate(pieces[1:], 1) for _ in pc]
    per_point += [[p] for pc in pieces[1:] for p in pc]
    cusps = [cusp_fine] if cusp_fine is not None else []
    for j, fam in enumerate(fams[1:], start=1):  # coarser meshes at the same c, each
        shifts, rate = [], math.nan             # from the finer mesh's point, param2
        for i, chain in enumerate(per_point):   # moved by the mesh shift extrapolated
            if i and where[i] != where[i - 1]:  # from the last two points
                shifts, rate = [], math.nan
            if len(chain) == j:
                prev = chain[-1]
                c = prev.at(prev.coord)
                shift = 2 * shifts[-1] - shifts[-2] if len(shifts) >= 2 else \
                    (shifts[-1] if shifts else 0.0)
                if math.isfinite(prev.rate_v2):  # the finer mesh's, at the same point
                    rate = prev.rate_v2
                q = _fold_at(fam, c, prev.v2 + shift, prev.v2 + shift + 1e-6, prev, rate,
                             prev.coord, tol=_COARSE_TOL)
                if q is None and shift:
                    q = _fold_at(fam, c, prev.v2, prev.v2 + 1e-4, prev, coord=prev.coord,
                                 tol=_COARSE_TOL)
                if q is not None:
                    chain.append(q)
                    shifts.append(q.v2 - prev.v2)
                    rate = q.rate
            else:
                shifts, rate = [], math.nan
        if len(cusps) == j:
            pts_c = [c[j] for c, i in zip(per_point, where) if len(c) > j and i == 0]
            cc = _extremum(fam, pts_c, between=between) if len(pts_c) >= 3 else None
            if cc is not None:
                cusps.append(cc)
    points = [_point(chain) for chain in per_point]
    for p, i in zip(points, where):
        p.piece = i
    cusp = _point(cusps, Cusp) if cusps else None
    short = sum(len(chain) < levels for chain in per_point)
    if short or (cusp is not None and len(cusps) < levels):
        warnings.warn(f"fold curve: {short} of {len(points)} points"
                      f"{' and the cusp' if cusp is not None and len(cusps) < levels else ''}"
                      f" solved on fewer than {levels} meshes (their error bars come from "
                      f"fewer levels)", CasshellWarning, stacklevel=2)
    out = FoldCurve(sc, md, param, param2, params, n, points, cusp,
                    time.perf_counter() - t0, levels, ends, versions(),
                    {"through": through, "lo": lo, "hi": hi, "step": step, "stop": float(stop),
                     "others": bool(others)})
    out._fine, out._family, out._cusps, out._fold_at = pieces, fams[0], cusps, _fold_at
    return out


def _on_piece(piece: list[Probe], f: Probe, tol: float = 0.02) -> bool:
    """Whether the fold f (at param2 = f.v2) lies on a computed piece: between two of its
    consecutive points that bracket f.v2, within tol in d and in param."""
    for a, b in zip(piece[:-1], piece[1:]):
        if (a.v2 - f.v2) * (b.v2 - f.v2) > 0 or a.v2 == b.v2:
            continue
        s = (f.v2 - a.v2) / (b.v2 - a.v2)
        if abs(a.d + s * (b.d - a.d) - f.d) < tol and abs(a.k + s * (b.k - a.k) - f.k) < 10 * tol:
            return True
    return False


def cusp_of(scene="volvox", model="classical", param: str = "k", param2: str = "w", *,
            through: float = 0.8, n: int = DEFAULT_N, levels: int = 3,
            params: dict | None = None, step: float = 0.1) -> Cusp:
    """The cusp of the fold curve alone (its march stops once past the cusp)."""
    fc = fold_curve(scene, model, param, param2, through=through, hi=through, n=n,
                    levels=levels, params=params, step=step, others=False)
    if fc.cusp is None:
        raise SolverError("the fold curve has no cusp in its range")
    return fc.cusp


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


def cusp_curve(scene="volvox", model=DEFAULT_MODEL, param: str = "k", param2: str = "w",
               param3: str = "t", values=(0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25),
               *, n: int = DEFAULT_N, params: dict | None = None, options=None,
               through: float = 0.8, levels: int = 3, delta: float = 0.03) -> CuspCurve:
    """The cusp (the critical param2, w*) as ``param3`` (t) takes ``values``: located by
    :func:`cusp_of` at the scene's param3 (or ``params[param3]``), then continued to
    each value in turn, up and down, on each of ``levels`` nested meshes from the last
    cusp there (folds near the cusp's d predicted from the last two, their parabola
    vertex), and extrapolated.  A step that fails is halved (down to 1/16); where it
    still fails that side ends.  ``model`` defaults to ``"large-bending"`` (as every
    analysis); ``options``: the keywords from ``through`` on as one mapping."""
    through, levels, delta = merged_options("cusp_curve", options, dict(
        through=through, levels=levels, delta=delta),
        dict(through=0.8, levels=3, delta=0.03)).values()
    t0 = time.perf_counter()
    sc, md = get_scene(scene), get_model(model)
    if param3 not in sc.names or param3 in (param, param2):
        raise InputError(f"param3 must be another parameter of scene {sc.name!r}, not {param3!r}")
    params = dict(params or {})
    start = float(params.pop(param3, sc.resolve({}, **{param: 0.0})[param3]))
    values = sorted({float(v) for v in values})
    if not values or not all(math.isfinite(v) for v in values):
        raise InputError("cusp_curve needs finite values of param3")
    for v in values:  # each value is a valid scene (range checks) before any work
        sc.resolve({**params, param3: v}, **{param: 0.0, param2: through})
    fc = fold_curve(sc, md, param, param2, through=through, hi=through, n=n, levels=levels,
                    params={**params, param3: start}, others=False)
    if fc.cusp is None or len(fc._cusps) < levels:
        raise SolverError(f"no cusp at {param3} = {start:g} to start from")
    found = {start: (fc.cusp, fc._cusps)}
    ends = []
    for side in ([v for v in values if v > start], [v for v in reversed(values) if v < start]):
        hist = [(start, fc._cusps)]
        why = "range"
        for target in side:
            v_prev = hist[-1][0]
            sub, ok = 1, False
            while sub <= 16 and not ok:
                steps = [v_prev + (target - v_prev) * (i + 1) / sub for i in range(sub)]
                trial = list(hist)
                for v3 in steps:
                    nxt = _cusp_step(sc, md, param, param2, param3, params, n, levels, v3,
                                     trial, delta)
                    if nxt is None:
                        break
                    trial.append((v3, nxt))
                else:
                    ok = True
                sub *= 2
            if not ok:
                why = _why_cusp_ends(sc, md, param, param2, param3, params, hist, target)
                break
            hist = trial[-2:]
            found[target] = (_point(hist[-1][1], Cusp), hist[-1][1])
        ends.append({"side": "up" if side and side[0] > start else "down", "reason": why})
    vals = values if start in values else sorted(values + [start])
    out = CuspCurve(sc, md, param, param2, param3, params, n, vals,
                    [found[v][0] if v in found else None for v in vals], levels,
                    time.perf_counter() - t0, ends, versions(),
                    {"through": float(through), "delta": float(delta)})
    return out


def _why_cusp_ends(sc, md, param, param2, param3, params, hist, target) -> str:
    """Why the cusp could not be continued to param3 = ``target``: it reaches the
    model's constriction limit (|eta| = eta_limit at a param below the cusp's, predicted
    linearly from the last two cusps), or no cusp was found there by the solver."""
    (va, ca), prev = hist[-1], (hist[-2] if len(hist) >= 2 else None)
    k_pred = ca[0].k
    if prev is not None and prev[0] != va:
        k_pred += (ca[0].k - prev[1][0].k) * (target - va) / (va - prev[0])
    if md.eta_limit is not None:
        p = sc.resolve({**params, param3: target, param2: ca[0].v2}, **{param: 0.0})
        k_c = sc.parameter_at_eta(param, p, 0.0, max(4.0 * abs(k_pred), 1.0), md.eta_limit)
        if k_c is not None and k_c <= 1.02 * k_pred:
            return (f"the cusp reaches the constriction limit before {param3} = {target:g}: "
                    f"there |eta| = {md.eta_limit:g} at {param} = {k_c:.4f}, below the cusp's "
                    f"{param} = {k_pred:.4f} extrapolated from the last cusps (the "
                    f"{md.name} energy is defined only for |eta| < {md.eta_limit:g})")
    return (f"no cusp found at {param3} = {target:g} (the step from {param3} = {va:g} "
            f"halved 4 times; the folds near the predicted cusp did not converge)")


def _cusp_step(sc, md, param, param2, param3, params, n, levels, v3, hist, delta):
    """The cusps on each mesh at param3 = v3, from the last (two) of ``hist``."""
    (va, ca), prev = hist[-1], (hist[-2] if len(hist) >= 2 else None)
    out = []
    for j in range(levels):
        fam = ShellFamily(sc, md, param, param2, {**params, param3: v3}, n, j)
        seed = ca[j]
        d0, w0 = seed.d, seed.v2
        if prev is not None and prev[0] != va:  # linear prediction in param3
            f = (v3 - va) / (va - prev[0])
            d0 += f * (seed.d - prev[1][j].d)
            w0 += f * (seed.v2 - prev[1][j].v2)
        c = _cusp_near(fam, seed, d0, w0, delta)
        if c is None:
            return None
        out.append(c)
    return out
