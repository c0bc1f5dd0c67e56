"""The continuation of Euler-Lagrange solutions in the posterior displacement d
(:mod:`casshell.verify.bvp`, "Continuation in d"): d prescribed, the scene parameter (k) an
unknown of ``solve_bvp`` and z carried as a fifth component.  What stays fixed along it
(:class:`_DContext`: the ends, the parameter problems, the boundary conditions of a
prescribed d and of a fold), the staged solves, one prescribed-d solve, the natural
continuation with a secant predictor (:func:`_march`) and :func:`continue_el_in_d`."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.integrate import solve_bvp

from ..errors import InputError, SolverError
from ..problem.models import get_model
from ..problem.scenes import get_scene
from .el_poles import pole_analysis
from .el_result import ELResult, _postprocess, _sanity
from .el_solve import _Ends, _guess_state, _initial_mesh, solve_el
from .el_system import NY, _ParamProblem, _Problem

__all__ = ["continue_el_in_d"]


# ---------------------------------------------------------------------------- continuation in d
class _SolView:
    """The first ``n`` components of a solve_bvp solution, as _postprocess and ELResult.at
    use it; ``full`` is the whole solution (with the carried z component, the null vector
    of a fold system and the unknown parameter ``p``)."""

    def __init__(self, sol, n=NY):
        self.full, self.n = sol, n
        self.x, self.y = sol.x, sol.y[:n]
        for k in ("p", "status", "message", "success", "niter", "rms_residuals"):
            setattr(self, k, getattr(sol, k, None))

    def sol(self, s):
        return self.full.sol(s)[:self.n]


@dataclass
class _State:
    """Solver unknowns (rows: the 4 mechanical ones and zeta; for a fold also their
    linearised copies) on mesh x, and the parameter k."""

    x: np.ndarray
    y: np.ndarray
    k: float


class _DContext:
    """What stays fixed along a continuation in d: scene, model, other parameters, the ends,
    and the problems with the parameter ``name`` unknown (plain and fold-extended)."""

    def __init__(self, scene, model, p, name, pole_offset, pole_method):
        self.scene, self.model, self.p, self.name = scene, model, dict(p), name
        if name not in p:
            raise InputError(f"scene {scene.name!r} has no parameter {name!r}")
        if name == "t":
            raise InputError("continuation in d with the thickness t unknown is not supported")
        self.pole_offset, self.pole_method = pole_offset, pole_method
        self.base = _Problem(scene, model, p)
        self.ends = _Ends(scene, model, p, self.base, pole_offset, pole_method)
        self.pp = _ParamProblem(self.base, name)
        self.ppf = _ParamProblem(self.base, name, fold=True)
        self.ppf._probs = self.pp._probs                 # one geometry cache for both
        # the pole analyses (exponents, admissible subspaces) are computed once: they must
        # not depend on the unknown parameter (Volvox: k reaches the poles only through
        # tanh tails ~ e^-70, below round-off)
        k0 = float(p[name])
        for i, pa in self.ends.poles.items():
            for kk in (k0 - 1.0, k0 + 1.0):
                q = pole_analysis(scene, model, {**p, name: kk}, i, self.base.scale)
                if not (np.allclose(q.A, pa.A, rtol=1e-13, atol=1e-13)
                        and np.allclose(q.b, pa.b, rtol=1e-13, atol=1e-13)):
                    raise InputError(f"the pole data at s = {pa.s_pole:g} depend on {name!r}: "
                                     f"continuation in d with {name!r} unknown is not "
                                     f"supported for this scene")
        gz = self.base.geom(np.array([0.0, scene.length]))["z"]
        self.z0, self.zL = float(gz[0]), float(gz[1])

    def with_offset(self, pole_offset) -> "_DContext":
        return _DContext(self.scene, self.model, self.p, self.name, pole_offset,
                         self.pole_method)

    def d_of(self, prob, ya, yb) -> float:
        """d = zt(0) - z(0) with zt(L) = z(L), from the carried component and the caps."""
        e = self.ends
        Ya = prob.phys(e.xab[0], ya[:NY, None])[:, 0]
        Yb = prob.phys(e.xab[1], yb[:NY, None])[:, 0]
        return self.zL - e.cap_dz(prob, 1, Yb) - yb[NY] - e.cap_dz(prob, 0, Ya) - self.z0

    # boundary conditions ----------------------------------------------------------------
    def bc_d(self, d_target):
        def bc(ya, yb, p):
            prob = self.pp.at(p[0])
            return np.concatenate([self.ends.mech(prob, ya, yb), [ya[NY]],
                                   [self.d_of(prob, ya, yb) - d_target]])
        return bc

    def bc_fold(self, ya, yb, p):
        n5 = NY + 1
        prob = self.pp.at(p[0])
        return np.concatenate([self.ends.mech(prob, ya, yb), [ya[NY]],
                               self.ends.mech_lin(prob, ya[n5:], yb[n5:]), [ya[n5 + NY]],
                               [yb[n5 + NY] + 1.0]])

    # states ----------------------------------------------------------------------------
    def state_of(self, res: ELResult) -> _State:
        """The state of a result: a prescribed-d or fold result's own solution; for a
        solve_el result its mesh (or solve_el's initial mesh if its ends differ) with zeta
        from its zt."""
        full = getattr(res.sol, "full", None)
        if full is not None and "d_carried" in res.settings and full.x[0] == self.ends.a \
                and full.x[-1] == self.ends.b:
            return _State(full.x, full.y[:NY + 1], float(full.p[0]))
        e = self.ends
        x = res.sol.x
        if x[0] != e.a or x[-1] != e.b:
            x = _initial_mesh(self.scene, self.p, e.a, e.b, self.scene.ends)
            y4 = _guess_state(self.base, x, res)
        else:
            y4 = res.sol.y[:NY]
        zt = res.at(x)["zt"]
        return _State(x, np.vstack([y4, (zt - zt[0])[None, :]]), float(res.params[self.name]))


def _run_stages(fun, jac, bc, x, y, k, stages, max_nodes, verbose):
    """solve_bvp with the tolerance tightened in stages, each from the previous mesh (as in
    solve_el).  Returns the last solution and the list of (stage_tol, sol) that succeeded."""
    done, p, sol = [], np.array([float(k)]), None
    for st in stages:
        with np.errstate(all="ignore"):
            sol = solve_bvp(fun, bc, x, y, p=p, fun_jac=jac, tol=st, max_nodes=max_nodes,
                            verbose=verbose, bc_tol=st)
        if not sol.success or not np.all(np.isfinite(sol.y)):
            break
        done.append((st, sol))
        x, y, p = sol.x, sol.y, sol.p
    return sol, done


def _stages(tol, extra=()):
    return sorted({q for q in (1e-6, 1e-8) + tuple(extra) if q > tol} | {tol}, reverse=True)


def _finish(ctx: _DContext, sol, ok, msg, settings, t0) -> ELResult:
    k = float(sol.p[0])
    prob = ctx.pp.at(k)
    view = _SolView(sol)
    if ok:
        ok, why = _sanity(prob, view)
        if not ok:
            msg = f"{msg}; but {why}"
    res = _postprocess(ctx.scene, ctx.model, {**ctx.p, ctx.name: k}, prob, view,
                       ctx.ends.poles, ctx.ends.offs, ctx.ends.method, ok, msg)
    res.seconds = time.perf_counter() - t0
    res.settings.update(pole_method=ctx.ends.method,
                        pole_offset=tuple(float(o) for o in ctx.ends.offs), unknown=ctx.name,
                        d_carried=float(ctx.d_of(prob, sol.y[:, 0], sol.y[:, -1])),
                        **settings)
    return res


def _solve_d(ctx: _DContext, d_target: float, st: _State, tol: float, max_nodes: int,
             verbose: int = 0, stages=None, check: bool = True) -> ELResult:
    """One solve at prescribed d (the parameter unknown) from the state st."""
    t0 = time.perf_counter()
    y = st.y[:NY + 1]
    stages = _stages(tol) if stages is None else stages
    sol, done = _run_stages(ctx.pp.fun, ctx.pp.fun_jac, ctx.bc_d(d_target), st.x, y, st.k,
                            stages, max_nodes, verbose)
    ok = len(done) == len(stages)
    msg = str(sol.message)
    if not ok and done:
        msg = f"{msg} (after the tolerance {done[-1][0]:g})"
    if not ok and check:
        raise SolverError(f"prescribed-d solve failed at d = {d_target:.10g} ({ctx.name} "
                          f"from {st.k:.10g}, tol={tol:g}): {msg} (status {sol.status}, "
                          f"{sol.x.size} nodes)")
    return _finish(ctx, sol, ok, msg, {"d_target": float(d_target), "tol": tol,
                                       "max_nodes": max_nodes, "tol_stages": tuple(stages),
                                       "iterations": sum(int(s.niter) for _, s in done)}, t0)


def _march(ctx: _DContext, path: list, d_to: float, ctl: dict) -> None:
    """Natural continuation in d (prescribed-d solves at the loose ``step_tol``) from
    path[-1] to ``d_to``, appending each solution to path.  Predictor: secant in (state, k)
    through the last two prescribed-d solutions, on the last mesh.  A failed step is halved
    (down to ``min_step``), a successful one grows by 1.5 (up to ``max_step``)."""
    def d_of(r):
        return r.settings.get("d_target", r.d)

    step = math.copysign(ctl["step"], d_to - d_of(path[-1]))
    while d_of(path[-1]) != d_to:
        d_cur = d_of(path[-1])
        nxt = d_to if abs(d_to - d_cur) <= abs(step) * (1 + 1e-9) else d_cur + step
        st = ctx.state_of(path[-1])
        if len(path) >= 2 and "d_target" in path[-2].settings and "d_target" in path[-1].settings:
            prev = path[-2]
            sp = ctx.state_of(prev)
            yp = prev.sol.full.sol(st.x)[:NY + 1]
            c = (nxt - d_cur) / (d_cur - d_of(prev))
            st = _State(st.x, st.y + c * (st.y - yp), st.k + c * (st.k - sp.k))
        try:
            res = _solve_d(ctx, nxt, st, ctl["step_tol"], ctl["step_max_nodes"], ctl["verbose"])
        except SolverError as err:
            step /= 2
            if abs(step) < ctl["min_step"]:
                raise SolverError(f"continuation in d stalled at d = {d_cur:.10g} "
                                  f"(step {2 * step:g}): {err}") from None
            continue
        path.append(res)
        step = math.copysign(min(abs(step) * 1.5, ctl["max_step"]), step)
    ctl["step"] = abs(step)


def _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method, step_tol,
             step_max_nodes, kw):
    """Resolve the scene and parameters, build the context and the start of the path (a
    solve_el result at k0, or the given ELResult)."""
    scene = get_scene(scene)
    model = get_model(model)
    p = scene.resolve(dict(params or {}), **kw)
    if isinstance(guess, ELResult):
        p[name] = float(guess.params[name])
        start = guess
    else:
        if k0 is not None:
            p[name] = float(k0)
        start = None
    scene.check_intrinsic(p)
    model.check(scene, p)
    ctx = _DContext(scene, model, p, name, pole_offset, pole_method)
    if start is None:
        start = solve_el(scene, model, p, guess=guess, tol=step_tol, max_nodes=step_max_nodes,
                         pole_offset=pole_offset, pole_method=pole_method)
    return ctx, start


def continue_el_in_d(scene, model, params: Mapping[str, float] | None = None,
                     d_values: Sequence[float] = (), *, name: str = "k", k0: float | None = None,
                     guess=None, tol: float = 1e-10, max_nodes: int = 200000,
                     pole_offset: float | Sequence[float] | None = None,
                     pole_method: str = "series", step: float = 0.05, max_step: float = 0.1,
                     min_step: float = 1e-4, step_tol: float = 1e-6, step_max_nodes: int = 40000,
                     verbose: int = 0, return_path: bool = False, **kw):
    """Euler-Lagrange solutions at prescribed posterior displacements ``d``, with the scene
    parameter ``name`` (default ``k``) found: continuation in d, which goes round folds of
    ``k(d)``.

    Starts from ``guess`` if it is an :class:`ELResult` (any k), else from
    :func:`solve_el` at ``k0`` (default ``params[name]``; ``guess`` then is solve_el's
    guess); marches through ``d_values`` in the given order (natural continuation in d
    with a secant predictor, at the loose ``step_tol``/``step_max_nodes``; steps from
    ``step``, x1.5 on success up to ``max_step``, halved on failure down to ``min_step``)
    and solves each ``d_values[i]`` with ``tol`` (staged 1e-6, 1e-8, tol as solve_el).

    Returns the list of :class:`ELResult`, one per d value: ``params[name]`` is the
    parameter found, ``d`` the displacement from the quadrature of the solution (as
    solve_el), ``settings["d_target"]`` the prescribed one and ``settings["d_carried"]``
    the one of the carried component (the two differ by the collocation error, ~tol).
    With ``return_path`` also the loose-tolerance path (list of ELResult).
    """
    ctx, start = _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method,
                          step_tol, step_max_nodes, kw)
    ctl = dict(step=step, max_step=max_step, min_step=min_step, step_tol=step_tol,
               step_max_nodes=step_max_nodes, verbose=verbose)
    path, out = [start], []
    for dv in d_values:
        _march(ctx, path, float(dv), ctl)
        out.append(_solve_d(ctx, float(dv), ctx.state_of(path[-1]), tol, max_nodes, verbose))
    return (out, path) if return_path else out
