"""Maxwell curves: where two coexisting stable equilibria have equal energy, in two
parameters.

At a fixed second parameter ``param2`` (w) the Maxwell point of a bistable branch in
``param`` (k) is the value where the lowest-energy equilibrium switches between the two
stable segments that coexist between the folds.  As param2 varies these points form
the Maxwell curve: it lies between the two fold curves and ends at their cusp, where
the two stable equilibria and the unstable one between them merge.

The curve is computed at a sequence of param2 values: at each, k is the root of the
energy difference Delta E(k) = E_a(k) - E_b(k) of the two equilibria by the secant
method, each evaluation two Newton solves at fixed k (from the states of the previous
param2, interpolated to this param2's mesh).  It starts at the Maxwell point of the
one-parameter trace at ``through`` and goes both ways: up to ``hi``, and down towards
the cusp, with steps that shrink as the two states approach each other (their
distance in d goes like the square root of the distance to the cusp); it ends where
they come within ``merge`` in d of each other, or where one of them stops being a
stable equilibrium of its segment (checked by the smallest eigenvalue of the reduced
Hessian).  Every point is solved on the nested meshes n, n/2, n/4 at the same param2
and extrapolated, with error bars.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..results import ErrorEstimate, versions
from ..solvers.cascade import DEFAULT_N
from ..solvers.extrapolation import extrapolate
from .analysis import maxwell_points
from .curves import MaxwellCurve, MaxwellCurvePoint
from .foldcurve import ShellFamily, checked_curve_input, start_on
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
            _, sts, lev = rc
            return _Pair(v2, kc, lev[1].energy, (lev[0].d, lev[1].d), tuple(sts), lv)
    return None


def _stable(pair: _Pair) -> bool:
    """Both equilibria stable (smallest reduced-Hessian eigenvalue > 0)."""
    s = pair.ctx.system
    return all(s.min_eig(st) > 0 for st in pair.states)


def _walk(fam: ShellFamily, start: _Pair, end: float, step: float, merge: float,
          max_points: int = 200) -> tuple[list[_Pair], str]:
    """Maxwell points from ``start`` towards param2 = end, every ``step`` at most (halved
    where a solve fails or the states come close); returns them and why it ended."""
    pts, h = [start], step
    sign = 1.0 if end > start.v2 else -1.0
    while len(pts) < max_points:
        last = pts[-1]
        if sign * (end - last.v2) <= 1e-14:
            return pts, "range"
        gap = abs(last.d[1] - last.d[0])
        h_now = min(h, step * (gap / (4 * merge)) ** 2) if gap < 4 * merge else h
        v2 = last.v2 + sign * min(h_now, sign * (end - last.v2))
        if len(pts) >= 2:  # k predicted linearly in param2
            a, b = pts[-2], pts[-1]
            k0 = b.k + (v2 - b.v2) * (b.k - a.k) / (b.v2 - a.v2)
        else:
            k0 = last.k
        new = _pair_at(fam, v2, last, k0, k0 + 1e-5)
        why = "failed" if new is None else (
            "merged" if abs(new.d[1] - new.d[0]) < merge  # the states meet: the cusp
            else (None if _stable(new) else "unstable"))
        if why is not None:
            h = 0.5 * min(h, abs(v2 - last.v2))
            if h < step * 1e-4:
                return pts, why
            continue
        pts.append(new)
        h = min(1.5 * h, step)
    return pts, "failed"


def _bar(e) -> float | None:
    return None if e is None or not math.isfinite(e) else float(e)


def maxwell_curve(scene="volvox", model=DEFAULT_MODEL, param: str = "k", param2: str = "w",
                  *, n: int = DEFAULT_N, params: dict | None = None, options=None,
                  through: float = 0.8, lo: float | None = None, hi: float = 0.9,
                  step: float = 0.02, levels: int = 3, stop: float = 12.0,
                  merge: float = 0.02) -> MaxwellCurve:
    """The Maxwell curve of the branches in ``param`` over ``param2`` (module docstring):
    started at the (first) Maxwell point of the branch at ``param2 = through``, followed
    up to ``hi`` and down to ``lo`` or until its two equilibria come within ``merge`` in
    d (near the cusp), every ``step`` in param2 at most, on ``levels`` nested meshes.
    ``model`` defaults to ``"large-bending"`` (as every analysis); ``options``: the
    keywords from ``through`` on as one mapping.  Contact-free."""
    through, lo, hi, step, levels, stop, merge = merged_options("maxwell_curve", options, dict(
        through=through, lo=lo, hi=hi, step=step, levels=levels, stop=stop, merge=merge),
        dict(through=0.8, lo=None, hi=0.9, step=0.02, levels=3, stop=12.0, merge=0.02)).values()
    t0 = time.perf_counter()
    n, sc, md, params, lo, through, hi, step = checked_curve_input(
        "Maxwell curve", scene, model, param, param2, n, levels, params, lo, through, hi, step)
    if not (math.isfinite(merge) and merge > 0):
        raise InputError(f"merge must be > 0, not {merge!r}")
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
