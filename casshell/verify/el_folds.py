"""Folds and coexisting equilibria from the Euler-Lagrange equations
(:mod:`casshell.verify.bvp`), on the continuation in d of :mod:`casshell.verify.el_prescribed_d`:
:func:`el_fold` (the extended system of a fold solved directly, or the vertex of k(d) as a
check) with its result :class:`ELFold`, and :func:`el_equilibria_at` (the equilibria at a
given parameter value along one branch) with its result :class:`ELEquilibrium`."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError, SolverError
from .el_prescribed_d import (_d_setup, _DContext, _finish, _march, _run_stages, _solve_d,
                              _stages, _State)
from .el_result import ELResult
from .el_solve import solve_el
from .el_system import NY

__all__ = ["ELFold", "ELEquilibrium", "el_fold", "el_equilibria_at"]


# ---------------------------------------------------------------------------- folds
@dataclass
class ELFold:
    """A fold (turning point) of the parameter ``name`` along a branch, from the
    Euler-Lagrange equations.  ``value``: the parameter at the fold (e.g. k), ``d`` and
    ``energy`` there (quadrature of the solution, as solve_el); ``error_value``,
    ``error_d``, ``error_energy``: error estimates (see :func:`el_fold`; their parts in
    ``error_parts``); ``result``: the ELResult at the fold; ``d_carried``: d from the
    carried z component (differs from ``d`` by the collocation error)."""

    value: float
    d: float
    energy: float
    error_value: float
    error_d: float
    error_energy: float
    method: str
    result: ELResult = field(repr=False)
    d_carried: float = math.nan
    error_parts: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    seconds: float = 0.0


def _fold_solve(ctx: _DContext, st: _State, tol, max_nodes, verbose, stages):
    """The extended (fold) system from state st (10 rows: y, y1), k unknown.  Returns the
    ELResult of each successful stage."""
    t0 = time.perf_counter()
    sol, done = _run_stages(ctx.ppf.fun, ctx.ppf.fun_jac, ctx.bc_fold, st.x, st.y, st.k, stages,
                            max_nodes, verbose)
    if len(done) != len(stages):
        msg = str(sol.message)
        raise SolverError(f"fold system failed at tol {stages[len(done)]:g} "
                          f"({ctx.name} from {st.k:.10g}): {msg} (status {sol.status}, "
                          f"{sol.x.size} nodes)")
    # postprocess the last two stages only (the last one and the error estimate)
    return [_finish(ctx, s, True, str(s.message),
                    {"tol": q, "max_nodes": max_nodes, "fold": True,
                     "iterations": int(s.niter)}, t0) for q, s in done[-2:]]


def el_fold(scene, model, params: Mapping[str, float] | None = None,
            d_guess: float | Sequence[float] = 1.0, *, name: str = "k", k0: float | None = None,
            guess=None, tol: float = 1e-10, method: str = "extended", h: float | None = None,
            error: bool = True, max_nodes: int = 200000,
            pole_offset: float | Sequence[float] | None = None, pole_method: str = "series",
            step: float = 0.05, max_step: float = 0.1, step_tol: float = 1e-6,
            step_max_nodes: int = 40000, verbose: int = 0, **kw) -> ELFold:
    """Locate the fold of ``name`` (k) along the branch near ``d_guess`` (a number, or a
    bracket ``(d_lo, d_hi)`` that must contain the fold), from the Euler-Lagrange equations.

    The branch is reached by continuation in d (:func:`continue_el_in_d`, from ``guess``
    or from solve_el at ``k0``).  ``method``:

    * ``"extended"`` (default): the fold is solved for directly, as a regular solution of
      the extended system ``F(y; k) = 0``, ``F_y(y; k) y1 = 0`` (the linearisation at
      fixed k has a null vector at a fold; ``y1`` normalised by ``zeta1(b) = -1``), with k
      unknown; the initial null vector is the secant ``(y(d + h) - y(d - h)) / 2h`` of two
      prescribed-d solutions.  At a quadratic fold this system is nonsingular, so k and d
      are obtained to the collocation accuracy (~tol), with no loss from the flatness of
      k(d) (an extremum search on samples of k(d) with errors dk locates d only to
      ~sqrt(dk/|k''|) by golden section, ~dk/(|k''| h) plus the fit's truncation by a
      fitted vertex at spacing h).
    * ``"vertex"``: the extremum of k(d) from prescribed-d solves (5 points, spacing h,
      quartic interpolant), re-centred and repeated with spacing h/2: a check with no
      null vector.

    Error estimate: ``extended``: the larger of the change between the last two tolerance
    stages (10 tol -> tol, each from the previous mesh; always) and, with ``error=True``,
    the change when the pole offset is doubled (a second fold solve); ``vertex``: the change
    between the two spacings.  The parts are in ``error_parts``.  Measured for the Volvox
    S-curves at tol 1e-10: tolerance part <= 5e-13, pole-offset part <= 4e-10 (k) and
    3e-10 (d); tol 1e-8 gives the same folds to 3e-12.
    """
    t0 = time.perf_counter()
    if method not in ("extended", "vertex"):
        raise InputError(f"method must be 'extended' or 'vertex', not {method!r}")
    if h is None:
        h = 1e-2 if method == "extended" else 2e-3
    bracket = None
    if np.ndim(d_guess) == 1:
        bracket = tuple(sorted(float(v) for v in d_guess))
        if len(bracket) != 2:
            raise InputError("d_guess must be a number or a bracket (d_lo, d_hi)")
        d_c = 0.5 * (bracket[0] + bracket[1])
    else:
        d_c = float(d_guess)
    ctx, start = _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method,
                          step_tol, step_max_nodes, kw)
    ctl = dict(step=step, max_step=max_step, min_step=1e-4, step_tol=step_tol,
               step_max_nodes=step_max_nodes, verbose=verbose)
    path = [start]
    if method == "vertex":
        fold = _vertex(ctx, path, d_c, h, tol, max_nodes, ctl)
    else:
        # secant null vector from two loose prescribed-d solutions about d_c
        d_lo, d_hi = d_c - h, d_c + h
        first, second = (d_lo, d_hi) if abs(d_lo - start.d) < abs(d_hi - start.d) else (d_hi, d_lo)
        _march(ctx, path, first, ctl)
        r1 = path[-1]
        _march(ctx, path, d_c, ctl)
        rc = path[-1]
        _march(ctx, path, second, ctl)
        r2 = path[-1]
        sc = ctx.state_of(rc)
        y1s = [r.sol.full.sol(sc.x)[:NY + 1] for r in (r1, r2)]
        dd = r2.settings["d_target"] - r1.settings["d_target"]
        y1 = (y1s[1] - y1s[0]) / dd
        y1 = y1 / -y1[NY, -1]
        st = _State(sc.x, np.vstack([sc.y, y1]), sc.k)
        stages = _stages(tol, (10 * tol,))
        res = _fold_solve(ctx, st, tol, max_nodes, verbose, stages)
        best = res[-1]
        parts = {}
        if len(res) >= 2:
            prev = res[-2]
            parts["tol"] = {"value": abs(best.params[name] - prev.params[name]),
                            "d": abs(best.d - prev.d), "energy": abs(best.energy - prev.energy),
                            "from_tol": prev.settings["tol"]}
        if error:
            offs2 = tuple(2 * o for o in ctx.ends.offs)
            ctx2 = ctx.with_offset(offs2)
            st2 = _inner_state(ctx2, best)
            alt = _fold_solve(ctx2, st2, tol, max_nodes, verbose, _stages(tol))[-1]
            parts["pole_offset"] = {"value": abs(alt.params[name] - best.params[name]),
                                    "d": abs(alt.d - best.d),
                                    "energy": abs(alt.energy - best.energy),
                                    "pole_offset": offs2}
        err = {q: max([p_[q] for p_ in parts.values()], default=math.nan)
               for q in ("value", "d", "energy")}
        fold = ELFold(value=float(best.params[name]), d=best.d, energy=best.energy,
                      error_value=err["value"], error_d=err["d"], error_energy=err["energy"],
                      method="extended", result=best, d_carried=best.settings["d_carried"],
                      error_parts=parts,
                      settings={"tol": tol, "h": h, "pole_method": pole_method,
                                "pole_offset": best.settings["pole_offset"],
                                "tol_stages": tuple(stages), "nodes": best.nodes})
    if bracket is not None and not bracket[0] <= fold.d <= bracket[1]:
        raise SolverError(f"the fold found at d = {fold.d:.10g} ({name} = {fold.value:.10g}) "
                          f"is outside the bracket {bracket}")
    fold.seconds = time.perf_counter() - t0
    return fold


def _inner_state(ctx2: _DContext, res: ELResult) -> _State:
    """The state of a prescribed-d or fold result for the ends of ctx2 (inside the
    result's own interval): its interpolant at its nodes there and at the new ends, with
    the carried component re-referenced to the new a (and a fold's null vector
    re-normalised)."""
    full = res.sol.full
    a, b = ctx2.ends.a, ctx2.ends.b
    if a < full.x[0] or b > full.x[-1]:
        raise InputError("the new computational interval must lie inside the old one")
    x = full.x[(full.x - a > 1e-9) & (b - full.x > 1e-9)]
    x = np.concatenate([[a], x, [b]])
    y = full.sol(x)
    y[NY] = y[NY] - y[NY][0]
    if y.shape[0] > NY + 1:
        j = NY + 1 + NY
        y[j] = y[j] - y[j][0]
        y[NY + 1:] = y[NY + 1:] / -y[j][-1]
    return _State(x, y, float(full.p[0]))


def _vertex(ctx, path, d_c, h, tol, max_nodes, ctl) -> ELFold:
    """Extremum of k(d): quartic through 5 prescribed-d solves at d_c + h (-2..2), vertex,
    then again about the vertex with h/2."""
    name = ctx.name
    fits = []
    centre = d_c
    for hh in (h, h / 2):
        ds = centre + hh * np.arange(-2, 3)
        order = ds if abs(ds[0] - path[-1].settings.get("d_target", path[-1].d)) <= \
            abs(ds[-1] - path[-1].settings.get("d_target", path[-1].d)) else ds[::-1]
        sols = {}
        for dv in order:
            _march(ctx, path, float(dv), ctl)
            sols[float(dv)] = _solve_d(ctx, float(dv), ctx.state_of(path[-1]), tol, max_nodes,
                                       ctl["verbose"])
        ks = np.array([sols[float(dv)].params[name] for dv in ds])
        xi = (ds - centre) / hh
        c = np.polyfit(xi, ks, 4)
        r = np.roots(np.polyder(c))
        r = r[np.abs(r.imag) < 1e-12].real
        if r.size == 0:
            raise SolverError(f"no extremum of {name}(d) near d = {centre:g}")
        v = r[np.argmin(np.abs(r))]
        fits.append((centre + hh * v, float(np.polyval(c, v)), sols))
        centre = centre + hh * v
    dv, kv, sols = fits[-1]
    # the ELResult at the vertex
    _march(ctx, path, float(dv), ctl)
    res = _solve_d(ctx, float(dv), ctx.state_of(path[-1]), tol, max_nodes, ctl["verbose"])
    parts = {"spacing": {"value": abs(fits[1][1] - fits[0][1]), "d": abs(fits[1][0] - fits[0][0]),
                         "h": (h, h / 2)}}
    return ELFold(value=kv, d=float(dv), energy=res.energy, error_value=parts["spacing"]["value"],
                  error_d=parts["spacing"]["d"], error_energy=math.nan, method="vertex",
                  result=res, d_carried=res.settings["d_carried"], error_parts=parts,
                  settings={"tol": tol, "h": h, "k_at_vertex_solve": res.params[name],
                            "pole_method": ctx.ends.method})


# ---------------------------------------------------------------------------- coexisting equilibria
@dataclass
class ELEquilibrium:
    """An Euler-Lagrange equilibrium at a given parameter value on a multivalued branch.

    ``value`` (k), ``d``, ``energy``: of ``result`` (a :func:`solve_el` result at that k);
    ``dk_dd``: the slope of the branch there, from prescribed-d solves at ``d +- h``.  Where
    the branch starts stable (the undeformed side) and has simple folds, the number of
    unstable directions changes by one at each fold, so on an S-curve ``dk_dd > 0`` marks
    the stable parts and ``dk_dd < 0`` the unstable middle (an inference from the branch,
    not a second-variation computation).  ``error_d``, ``error_energy``: estimates (see
    :func:`el_equilibria_at`), their parts in ``error_parts``."""

    value: float
    d: float
    energy: float
    dk_dd: float
    error_d: float
    error_energy: float
    d_guess: float
    result: ELResult = field(repr=False)
    error_parts: dict = field(default_factory=dict)
    seconds: float = 0.0


def el_equilibria_at(scene, model, params: Mapping[str, float] | None = None,
                     value: float = 5.0, d_guesses: Sequence[float] = (), *, name: str = "k",
                     k0: float | None = None, guess=None, tol: float = 1e-10,
                     error: bool = True, h: float = 1e-3, max_nodes: int = 200000,
                     pole_offset: float | Sequence[float] | None = None,
                     pole_method: str = "series", step: float = 0.05, max_step: float = 0.1,
                     step_tol: float = 1e-6, step_max_nodes: int = 40000, verbose: int = 0,
                     **kw) -> list[ELEquilibrium]:
    """The equilibria at ``name = value`` (k) near each of ``d_guesses``, along one branch.

    The branch is followed by continuation in d (:func:`continue_el_in_d`, from ``guess`` or
    from solve_el at ``k0``; through the guesses in the given order); at each guess the
    prescribed-d solution (whose k differs from ``value``) is the guess of
    :func:`solve_el` at ``name = value`` (d released, k fixed).  A solution that lands
    nearer another guess than its own raises :class:`SolverError`.

    Error estimate (``error=True``): the larger of the change from ``10 tol`` to ``tol``
    (two solve_el runs from the same guess, each refining from its initial mesh) and the
    change when the pole offset is doubled.
    """
    ctx, start = _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method,
                          step_tol, step_max_nodes, kw)
    ctl = dict(step=step, max_step=max_step, min_step=1e-4, step_tol=step_tol,
               step_max_nodes=step_max_nodes, verbose=verbose)
    guesses = [float(v) for v in d_guesses]
    pk = {**ctx.p, name: float(value)}
    skw = dict(max_nodes=max_nodes, pole_offset=pole_offset, pole_method=pole_method,
               verbose=verbose)
    path, out = [start], []
    for i, dg in enumerate(guesses):
        t1 = time.perf_counter()
        _march(ctx, path, dg, ctl)
        rg = path[-1]
        res = solve_el(ctx.scene, ctx.model, pk, guess=rg, tol=tol, **skw)
        others = [abs(res.d - g) for j, g in enumerate(guesses) if j != i]
        if others and abs(res.d - dg) >= min(others):
            raise SolverError(f"the solve at {name} = {value:g} from d = {dg:g} converged to "
                              f"d = {res.d:.10g}, nearer another guess")
        st = ctx.state_of(res)
        kp, km = (_solve_d(ctx, res.d + sgn * h, st, tol, max_nodes, verbose).params[name]
                  for sgn in (1, -1))
        parts = {}
        if error:
            loose = solve_el(ctx.scene, ctx.model, pk, guess=rg, tol=10 * tol, **skw)
            parts["tol"] = {"d": abs(loose.d - res.d), "energy": abs(loose.energy - res.energy),
                            "from_tol": 10 * tol}
            offs2 = tuple(2 * o for o in ctx.ends.offs)
            alt = solve_el(ctx.scene, ctx.model, pk, guess=res, tol=tol,
                           **{**skw, "pole_offset": offs2})
            parts["pole_offset"] = {"d": abs(alt.d - res.d), "energy": abs(alt.energy - res.energy),
                                    "pole_offset": offs2}
        out.append(ELEquilibrium(
            value=float(value), d=res.d, energy=res.energy, dk_dd=float((kp - km) / (2 * h)),
            error_d=max([q["d"] for q in parts.values()], default=math.nan),
            error_energy=max([q["energy"] for q in parts.values()], default=math.nan),
            d_guess=dg, result=res, error_parts=parts, seconds=time.perf_counter() - t1))
    return out
