"""Cusp curves: the cusp of the fold curves (the critical param2, w*) continued in a
third parameter (:func:`cusp_curve`).
"""
from __future__ import annotations

import math
import time


from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..results import versions
from ..solvers.cascade import DEFAULT_N
from .curves import Cusp, CuspCurve
from .family import ShellFamily
from .foldlevels import _point, fold_curve
from .foldwalk import _cusp_near

__all__ = ["cusp_curve"]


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
