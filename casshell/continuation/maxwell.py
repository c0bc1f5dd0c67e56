"""Maxwell curves: where two coexisting stable equilibria have equal energy, in two
parameters.

At a fixed second parameter ``param2`` (w) the Maxwell point of a bistable branch in
``param`` (k) is the value where the lowest-energy equilibrium switches between the two
stable segments that coexist between the folds.  As param2 varies these points form
the Maxwell curve: it lies between the two fold curves and ends at their cusp, where
the two stable equilibria and the unstable one between them merge.

The curve is the zero set of Delta E(k, param2) = E_a - E_b, the energy difference of
the two equilibria, each a Newton solve at fixed (k, param2) (from the nearest pair
already solved, interpolated to this param2's mesh): a continuation system of one
unknown, z = k, mu = param2 (:class:`MaxwellSystem`, its derivatives differences of
such solves), followed by :class:`~casshell.continuation.core.Continuer`
(pseudo-arclength in (k / 20, param2), its step control).  It starts at the Maxwell
point of the one-parameter trace at ``through`` (solved again by the secant method
in k) and goes both ways: up to ``hi``, and down towards the cusp; it ends where the
two states come within ``merge`` in d of each other, or where one of them stops being
a stable equilibrium of its segment (checked by the smallest eigenvalue of the reduced
Hessian), that end located by bisection in param2.  Every point is solved on the nested
meshes n, n/2, n/4 at the same param2 (the secant method in k) and extrapolated, with
error bars.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from ..discrete.kkt import KKTPoint
from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..progress import Progress
from ..results import ErrorEstimate, versions
from ..solvers.cascade import DEFAULT_N
from ..solvers.extrapolation import extrapolate
from .analysis import maxwell_points
from .core import Continuer, SmallSystem, State
from .curves import MaxwellCurve, MaxwellCurvePoint
from .family import ShellFamily, checked_curve_input, start_on
from .foldwalk import _Dense, curve_acceptance
from .levels import LevelSystem
from .trace import trace

__all__ = ["MaxwellCurve", "MaxwellCurvePoint", "maxwell_curve"]

_K_TOL = 1e-12  # estimated relative error of k that ends the secant iteration
_K_ITER = 30


@dataclass
class _Pair:
    """The two equal-energy equilibria at (param2 = v2, param = k) on one mesh."""

    v2: float
    k: float
    energy: float
    d: tuple
    states: tuple
    ctx: LevelSystem
    gap: float = math.nan  # E_a - E_b
    dk: list | None = None  # d state / dk of each, where estimated
    dw: list | None = None  # d state / d param2 of each, where estimated
    rate: float = math.nan  # |grad (E_a - E_b)| in (k, param2), where estimated
    rate_k: float = math.nan  # |d(E_a - E_b)/dk| at fixed param2, where estimated


def _pair_at(fam: ShellFamily, v2: float, seed: _Pair, k0: float, k1: float,
             tol: float = _K_TOL) -> _Pair | None:
    """The Maxwell point at param2 = v2: the root of E_a(k) - E_b(k) by the secant
    method from k0 and k1, each equilibrium by Newton at fixed k from the seed's."""
    try:
        lv = fam.context(v2)
    except InputError:
        return None
    starts = [start_on(lv, seed.ctx, st) for st in seed.states]

    def both(k):
        out = []
        for i, w0 in enumerate(starts):
            st = lv.at_value(w0, k)
            if st is None:
                return None
            out.append(st)
        levels = [lv.level(st) for st in out]
        return levels[0].energy - levels[1].energy, out, levels

    ra, rb = both(k0), None
    if ra is None:
        return None
    starts = [st.w for st in ra[1]]
    rb = both(k1)
    if rb is None:
        return None
    ka, kb = k0, k1
    for _ in range(_K_ITER):
        if rb[0] == ra[0]:
            return None
        kc = kb - rb[0] * (kb - ka) / (rb[0] - ra[0])
        if not math.isfinite(kc) or abs(kc - k0) > 1.0:
            return None
        starts = [st.w for st in rb[1]]
        rc = both(kc)
        if rc is None:
            return None
        step, prev = abs(kc - kb), abs(kb - ka)
        ka, ra, kb, rb = kb, rb, kc, rc
        if step * min(1.0, step / prev if prev else 1.0) <= tol * (1 + abs(kc)) or rc[0] == 0:
            gap, sts, lev = rc
            return _Pair(v2, kc, lev[1].energy, (lev[0].d, lev[1].d), tuple(sts), lv, gap)
    return None


def _stable(pair: _Pair) -> bool:
    """Both equilibria stable (smallest reduced-Hessian eigenvalue > 0)."""
    s = pair.ctx.system
    return all(s.min_eig(st) > 0 for st in pair.states)


_H = 1e-6  # the finite-difference step (relative) of the derivatives of Delta E
_MAX_ANGLE = 30.0  # degrees the curve's tangent may turn in one step
_K_SCALE = 20.0  # the unit of k in the arclength, against param2's (k moves ~20 times
#                  faster than w along the Volvox Maxwell curves)


class MaxwellSystem(SmallSystem):
    """The Maxwell condition as a continuation system of one unknown: F(z; mu) =
    E_a(k) - E_b(k), the energy difference of the two equilibria at z = k and mu =
    param2, each solved by Newton at fixed (k, param2) (:func:`_pair_at`'s solves).  Its
    zero set is the Maxwell curve.  dF/dk and dF/dmu are forward differences of solves
    a relative 1e-6 away.  A point is accepted where the distance |F| / |grad F| from
    the curve it estimates is at most 1e-12 (1 + |k|), the secant search's tolerance
    (at a fixed param2: |F| / |dF/dk|, the error in k).  Each pair starts from the
    nearest one solved, its states moved along their
    derivatives in k and param2 where estimated."""

    W = (1.0 / _K_SCALE**2, 1.0)

    def __init__(self, fam: ShellFamily, seed: _Pair, tol: float = _K_TOL):
        self.fam, self.tol = fam, tol
        self._pairs: dict[tuple[float, float], _Pair] = {}
        self._pinned = {(float(seed.k), float(seed.v2)): seed}

    def pair(self, k: float, v2: float) -> _Pair | None:
        """The two equilibria at (k, param2 = v2), solved once."""
        key = (float(k), float(v2))
        if key in self._pinned or key in self._pairs:
            return self._pinned.get(key) or self._pairs[key]
        base = min([*self._pairs.values(), *self._pinned.values()],
                   key=lambda q: math.hypot((q.k - k) / _K_SCALE, q.v2 - v2))
        try:
            lv = self.fam.context(v2)
        except InputError:
            return None
        out = self._solve(lv, base, k, v2, True) if base.dk is not None else None
        if out is None:
            out = self._solve(lv, base, k, v2, False)
        if out is None:
            return None
        lev = [lv.level(st) for st in out]
        p = _Pair(v2, k, lev[1].energy, (lev[0].d, lev[1].d), tuple(out), lv,
                  lev[0].energy - lev[1].energy)
        self._pairs[key] = p
        if len(self._pairs) > 64:
            self._pairs.pop(next(iter(self._pairs)))
        return p

    def _solve(self, lv, base: _Pair, k: float, v2: float, predict: bool):
        """The two equilibria at (k, v2) by Newton from the base pair's states (moved
        along their derivatives with ``predict``); None if a solve fails or the two
        land on one equilibrium (the trivial root of E_a - E_b, near the cusp)."""
        out = []
        for i, st in enumerate(base.states):
            w0 = start_on(lv, base.ctx, st)
            if predict and len(w0) == len(st.w):
                w0 = w0 + (k - base.k) * base.dk[i]
                if base.dw is not None:
                    w0 = w0 + (v2 - base.v2) * base.dw[i]
            new = lv.at_value(w0, k)
            if new is None:
                return None
            out.append(new)
        gap = np.max(np.abs(out[0].w - out[1].w)) if len(out[0].w) == len(out[1].w) else 1.0
        return out if gap > 1e-6 * (1 + np.max(np.abs(out[0].w))) else None

    def pair_of(self, w) -> _Pair:
        """The pair of an evaluated point w = (k, param2) of the curve, kept."""
        key = (float(w[0]), float(w[1]))
        if key not in self._pinned:
            self._pinned[key] = self._pairs.get(key) or self.pair(*key)
        return self._pinned[key]

    def _difference(self, p: _Pair, axis: int):
        x = (p.k, p.v2)[axis]
        for h in (_H * (1 + abs(x)), -_H * (1 + abs(x))):
            q = self.pair(p.k + h, p.v2) if axis == 0 else self.pair(p.k, p.v2 + h)
            if q is not None:
                same = all(len(a.w) == len(b.w) for a, b in zip(p.states, q.states))
                rate = [(b.w - a.w) / h for a, b in zip(p.states, q.states)] if same else None
                return (q.gap - p.gap) / h, rate
        return None

    def evaluate(self, w, derivative=True):
        nan = np.array([math.nan])
        p = self.pair(float(w[0]), float(w[1]))
        dk = self._difference(p, 0) if p is not None else None
        dv = self._difference(p, 1) if dk is not None and derivative else None
        if dk is None or (derivative and dv is None):
            return KKTPoint(nan, sps.csc_matrix(nan[:, None]), nan if derivative else None)
        p.dk, p.rate_k = dk[1], abs(dk[0])
        if dv is not None:
            p.dw, p.rate = dv[1], math.hypot(dk[0], dv[0])
        return KKTPoint(np.array([p.gap]), sps.csc_matrix(np.array([[dk[0]]])),
                        np.array([dv[0]]) if derivative else None)

    def residual(self, w):
        p = self.pair(float(w[0]), float(w[1]))
        return KKTPoint(np.array([math.nan if p is None else p.gap]),
                        sps.csc_matrix(np.array([[math.nan]])))

    def factor(self, P):
        return _Dense(P)

    def check(self, w, P, floor=True):
        return curve_acceptance(
            P, self.tol * (1 + abs(float(w[0]))), [*self._pairs.values(), *self._pinned.values()],
            lambda q: math.hypot((q.k - w[0]) / _K_SCALE, q.v2 - w[1]), "rate_k")


def _walk(fam: ShellFamily, start: _Pair, end: float, step: float, merge: float,
          max_points: int = 200) -> tuple[list[_Pair], str]:
    """Maxwell points from ``start`` towards param2 = end: the zero set of
    :class:`MaxwellSystem` followed by :meth:`Continuer.follow` (pseudo-arclength in
    (k / 20, param2), steps up to ``step``); it ends at ``end`` (``"range"``, the last
    point solved there), where the two states come within ``merge`` in d of each
    other (``"merged"``, near the cusp) or one stops being stable (``"unstable"``),
    or where the continuation's step collapses (``"failed"``); from the last point,
    steps at fixed param2 towards ``end`` then go on, halved where a solve fails or
    lands beyond the end, down to 1e-4 of ``step``, every point on the way kept (the
    reason that of the last refusal)."""
    system = MaxwellSystem(fam, start)
    cont = Continuer(system)
    sign = 1.0 if end > start.v2 else -1.0
    if sign * (end - start.v2) <= 1e-14:
        return [start], "range"
    w0 = np.array([start.k, start.v2])
    st0 = State(w0, system.evaluate(w0), 0, 0.0)
    if not np.all(np.isfinite(st0.kkt.F)):
        return [start], "failed"

    def verdict(p):
        if abs(p.d[1] - p.d[0]) < merge:  # the states meet: the cusp
            return "merged"
        return None if _stable(p) else "unstable"

    def on_point(st, tau, out):
        return verdict(system.pair_of(st.w))

    out = cont.follow(st0, sign, start.v2, end, step=step, max_step=step,
                      min_step=1e-4 * step, max_points=max_points, max_angle=_MAX_ANGLE,
                      on_point=on_point, orient=np.array([0.0, sign]))
    pts = [system.pair_of(s.w) for s in out.states]
    if out.reason == "reached" and len(pts) > 1 and verdict(pts[-1]) is not None:
        out.reason = verdict(pts[-1])  # (the end point at param2 = end is beyond the end)
    if out.reason == "reached":
        return pts, "range"
    # the end: steps at fixed param2 from the last point, halved where a solve fails or
    # lands beyond the end (merged or unstable), down to 1e-4 of step
    why = out.reason if out.reason in ("merged", "unstable") else "failed"
    states = list(out.states)
    if why != "failed":  # the last state is beyond the end
        pts.pop()
        h = 0.5 * abs(states[-1].w[1] - states[-2].w[1])
        states.pop()
    else:
        h = 0.5 * abs(states[-1].w[1] - states[-2].w[1]) if len(states) > 1 else 0.1 * step
    good, prev = states[-1], (states[-2] if len(states) > 1 else None)
    for _ in range(60):
        if h < 1e-4 * step or sign * (end - good.w[1]) <= 1e-14:
            break
        trial = cont.fixed(good, good.w[1] + sign * min(h, sign * (end - good.w[1])), prev,
                           derivative=False)
        v = "failed" if trial is None else verdict(system.pair_of(trial.w))
        if v is None:
            prev, good = good, trial
            pts.append(system.pair_of(trial.w))
        else:
            why, h = v, 0.5 * h
    if sign * (end - good.w[1]) <= 1e-14:
        why = "range"
    return pts, why


def _bar(e) -> float | None:
    return None if e is None or not math.isfinite(e) else float(e)


def maxwell_curve(scene="volvox", model=DEFAULT_MODEL, param: str = "k", param2: str = "w",
                  *, n: int = DEFAULT_N, params: dict | None = None, options=None,
                  through: float = 0.8, lo: float | None = None, hi: float = 0.9,
                  step: float = 0.02, levels: int = 3, stop: float = 12.0,
                  merge: float = 0.02, progress: bool | None = None) -> MaxwellCurve:
    """The Maxwell curve of the branches in ``param`` over ``param2`` (module docstring):
    started at the (first) Maxwell point of the branch at ``param2 = through``, followed
    up to ``hi`` and down to ``lo`` or until its two equilibria come within ``merge`` in
    d (near the cusp), every ``step`` in param2 at most, on ``levels`` nested meshes.
    ``scene``: the scene; ``model`` defaults to ``"large-bending"`` (as every analysis);
    ``n``: the finest mesh's intervals; ``params``: the other scene parameters;
    ``stop``: where the starting trace stops in ``param``; ``options``: the keywords
    from ``through`` on (but ``progress``) as one mapping; ``progress``: a bar over the
    meshes (None: in a terminal or notebook; False: none; a callable).  Contact-free."""
    through, lo, hi, step, levels, stop, merge = merged_options("maxwell_curve", options, dict(
        through=through, lo=lo, hi=hi, step=step, levels=levels, stop=stop, merge=merge),
        dict(through=0.8, lo=None, hi=0.9, step=0.02, levels=3, stop=12.0, merge=0.02)).values()
    t0 = time.perf_counter()
    n, sc, md, params, lo, through, hi, step = checked_curve_input(
        "Maxwell curve", scene, model, param, param2, n, levels, params, lo, through, hi, step)
    if not (math.isfinite(merge) and merge > 0):
        raise InputError(f"merge must be > 0, not {merge!r}")
    with Progress(f"Maxwell curve ({md.name}, {param} over {param2})", 0, levels + 1,
                  progress) as bar:
        fams = [ShellFamily(sc, md, param, param2, params, n, j) for j in range(levels)]
        br = trace(sc, md, param, 0.0, stop, n=n, params={**params, param2: through},
                   levels=1, progress=False, contact=False)
        mx = maxwell_points(br) if br.folds else []
        if not mx:
            raise SolverError(f"the branch at {param2} = {through:g} has no Maxwell point: "
                              "start the Maxwell curve where it has one")
        m = mx[0]
        lv = fams[0].context(through)
        sts = []
        for d in (m.d_from, m.d_to):
            i = int(np.argmin([abs(p.d - d) + abs(p.value - m.value) for p in br.points]))
            x, lam = br.states[i]
            st = lv.at_value(np.append(lv.system.kkt.z_from(x, lam), 0.0), m.value)
            if st is None:
                raise SolverError(f"could not solve the Maxwell state at d = {d:.6g}")
            sts.append(st)
        levs = [lv.level(st) for st in sts]
        order = np.argsort([q.d for q in levs])
        sts = [sts[i] for i in order]
        first = _Pair(through, m.value, math.nan, tuple(levs[i].d for i in order), tuple(sts), lv)
        first = _pair_at(fams[0], through, first, m.value, m.value + 1e-5)
        if first is None:
            raise SolverError("the Maxwell point of the starting branch could not be solved again")
        down, why_down = _walk(fams[0], first, lo, step, merge)
        up, why_up = _walk(fams[0], first, hi, step, merge)
        fine = down[::-1] + up[1:]
        chains = [[p] for p in fine]
        bar.update(1, f"{len(fine)} points on the finest mesh")
        for fam in fams[1:]:
            shift = 0.0
            for chain in chains:
                if len(chain) < fam.level:
                    continue
                prev = chain[-1]
                q = _pair_at(fam, prev.v2, prev, prev.k + shift, prev.k + shift + 1e-5, 1e-10)
                gap = abs(prev.d[1] - prev.d[0])
                if q is not None and max(abs(a - b) for a, b in zip(q.d, prev.d)) < 0.1 * gap:
                    chain.append(q)  # the same two equilibria (not the coarse mesh's others)
                    shift = q.k - prev.k
            bar.update(1 + fam.level, f"mesh {fam.level + 1} of {levels}")
    points = []
    for chain in chains:
        k, ek, method = extrapolate([p.k for p in chain])
        e, ee, _ = extrapolate([p.energy for p in chain])
        d0 = extrapolate([p.d[0] for p in chain])[0]
        d1 = extrapolate([p.d[1] for p in chain])[0]
        points.append(MaxwellCurvePoint(k, chain[0].v2, e, d0, d1,
                                        ErrorEstimate.bars(method, value=_bar(ek),
                                                           energy=_bar(ee)), chain[0].k))
    ends = [{"side": "down", "reason": why_down, param2: down[-1].v2},
            {"side": "up", "reason": why_up, param2: up[-1].v2}]
    return MaxwellCurve(sc, md, param, param2, params, n, points, levels,
                        time.perf_counter() - t0, ends, versions(),
                        {"through": through, "lo": lo, "hi": hi, "step": step,
                         "stop": float(stop), "merge": float(merge)})
