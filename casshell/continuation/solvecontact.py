"""A solve with contact: the end of a continuation with contact from the undeformed
shape (:func:`casshell.solve` with ``contact=``; the solvers' contact-free
:func:`casshell.solvers.cascade.solve` takes it as its ``_with_contact`` callable)."""
from __future__ import annotations

import math
import time

import numpy as np

from ..errors import InputError, SolverError
from ..results import ErrorEstimate, Solution
from . import trace as _tracing
from .analysis import contact_bar
from .contactlevels import nested_meshes
from .contacttrace import contact_solution

__all__ = ["solve_with_contact"]


def solve_with_contact(sc, md, p, n, mesh, spec, param, start, given, throw,
                       error_estimate: bool = True) -> Solution:
    """solve(contact=...): the end of a trace with contact in ``param`` from ``start``;
    with ``error_estimate`` the same on n/2 and n/4 intervals, and the error bar the
    larger of the two differences, n against n/2 and n/2 against n/4 (method
    ``"contact-3"``; ``"contact-2"``, the first alone, where n/4 is too coarse or fails).
    No order of convergence is assumed: the nodes that carry the contact forces change
    with the mesh, so the differences shrink irregularly (Volvox classical, w = 0.8,
    k = 8: d on n = 200 lies within 4.5e-5 of n = 400's, both about 3e-4 from
    n = 1600's), and one difference alone can be small by chance."""
    t0 = time.perf_counter()
    sol = _contact_run(sc, md, p, n, mesh, spec, param, start, given)
    coarse = []
    if error_estimate:
        for m in nested_meshes(n, 2):
            try:
                coarse.append(_contact_run(sc, md, p, m, mesh, spec, param, start, given))
            except InputError:  # m does not resolve the scene
                if coarse:
                    sol.message += f"; n = {m} is too coarse for the scene: the bar from n = {n // 2} alone"
                else:
                    sol.message += f"; n = {m} is too coarse for the scene: no error bar"
                break
            except SolverError as exc:
                sol.message += f"; the n = {m} mesh for the error bar: {exc}"
                break
    if coarse:
        vals = [(n, sol.energy, sol.d)] + [(c.n, c.energy, c.d) for c in coarse]
        dE, dd = contact_bar([v[1] for v in vals]), contact_bar([v[2] for v in vals])
        sol.error = ErrorEstimate(method=f"contact-{len(vals)}", energy=dE, d=dd,
                                  energy_mesh=dE, d_mesh=dd, levels=tuple(vals))
        which = " and ".join(f"n = {v[0]}" for v in vals[1:])
        sol.message = sol.message.replace(
            "no error bar", "error bar: the larger difference between consecutive meshes of "
            f"n = {n}, {which}" if len(vals) > 2 else f"error bar: the difference from {which}")
    sol.seconds = time.perf_counter() - t0
    if throw and not sol.converged:
        raise SolverError(f"{sc.name}/{md.name}: {sol.message}")
    return sol


def _contact_run(sc, md, p, n, mesh, spec, param, start, given) -> Solution:
    if param not in sc.names:
        raise InputError(f"contact_param {param!r} is not a parameter of scene {sc.name!r}")
    if isinstance(start, bool) or not (isinstance(start, (int, float)) and math.isfinite(start)):
        raise InputError(f"contact_start={start!r} must be a finite number")
    target = float(p[param])
    others = {k: v for k, v in given.items() if sc.aliases.get(k, (k,))[0] != param}
    t0 = time.perf_counter()
    margin = 1e-3  # (the traces' default) but short of an admissible target's |eta|
    if md.eta_limit is not None:
        eta = float(np.max(np.abs(sc.eta(sc.sample(p), p))))
        margin = min(margin, 0.5 * (md.eta_limit - eta))
    if target == start:
        br = _tracing.trace(sc, md, param, float(start), float(start) + 1e-9, n=n, params=others,
                   levels=1, contact=spec, progress=False, mesh=mesh, constriction_margin=margin)
        index = 0
    else:
        br = _tracing.trace(sc, md, param, float(start), target, n=n, params=others, levels=1,
                   contact=spec, progress=False, mesh=mesh, constriction_margin=margin)
        index = -1
    if index == -1 and not (br.complete and abs(br.points[-1].value - target) <= 1e-9 * max(1.0, abs(target))):
        msg = (f"{sc.name}/{md.name}: the continuation with contact from {param} = {start:g} "
               f"did not reach {param} = {target:g}: {br.stopped}")
        raise SolverError(msg)
    sol = contact_solution(br, index)
    if br.folds:  # what the continuation saw of other equilibria on the way
        at = ", ".join(f"{f.value:.6g}" for f in br.folds)
        sol.message += (f"; the branch with contact folds at {param} = {at} on the way: several "
                        f"equilibria coexist between its folds, and this is the one the "
                        f"continuation from {param} = {start:g} reaches first (the branch: "
                        f"casshell.trace(..., contact=True); equilibria of other branches: "
                        f"casshell.equilibria, contact-free)")
    sol.seconds = time.perf_counter() - t0
    return sol
