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
from dataclasses import dataclass, field

import numpy as np

from ..discrete.mesh import MeshSpec, check_resolution, coarsen, make_mesh
from ..errors import CasshellWarning, InputError, SolverError
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..solvers.cascade import DEFAULT_N, check_n
from ..solvers.extrapolation import extrapolate
from .levels import LevelSystem
from .system import ShellSystem

__all__ = ["FoldCurve", "FoldCurvePoint", "Cusp", "fold_curve", "cusp_of", "ShellFamily"]

_SECANT_TOL = 1e-12  # relative change of param2 that ends the secant iteration
_SECANT_ITER = 30


@dataclass
class Probe:
    """One solve at (param2, d): k, k'(d), the energy, and the state to start from."""

    v2: float
    d: float
    k: float
    slope: float
    energy: float
    ctx: object = None
    state: object = None


@dataclass
class FoldCurvePoint:
    """A point of a fold curve: ``d`` (the parametrisation), ``value`` (param, k),
    ``value2`` (param2, w), ``energy``: best estimates, errors in ``error`` (keys
    value, value2, energy), the finest mesh's in ``*_mesh``."""

    d: float
    value: float
    value2: float
    energy: float
    error: dict = field(default_factory=dict)
    value_mesh: float = math.nan
    value2_mesh: float = math.nan

    def to_dict(self, param: str, param2: str) -> dict:
        return {"d": self.d, param: self.value, param2: self.value2, "energy": self.energy,
                "error": {param: self.error.get("value"), param2: self.error.get("value2"),
                          "energy": self.error.get("energy")},
                f"{param}_mesh": self.value_mesh, f"{param2}_mesh": self.value2_mesh}


@dataclass
class Cusp(FoldCurvePoint):
    """The cusp of a fold curve (where its two folds meet): the extremum of param2."""


@dataclass
class FoldCurve:
    """The fold curve of ``scene``/``model`` in (param, param2), its points ordered by d
    and its cusp (None if the curve has no extremum inside its range)."""

    scene: object
    model: object
    param: str
    param2: str
    params: dict
    n: int
    points: list
    cusp: Cusp | None
    seconds: float = 0.0
    levels: int = 1

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in self.points], dtype=float)

    def folds_at(self, v2: float) -> list[tuple[float, float]]:
        """(d, param) of the folds at param2 = v2 on the finest mesh, solved exactly on
        the curve (the secant method in d between the computed points that bracket v2;
        only for a curve computed in this process)."""
        fine, fam = getattr(self, "_fine", None), getattr(self, "_family", None)
        if fine is None:
            raise InputError("exact folds need the fold curve computed in this process")
        out = []
        for a, b in zip(fine[:-1], fine[1:]):
            if (a.v2 - v2) * (b.v2 - v2) > 0 or a.v2 == b.v2:
                continue
            pa, pb = a, b
            for _ in range(_SECANT_ITER):
                if pb.v2 == pa.v2:
                    break
                d = pb.d - (pb.v2 - v2) * (pb.d - pa.d) / (pb.v2 - pa.v2)
                pc = _fold_at(fam, d, pb.v2, pb.v2 + 1e-5, pb)
                if pc is None:
                    break
                pa, pb = pb, pc
                if abs(pb.v2 - v2) <= 1e-13 or abs(pb.d - pa.d) <= 1e-14:
                    break
            if abs(pb.v2 - v2) <= 1e-10:
                out.append((pb.d, pb.k))
        return out

    def summary(self) -> dict:
        return {"format": "casshell.foldcurve", "scene": self.scene.name,
                "model": self.model.name, "param": self.param, "param2": self.param2,
                "params": dict(self.params), "n": self.n, "levels": self.levels,
                "points": [p.to_dict(self.param, self.param2) for p in self.points],
                "cusp": None if self.cusp is None else self.cusp.to_dict(self.param, self.param2),
                "seconds": self.seconds}


class ShellFamily:
    """The scene's continuation systems in ``param`` at values of ``param2``, on the
    mesh ``level`` (0: n intervals, 1: n/2, 2: n/4; nested at each param2)."""

    def __init__(self, scene, model, param: str, param2: str, params: dict, n: int,
                 level: int = 0, mesh: MeshSpec = MeshSpec()):
        self.scene, self.model, self.param, self.param2 = scene, model, param, param2
        self.params, self.n, self.level, self.mesh = dict(params), n, level, mesh
        self.derived = scene.derived([*params, param, param2])
        self._cache: dict[float, LevelSystem] = {}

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

    def probe(self, v2: float, seed: Probe, d: float) -> Probe | None:
        try:
            lv = self.context(v2)
        except InputError:  # param2 out of the scene's range, or a mesh that does not
            return None     # resolve the scene there
        if seed.ctx is lv:
            w0 = seed.state.w.copy()
        else:
            x, lam = seed.state if isinstance(seed.state, tuple) else (
                seed.ctx.system.x_of(seed.state),
                seed.ctx.system.kkt.z.multipliers(seed.state.w[:-1]))
            w0 = LevelSystem(lv.system, fine=seed.ctx.system).restrict(x, lam)
        st = lv.at_d(w0, seed.k, d)
        if st is None:
            return None
        try:
            dk = lv.d_slope(st)
        except (np.linalg.LinAlgError, RuntimeError):
            return None
        lev = lv.level(st)
        return Probe(v2, lev.d, float(st.w[-1]), dk, lev.energy, lv, st)

    def first_folds(self, through: float, stop: float) -> list[Probe]:
        """Probes at the folds of the one-parameter trace at param2 = through."""
        from .trace import trace

        br = trace(self.scene, self.model, self.param, 0.0, stop, n=self.n,
                   params={**self.params, self.param2: through}, levels=1, progress=False)
        if len(br.folds) < 2:
            raise SolverError(f"the branch at {self.param2} = {through:g} has "
                              f"{len(br.folds)} fold(s): start the fold curve where it has two")
        lv = self.context(through)
        out = []
        for f in br.folds[:2]:
            i = int(np.argmin([abs(p.d - f.d) + abs(p.value - f.value) for p in br.points]))
            x, lam = br.states[i]
            st = lv.at_d(np.append(lv.system.kkt.z_from(x, lam), 0.0), br.points[i].value, f.d)
            if st is None:
                raise SolverError(f"could not solve at the fold d = {f.d:.6g}")
            out.append(Probe(through, f.d, float(st.w[-1]), 0.0, math.nan, lv, st))
        return out


def _secant(fam, g_at, seed: Probe, a: float = 0.0, b: float = 1e-4,
            reach: float = 0.2) -> Probe | None:
    """The root of the fold condition k'(d) = 0 along a line of (d, param2) points
    ``g_at(sigma) -> (d, param2)`` by the secant method in sigma (solves from seed)."""
    da, va = g_at(a)
    pa = fam.probe(va, seed, da)
    if pa is None:
        return None
    db, vb = g_at(b)
    pb = fam.probe(vb, pa, db)
    if pb is None:
        return None
    sa, sb = a, b
    for _ in range(_SECANT_ITER):
        if pb.slope == pa.slope:
            return None
        sc = sb - pb.slope * (sb - sa) / (pb.slope - pa.slope)
        if not math.isfinite(sc) or abs(sc) > reach:
            return None
        dc, vc = g_at(sc)
        pc = fam.probe(vc, pb, dc)
        if pc is None:
            return None
        sa, pa, sb, pb = sb, pb, sc, pc
        if abs(sb - sa) <= _SECANT_TOL * (1 + abs(vc)) or pb.slope == 0:
            return pb
    return None


def _fold_at(fam, d: float, v2a: float, v2b: float, seed: Probe) -> Probe | None:
    """The fold at this d: the root in param2 of k'(d; param2), from v2a and v2b."""
    return _secant(fam, lambda sg: (d, v2a + sg), seed, 0.0, v2b - v2a)


def _march(fam, seeds: list[Probe], lo: float, hi: float, step: float,
           max_points: int = 400) -> tuple[list[Probe], tuple[float, float]]:
    """The fold curve on one mesh by pseudo-arclength in the (d, param2) plane: from the
    two seed folds towards each other (through the cusp) and outwards from each until
    param2 leaves [lo, hi]; each step a secant search along the normal of the secant
    direction.  Returns the points by arclength, and the d range between the seeds."""
    a, b = sorted(seeds, key=lambda p: p.d)

    def walk(start: Probe, direction: tuple, target: Probe | None = None) -> list[Probe]:
        pts, ds = [start], step
        t = np.array(direction, dtype=float)
        while len(pts) < max_points:
            last = pts[-1]
            if len(pts) >= 2:
                chord = np.array([last.d - pts[-2].d, last.v2 - pts[-2].v2])
                t = chord / np.hypot(*chord)
            if target is not None:
                gap = np.array([target.d - last.d, target.v2 - last.v2])
                if np.hypot(*gap) < 1.5 * ds:
                    pts.append(target)
                    break
            base = np.array([last.d, last.v2]) + ds * t
            nrm = np.array([-t[1], t[0]])
            new = _secant(fam, lambda sg: tuple(base + sg * nrm), last, 0.0, 1e-4,
                          reach=0.2 if len(pts) < 2 else 2 * ds)
            if new is None:
                ds *= 0.5
                if ds < step * 1e-3:
                    break
                continue
            pts.append(new)
            if target is None and not lo <= new.v2 <= hi:  # the first point past the
                break                                      # range ends the curve
            if target is None and len(pts) >= 3 and \
                    (new.v2 - last.v2) * (pts[1].v2 - pts[0].v2) < 0:
                break  # param2 turns back away from the cusp: another cusp, beyond which
                #        the folds need not be those of the branch from the start
            ds = min(ds * 1.5, step)
        return pts

    a0 = _fold_at(fam, a.d, a.v2, a.v2 + 1e-4, a)
    b0 = _fold_at(fam, b.d, b.v2, b.v2 + 1e-4, b)
    if a0 is None or b0 is None:
        raise SolverError("the folds of the starting branch could not be solved on the "
                          "fold curve's system")
    inner = walk(a0, (1.0, 0.0), target=b0)
    if inner[-1] is not b0:
        raise SolverError("the fold curve between the two folds could not be followed")
    left = walk(a0, (-1.0, 0.0))
    right = walk(b0, (1.0, 0.0))
    return left[::-1][:-1] + inner + right[1:], (a0.d, b0.d)


def _extremum(fam, pts: list[Probe], tol: float = 1e-6,
              between: tuple[float, float] | None = None) -> Probe | None:
    """The extremum of param2 over d (the cusp) near the extreme computed point between
    the two folds it joins (``between``: their d): parabola vertices, each solved
    again, until d moves by less than tol (param2 is quadratic in d there: a d off by
    1e-6 moves it by about 1e-12, and d itself is determined to about the square root of
    param2's accuracy)."""
    if between is not None:
        pts = sorted((p for p in pts if between[0] - 1e-12 <= p.d <= between[1] + 1e-12),
                     key=lambda p: p.d)
    if len(pts) < 3:
        return None
    w = np.array([p.v2 for p in pts])
    interior = w[1:-1]
    i = 1 + int(np.argmin(interior)) if np.min(interior) < min(w[0], w[-1]) else None
    if i is None:
        i = 1 + int(np.argmax(interior)) if np.max(interior) > max(w[0], w[-1]) else None
    if i is None:
        return None
    trio = [pts[i - 1], pts[i], pts[i + 1]]
    for _ in range(12):
        d = np.array([p.d for p in trio])
        v = np.array([p.v2 for p in trio])
        c2, c1, _ = np.polyfit(d - d[1], v, 2)
        if c2 == 0:
            return None
        dv = d[1] - c1 / (2 * c2)
        if not min(d) - (max(d) - min(d)) <= dv <= max(d) + (max(d) - min(d)):
            return None
        mid = trio[1]
        new = _fold_at(fam, dv, mid.v2, mid.v2 + 1e-5, mid)
        if new is None:
            return None
        moved = abs(dv - mid.d)
        trio = sorted(trio + [new], key=lambda p: p.d)
        j = int(np.argmin([abs(p.d - dv) for p in trio]))
        j = min(max(j, 1), len(trio) - 2)
        trio = trio[j - 1: j + 2]
        if moved < tol:
            return new
    warnings.warn(f"fold curve: the cusp's d did not settle to {tol:g} in 12 vertex steps "
                  f"(last at d = {trio[1].d:.8g})", CasshellWarning, stacklevel=3)
    return trio[1]


def _point(levels: list[Probe], cls=FoldCurvePoint) -> FoldCurvePoint:
    fine = levels[0]
    k, ek, method = extrapolate([p.k for p in levels])
    w, ew, _ = extrapolate([p.v2 for p in levels])
    e, ee, _ = extrapolate([p.energy for p in levels])
    d, ed, _ = extrapolate([p.d for p in levels])  # the same d, except at the cusp
    return cls(d=d, value=k, value2=w, energy=e,
               error={"value": ek, "value2": ew, "energy": ee, "d": ed, "method": method},
               value_mesh=fine.k, value2_mesh=fine.v2)


def fold_curve(scene="volvox", model="classical", param: str = "k", param2: str = "w", *,
               through: float = 0.8, lo: float | None = None, hi: float = 0.9,
               step: float = 0.05, n: int = DEFAULT_N, levels: int = 3,
               params: dict | None = None, stop: float = 12.0) -> FoldCurve:
    """The fold curve of the branches in ``param`` over ``param2`` (module docstring),
    started at the folds of the branch at ``param2 = through``, computed while param2
    stays in [lo, hi] (lo default 0), every ``step`` in d (finer where needed), on
    ``levels`` nested meshes (3: extrapolated with error bars), with its cusp.  Each side
    ends with its first point past [lo, hi] (so that the range's ends are bracketed), or
    where param2 turns back towards the cusp (a second cusp)."""
    t0 = time.perf_counter()
    n = check_n(n)
    sc, md = get_scene(scene), get_model(model)
    for name in (param, param2):
        if name not in sc.names:
            raise InputError(f"scene {sc.name!r} has no parameter {name!r}")
    if param == param2:
        raise InputError("the two parameters of a fold curve must differ")
    params = dict(params or {})
    for name in (param, param2):
        if name in params:
            raise InputError(f"parameter {name!r} is varied by the fold curve; do not set it")
    if levels not in (1, 2, 3):
        raise InputError("levels must be 1, 2 or 3")
    lo = 0.0 if lo is None else float(lo)
    through, hi, step = float(through), float(hi), float(step)
    if not all(math.isfinite(v) for v in (lo, hi, through)) or not lo < through <= hi:
        raise InputError(f"need finite lo < through <= hi, not lo={lo:g}, through="
                         f"{through:g}, hi={hi:g}")
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"step must be > 0, not {step!r}")
    p0 = sc.resolve(params, **{param2: through, param: 0.0})
    nodes = make_mesh(sc, p0, n)
    for j in range(1, levels):  # the coarse meshes must exist and resolve the scene
        if (len(nodes) - 1) % 2 or (len(nodes) - 1) // 2 < 16:
            raise InputError(f"{levels} nested meshes need n divisible by {2**(levels - 1)} "
                             f"with n/{2**(levels - 1)} >= 16 (n = {n}); or fewer levels")
        nodes = coarsen(nodes)
        try:
            check_resolution(sc, p0, nodes)
        except InputError as exc:
            raise InputError(f"level {j + 1} of {levels} (n/{2**j}) does not resolve the "
                             f"scene: {exc}; use a larger n or fewer levels") from None
    fams = [ShellFamily(sc, md, param, param2, params, n, j) for j in range(levels)]
    seeds = fams[0].first_folds(float(through), stop)
    fine, between = _march(fams[0], seeds, lo, float(hi), float(step))
    cusp_fine = _extremum(fams[0], fine, between=between)
    per_point = [[p] for p in fine]
    cusps = [cusp_fine] if cusp_fine is not None else []
    for j, fam in enumerate(fams[1:], start=1):  # coarser meshes at the same d, each
        for chain in per_point:                 # from the finer mesh's point
            if len(chain) == j:
                prev = chain[-1]
                q = _fold_at(fam, prev.d, prev.v2, prev.v2 + 1e-4, prev)
                if q is not None:
                    chain.append(q)
        if len(cusps) == j:
            pts_c = [c[j] for c in per_point if len(c) > j]
            cc = _extremum(fam, pts_c, between=between) if len(pts_c) >= 3 else None
            if cc is not None:
                cusps.append(cc)
    points = [_point(chain) for chain in per_point]
    cusp = _point(cusps, Cusp) if cusps else None
    short = sum(len(chain) < levels for chain in per_point)
    if short or (cusp is not None and len(cusps) < levels):
        warnings.warn(f"fold curve: {short} of {len(points)} points"
                      f"{' and the cusp' if cusp is not None and len(cusps) < levels else ''}"
                      f" solved on fewer than {levels} meshes (their error bars come from "
                      f"fewer levels)", CasshellWarning, stacklevel=2)
    out = FoldCurve(sc, md, param, param2, params, n, points, cusp,
                    time.perf_counter() - t0, levels)
    out._fine, out._family = fine, fams[0]
    return out


def cusp_of(scene="volvox", model="classical", param: str = "k", param2: str = "w", *,
            through: float = 0.8, n: int = DEFAULT_N, levels: int = 3,
            params: dict | None = None, step: float = 0.05) -> Cusp:
    """The cusp of the fold curve alone (its march stops once past the cusp)."""
    fc = fold_curve(scene, model, param, param2, through=through, hi=through, n=n,
                    levels=levels, params=params, step=step)
    if fc.cusp is None:
        raise SolverError("the fold curve has no cusp in its range")
    return fc.cusp
