"""Solving the Euler-Lagrange equations at given parameters (:mod:`casshell.verify.bvp`):
the initial mesh and guess, the computational ends and their boundary conditions
(:class:`_Ends`: the pole offsets and analyses, the series or regular pole conditions, a
free edge, the caps' z increments), :func:`solve_el`, the natural continuation in a
parameter (:func:`continue_el`) and the extrapolation of the regular pole treatment to a
zero offset (:func:`extrapolate_regular`)."""
from __future__ import annotations

import math
import time
from typing import Mapping, Sequence

import numpy as np
from scipy.integrate import solve_bvp

from ..errors import InputError, SolverError
from ..problem.models import get_model
from ..problem.scene import FREE, POLE, Scene
from ..problem.scenes import get_scene
from .el_poles import PoleAnalysis, _LocalSolution, _to_local, pole_analysis
from .el_result import ELResult, _postprocess, _sanity
from .el_system import NY, _Problem

__all__ = ["solve_el", "continue_el", "extrapolate_regular"]

POLE_METHODS = ("series", "regular")
DEFAULT_OFFSET = {"series": 1e-3, "regular": 1e-4}


# ---------------------------------------------------------------------------- mesh, guess
def _initial_mesh(scene: Scene, p, a: float, b: float, ends) -> np.ndarray:
    """Uniform points, points graded towards each pole and points across each feature;
    points closer than a tenth of the finest of these spacings to a kept point are dropped.
    (Two sets can place points ~1e-6 apart, e.g. 1.508 of the uniform set and
    1.50800112 of a feature at s0 = 1.5: on so short an interval round-off in y,
    ``eps |y| / h``, exceeds a 1e-10 residual tolerance, and solve_bvp then refines there
    without end.)"""
    L = scene.length
    pts = [np.linspace(a, b, 201)]
    gaps = [(b - a) / 200]
    for i, end in enumerate(ends):
        if end != POLE:
            continue
        off = a if i == 0 else L - b
        q = off * 1.25 ** np.arange(0, 80)
        q = q[q < 0.3 * L]
        pts.append(q if i == 0 else L - q)
        gaps.append(0.25 * off)
    for pos, width in scene.feature_list(p):
        pts.append(pos + width * np.linspace(-10, 10, 101))
        gaps.append(0.2 * width)
    x = np.unique(np.concatenate(pts))
    x = x[(x > a) & (x < b)]
    thr = max(0.1 * min(g for g in gaps if g > 0), 1e-12 * L)
    kept = [a]
    for xi in x:
        if xi - kept[-1] >= thr:
            kept.append(xi)
    if b - kept[-1] < thr and len(kept) > 1:
        kept.pop()
    kept.append(b)
    return np.array(kept)


def _guess_state(prob: _Problem, x, guess) -> np.ndarray:
    """Initial unknowns on mesh ``x``: from a previous ELResult (its interpolant and local
    pole solutions), from a shape (dict or object with s, rt, psit, fs[, sm]) or, if None,
    the undeformed midline with the intrinsic stretches (rt = f0phi r, psit = psi,
    fs = f0s)."""
    from scipy.integrate import cumulative_trapezoid
    from scipy.interpolate import CubicSpline

    geo = prob.geom(x)
    Y = np.zeros((NY, x.size))
    if isinstance(guess, ELResult):
        g = guess.at(x)
        Y[0], Y[1], Y[2], Y[3] = g["rt"], g["psit"], g["H"], g["Q"]
        if not np.all(np.isfinite(Y[:4])):
            raise InputError("guess ELResult gives non-finite state on the new mesh")
    else:
        if guess is None:
            rt, psi, fs = geo["f0phi"] * geo["r"], geo["psi"].copy(), geo["f0s"].copy()
        else:
            get = (lambda k: guess[k]) if isinstance(guess, Mapping) else \
                (lambda k: getattr(guess, k))
            sg = np.asarray(get("s"), float)
            rt = np.interp(x, sg, np.asarray(get("rt"), float))
            psi = np.interp(x, sg, np.asarray(get("psit"), float))
            try:
                sm = np.asarray(get("sm"), float)
            except (KeyError, AttributeError):
                sm = sg
            fsv = np.asarray(get("fs"), float)
            ok = np.isfinite(fsv)
            fs = np.interp(x, sm[ok], fsv[ok])
        dpsi = CubicSpline(x, psi)(x, 1)
        f0s, f0p, c1, c2 = geo["f0s"], geo["f0phi"], geo["c1"], geo["c2"]
        X = np.array([fs / f0s - 1, rt / (geo["r"] * f0p) - 1,
                      (dpsi - f0s * geo["k0s"]) / c1,
                      (np.sin(psi) / geo["r"] - f0p * geo["k0phi"]) / c2])
        n = np.einsum("ijk,jk->ik", geo["C"], X)
        Y[0], Y[1] = rt, psi
        Y[3] = geo["r"] * n[2] / c1
        H0 = geo["r"][0] * n[0][0] / (f0s[0] * np.cos(psi[0]))
        Y[2] = H0 + cumulative_trapezoid(n[1] / f0p, x, initial=0.0)
    return prob.unphys(x, Y)


# ---------------------------------------------------------------------------- ends
class _Ends:
    """The computational ends ``a = sigma_0``, ``b = L - sigma_1``, the pole analyses and
    the boundary conditions (shared by :func:`solve_el` and the continuation in ``d``)."""

    def __init__(self, scene: Scene, model, p, prob: _Problem, pole_offset, pole_method):
        if pole_method not in POLE_METHODS:
            raise InputError(f"pole_method must be one of {POLE_METHODS}, not {pole_method!r}")
        L = scene.length
        if pole_offset is None:
            pole_offset = DEFAULT_OFFSET[pole_method]
        offs = np.broadcast_to(np.asarray(pole_offset, float), (2,)).copy()
        for i, end in enumerate(scene.ends):
            if end == FREE:
                offs[i] = 0.0
            elif not (0 < offs[i] < 0.1 * L):
                raise InputError(f"pole_offset {offs[i]!r} must be in (0, {0.1 * L:g})")
        self.scene, self.method, self.offs = scene, pole_method, offs
        self.a, self.b = float(offs[0]), float(L - offs[1])
        self.xab = {0: np.array([self.a]), 1: np.array([self.b])}
        self.poles = {i: pole_analysis(scene, model, p, i, prob.scale)
                      for i, end in enumerate(scene.ends) if end == POLE}

    def _pole(self, prob, pa: PoleAnalysis, Ys):
        sig = self.offs[pa.end]
        if self.method == "series":
            Yl = _to_local(pa, Ys[:4])
            return pa.W.T @ ((Yl - sig * pa.g_p) / pa.scale)
        x = self.xab[pa.end]
        ev = prob.eval(x, Ys[:4, None])
        fs, dpsi = ev["fs"][0], ev["dpsi"][0]
        r = float(prob.geom(x)["r"][0])
        return np.array([fs - Ys[0] / r, dpsi / fs - np.sin(Ys[1]) / Ys[0]])

    def mech(self, prob, ya, yb):
        """The 4 mechanical conditions (2 per end) on the solver unknowns at a and b."""
        res = []
        for i, yy in ((0, ya), (1, yb)):
            Ys = prob.phys(self.xab[i], yy[:NY, None])[:, 0]
            res.append(self._pole(prob, self.poles[i], Ys) if i in self.poles
                       else np.array([Ys[2] / prob.t, Ys[3] / prob.t**3]))
        return np.concatenate(res)

    def mech_lin(self, prob, ya1, yb1):
        """The same conditions linearised (exactly: they are affine in the state for the
        series treatment and at a free edge) in the direction (ya1, yb1)."""
        if self.method != "series":
            raise InputError("the fold system needs pole_method='series' (its end "
                             "conditions are affine in the state)")
        res = []
        for i, yy in ((0, ya1), (1, yb1)):
            Y1 = yy[:NY] * prob.scale
            if i in self.poles:
                pa = self.poles[i]
                Yl = Y1.copy() if i == 0 else np.array([Y1[0], -Y1[1], -Y1[2], Y1[3]])
                res.append(pa.W.T @ (Yl / pa.scale))
            else:
                res.append(np.array([Y1[2] / prob.t, Y1[3] / prob.t**3]))
        return np.concatenate(res)

    def cap_dz(self, prob, i, Ys) -> float:
        """z increment of the pole cap ``[0, sigma]`` at end i (as in _postprocess)."""
        if i not in self.poles:
            return 0.0
        pa, sig = self.poles[i], self.offs[i]
        Yl = _to_local(pa, Ys[:4])
        if self.method == "series":
            return float(_LocalSolution(pa, Yl, sig).dz(sig))
        ev = prob.eval(self.xab[i], Ys[:4, None])
        return float(ev["fs"][0] * np.sin(Yl[1]) * sig / 2)


# ---------------------------------------------------------------------------- solver
def solve_el(scene: Scene, model, params: Mapping[str, float] | None = None, *,
             guess=None, tol: float = 1e-9, max_nodes: int = 200000,
             pole_offset: float | Sequence[float] | None = None,
             pole_method: str = "series", check: bool = True, verbose: int = 0,
             **kw) -> ELResult:
    """Solve the Euler-Lagrange equations of ``E = 2 pi int e2d r ds`` with ``solve_bvp``.

    Parameters
    ----------
    scene, model
        A :class:`~casshell.scene.Scene` (or name) and an energy model (or name).
    params
        Scene parameters (resolved with ``scene.resolve``); keywords in ``kw`` are merged.
    guess
        ``None`` (the undeformed midline with the intrinsic stretches), a previous
        :class:`ELResult`, or a shape with ``s, rt, psit, fs`` (dict or object, e.g. a
        :class:`casshell.Solution`; ``fs`` on ``sm`` if it has one).
    tol, max_nodes, verbose
        Passed to ``solve_bvp`` (``tol`` bounds its relative collocation residual;
        ``bc_tol`` is set to ``tol`` too); the tolerance is tightened in stages
        (1e-6, 1e-8, ``tol``), each from the previous mesh.  For the Volvox cases E and d
        change by < 2e-11 (relative) between tol = 1e-9 and 1e-10.
    pole_offset
        Distance ``sigma`` of the computational ends from each pole (one number or a
        pair); default 1e-3 for ``"series"``, 1e-4 for ``"regular"``.
    pole_method
        ``"series"`` (admissible local manifold, exact caps) or ``"regular"`` (the paper's
        regularity conditions at the offset; needs extrapolation for large bending).
    check
        Raise :class:`~casshell.errors.SolverError` if solve_bvp fails (otherwise return
        the result with ``success=False``).
    """
    t0 = time.perf_counter()
    scene = get_scene(scene)
    model = get_model(model)
    p = scene.resolve(dict(params or {}), **kw)
    scene.check_intrinsic(p)
    model.check(scene, p)
    if pole_method not in POLE_METHODS:
        raise InputError(f"pole_method must be one of {POLE_METHODS}, not {pole_method!r}")
    prob = _Problem(scene, model, p)
    ends = _Ends(scene, model, p, prob, pole_offset, pole_method)
    offs, a, b, poles = ends.offs, ends.a, ends.b, ends.poles

    def bc(ya, yb):
        return ends.mech(prob, ya, yb)

    x = _initial_mesh(scene, p, a, b, scene.ends)
    y = _guess_state(prob, x, guess)
    # tighten the tolerance in stages, each starting from the previous mesh and solution:
    # a direct jump to a small tol from a coarse mesh can make solve_bvp refine without end
    stages = [q for q in (1e-6, 1e-8) if q > 10 * tol] + [tol]
    niter = 0
    for stage_tol in stages:
        with np.errstate(all="ignore"):
            sol = solve_bvp(prob.fun, bc, x, y, fun_jac=prob.fun_jac, tol=stage_tol,
                            max_nodes=max_nodes, verbose=verbose, bc_tol=stage_tol)
        niter += int(sol.niter)
        if not sol.success:
            break
        x, y = sol.x, sol.y
    ok = bool(sol.success) and bool(np.all(np.isfinite(sol.y)))
    msg = str(sol.message)
    if not sol.success and stage_tol != tol:
        msg = f"{msg} (at the intermediate tolerance {stage_tol:g})"
    if ok:
        ok, why = _sanity(prob, sol)
        if not ok:
            msg = f"{msg}; but {why}"
    if not ok and check:
        rms = np.max(sol.rms_residuals) if sol.rms_residuals is not None else math.nan
        raise SolverError(
            f"solve_bvp failed for scene {scene.name!r}, model {model.name!r} "
            f"(pole_method={pole_method!r}, pole_offset={tuple(float(o) for o in offs)}, "
            f"tol={tol:g}): {msg} (status {sol.status}, {sol.x.size} nodes, "
            f"max rms residual {rms:.3g})")
    res = _postprocess(scene, model, p, prob, sol, poles, offs, pole_method, ok, msg)
    res.seconds = time.perf_counter() - t0
    res.settings.update(tol=tol, max_nodes=max_nodes, pole_method=pole_method,
                        pole_offset=tuple(float(o) for o in offs), iterations=niter,
                        tol_stages=tuple(stages))
    return res



# ---------------------------------------------------------------------------- helpers
def continue_el(scene, model, params: Mapping[str, float] | None = None, *, name: str = "k",
                start: float = 0.0, steps: int = 6, guess=None, min_step: float | None = None,
                step_tol: float = 1e-6, step_max_nodes: int = 40000,
                return_path: bool = False, **kw):
    """Natural-parameter continuation in ``name`` from ``start`` to ``params[name]``.

    Solves at ``start`` (from ``guess``), then steps towards the target, each solve using
    the previous solution as its guess, with the loose ``step_tol``/``step_max_nodes``; a
    failed step is halved (down to ``min_step``, default 1e-3 of the range), a successful
    one grows by 1.5.  The target is finally solved with the requested ``tol`` (and the
    other keywords of :func:`solve_el`).  Returns the final :class:`ELResult` (and the list
    of the intermediate results if ``return_path``).
    """
    scene = get_scene(scene)
    solve_kw = {k: kw.pop(k) for k in list(kw) if k in (
        "tol", "max_nodes", "pole_offset", "pole_method", "verbose")}
    step_kw = {**solve_kw, "tol": max(step_tol, solve_kw.get("tol", 1e-9)),
               "max_nodes": min(step_max_nodes, solve_kw.get("max_nodes", 200000))}
    p = scene.resolve(dict(params or {}), **kw)
    target = p[name]
    span = target - start
    if min_step is None:
        min_step = 1e-3 * max(abs(span), 1e-12)
    step = span / max(int(steps), 1)
    t0 = time.perf_counter()
    cur = solve_el(scene, model, {**p, name: start}, guess=guess, **step_kw)
    val, path = start, [cur]
    while val != target:
        nxt = target if abs(target - val) <= abs(step) * (1 + 1e-9) else val + step
        try:
            cur = solve_el(scene, model, {**p, name: nxt}, guess=path[-1], **step_kw)
        except SolverError as err:
            step /= 2
            if abs(step) < min_step:
                raise SolverError(f"continuation in {name} stalled at {name} = {val:g} "
                                  f"(step {2 * step:g}): {err}") from None
            continue
        path.append(cur)
        val = nxt
        step *= 1.5
    final = solve_el(scene, model, p, guess=path[-1], **solve_kw)
    final.settings["continuation"] = [r.params[name] for r in path]
    final.seconds = time.perf_counter() - t0
    return (final, path) if return_path else final


def extrapolate_regular(scene, model, params: Mapping[str, float] | None = None, *,
                        sigmas: Sequence[float] = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5),
                        max_powers: int = 3, guess=None, **kw) -> dict:
    """``"regular"`` pole treatment at several offsets, extrapolated to ``sigma -> 0``.

    Imposing the regular conditions at the offset sigma excites the inadmissible local
    modes with amplitudes ~ sigma^(lam_i + lam_j) and misses ~ sigma^(lam_i + 1) of the
    cap's z increment (``lam`` the admissible exponents of each pole); with the O(sigma^2)
    of the classical case this gives the candidate powers
    ``{lam_i + lam_j} | {lam_i + 1} | {2}``.  E(sigma) and d(sigma) are fitted by least
    squares with ``E0 + sum_q c_q sigma^q`` over the smallest candidate powers (at most
    ``max_powers`` and ``len(sigmas) - 2``).  Returns a dict with the extrapolated
    ``energy`` and ``d``, the raw values, the powers used and the per-sigma results.
    """
    scene = get_scene(scene)
    solve_kw = {k: kw.pop(k) for k in list(kw) if k in ("tol", "max_nodes", "verbose")}
    p = scene.resolve(dict(params or {}), **kw)
    t0 = time.perf_counter()
    # every offset starts from one series solution (its local pole solutions give a good
    # guess in the caps; a regular solution would not)
    base = guess if isinstance(guess, ELResult) and guess.settings.get("pole_method") == \
        "series" else solve_el(scene, model, p, guess=guess, tol=1e-8,
                               max_nodes=solve_kw.get("max_nodes", 200000))
    results = [solve_el(scene, model, p, guess=base, pole_method="regular", pole_offset=sig,
                        **solve_kw) for sig in sigmas]
    lams = [np.real(v[2:]) for v in results[-1].exponents.values()]
    cand = {2.0}
    for lam in lams:
        cand |= {float(x + y) for x in lam for y in lam} | {float(x + 1) for x in lam}
    cand = sorted(cand)
    powers = [cand[0]]
    for q in cand[1:]:          # drop (numerically) repeated powers
        if q - powers[-1] > 1e-6:
            powers.append(q)
    powers = powers[:max(1, min(max_powers, len(sigmas) - 2))]
    sig = np.asarray(sigmas, float)
    M = np.column_stack([np.ones_like(sig)] + [sig**q for q in powers])
    out = {"sigmas": list(sig), "powers": powers, "results": results}
    for key, vals in (("energy", [r.energy for r in results]), ("d", [r.d for r in results])):
        v = np.asarray(vals)
        coef, *_ = np.linalg.lstsq(M, v, rcond=None)
        out[key] = float(coef[0])
        out[key + "_raw"] = list(v)
        out[key + "_coef"] = list(coef[1:])
    out["seconds"] = time.perf_counter() - t0
    out["nodes"] = max(r.nodes for r in results)
    return out
