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
from .contacttrace import contact_solution

__all__ = ["solve_with_contact"]


def solve_with_contact(sc, md, p, n, mesh, spec, param, start, given, throw,
                       error_estimate: bool = True) -> Solution:
    """solve(contact=...): the end of a trace with contact in ``param`` from ``start``;
    with ``error_estimate`` the same on n/2 intervals, whose difference is the error
    bar (method ``"contact-2"``: no order of convergence assumed, the contact sets of the
    two meshes need not match node for node)."""
    t0 = time.perf_counter()
    sol = _contact_run(sc, md, p, n, mesh, spec, param, start, given)
    coarse = None
    if error_estimate and (n // 2) % 2 == 0 and n // 2 >= 16:
        try:
            coarse = _contact_run(sc, md, p, n // 2, mesh, spec, param, start, given)
        except (InputError, SolverError) as exc:  # n/2 does not resolve the scene, or
            sol.message += f"; the n = {n // 2} mesh for the error bar: {exc}"  # fails
    if coarse is not None:
        dE, dd = abs(sol.energy - coarse.energy), abs(sol.d - coarse.d)
        sol.error = ErrorEstimate(method="contact-2", energy=dE, d=dd, energy_mesh=dE,
                                  d_mesh=dd, levels=((n, sol.energy, sol.d),
                                                     (n // 2, coarse.energy, coarse.d)))
        sol.message = sol.message.replace("no error bar", f"error bar: the difference from n = {n // 2}")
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
