"""One equilibrium solve: validate, mesh, minimise, post-process, extrapolate.

The solve runs on three nested meshes, n/4, n/2 and n intervals (every other node of
the next): Newton's method on the KKT equations from the undeformed shape on n/4
(:func:`casshell.solvers.homotopy.homotopy`; the result must be a minimum), then Newton
on n/2 and on n from the interpolated coarser solution; IPOPT takes over wherever
Newton's result is not accepted (:func:`casshell.solvers.newton.accept`).

The three levels give the reported values and their error bars
(:mod:`casshell.solvers.extrapolation`): the three-level (Romberg) extrapolation of
energy and d, with the plain second-order values on n kept as ``energy_mesh`` and
``d_mesh``.  In the large-bending model the weak singularity at the poles (rt ~
s^lambda, lambda = 0.908 at the posterior pole) would leave an O(h^(2 lambda)) ~
O(h^1.82) term; the default mesh is graded at the poles
(:class:`casshell.discrete.mesh.MeshSpec`) so that it does not (benchmarks/accuracy.py).

A solve with contact is a continuation (a trace with contact from the undeformed
shape), a layer above this one: :func:`solve` runs it through its ``_with_contact``
callable, which :func:`casshell.solve` supplies
(:func:`casshell.continuation.solvecontact.solve_with_contact`; casshell._layers).
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..discrete.boxscheme import get_discretisation
from ..discrete.mesh import MAX_N, MeshSpec, check_resolution, coarsen, make_mesh
from ..discrete.nlp import ipopt_nlp
from ..discrete.quantities import State, evaluate_state, light_state
from ..errors import CasshellWarning, InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options, split_keywords, with_params
from ..problem.contact import contact_spec
from ..problem.models import EnergyModel, get_model
from ..problem.scene import Scene
from ..problem.scenes import get_scene
from ..results import Reason, Solution, Solver, Status, versions
from .extrapolation import SAME_BRANCH_TOL, Level, estimate
from .homotopy import homotopy
from .newton import (FLOOR_FACTOR, MAX_TURN, RESIDUAL_TOL, STATIONARITY_TOL, Acceptance,
                     FixedProblem, accept, turning)

__all__ = ["solve", "DEFAULT_N", "MAX_N", "SOLVERS", "check_n", "run_level", "Run"]

DEFAULT_N = 400

#: the option keywords of :func:`solve` (``options=`` takes them as a mapping) and defaults
_SOLVE_OPTIONS = {"mesh": MeshSpec(), "error_estimate": True, "solver": "newton", "ipopt": None,
                  "throw": False, "contact_param": "k", "contact_start": 0.0}
SOLVERS = ("newton", "ipopt")
_IPOPT_DONE = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def check_n(n) -> int:
    """A valid mesh size (an even integer, 16 <= n <= MAX_N), else InputError: checked
    before anything is allocated (docs/model.md, "Limits")."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise InputError(f"mesh size n={n!r} must be an integer")
    n = int(n)
    if n > MAX_N:
        digits = str(n) if n < 10**12 else f"{str(n)[0]}.{str(n)[1:3]}e+{len(str(n)) - 1}"
        raise InputError(f"mesh size n={digits} is above the largest casshell solves, "
                         f"n <= {MAX_N} (a solve there peaks at about 1.4 GiB)")
    if n < 16 or n % 2:
        raise InputError(f"mesh size n={n} must be an even integer >= 16")
    return n


def check_solver(solver: str) -> str:
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {', '.join(SOLVERS)}, not {solver!r}")
    return solver


@dataclass
class Run:
    """One solve on one mesh: the solution, its multipliers, the solver's outcome, the
    acceptance of casshell's KKT check, the cost and the reported quantities."""

    nodes: np.ndarray
    x: np.ndarray
    lam: np.ndarray
    status: Status
    acceptance: Acceptance
    iterations: int
    seconds: float
    state: State | None
    quarter: "Run | None" = None

    @property
    def ok(self) -> bool:
        return self.acceptance.ok

    def level(self, disc) -> Level:
        return Level(len(self.nodes) - 1, self.state.energy, self.state.d, disc.split(self.x).psit)


def _guess_on(disc, nodes, guess) -> np.ndarray:
    """Initial point on ``nodes`` from a previous Solution (interpolated) or the undeformed shape."""
    if guess is None:
        return disc.initial_guess(nodes)
    x = disc.layout.join(np.interp(nodes, guess.s, guess.rt), np.interp(nodes, guess.s, guess.psit),
                         np.interp(0.5 * (nodes[1:] + nodes[:-1]), guess.sm, guess.fs))
    return x


def _reason(acc: Acceptance) -> Reason:
    if not acc.ok:
        return Reason.NOT_CONVERGED
    return Reason.ROUNDING_FLOOR if acc.at_floor else Reason.CONVERGED


def run_level(scene: Scene, model: EnergyModel, p: Mapping[str, float], nodes: np.ndarray,
              x0, lam0=None, *, solver: str = "newton", ipopt: Mapping | None = None,
              quantities: bool | str = True, contact: bool = True,
              cold_newton: bool = False) -> Run:
    """Solve on ``nodes``: Newton from (x0, lam0) when both are given, Newton from the
    undeformed shape with ``cold_newton`` (and no x0), IPOPT otherwise or if Newton's
    result is not accepted; then (``quantities``) E, d, strains and the contact check
    (``"light"``: E and d alone, from Newton's cell energies, where Newton converged)."""
    disc = get_discretisation(scene, model, len(nodes) - 1)
    pvec = scene.vector(p)
    refined = None
    if solver == "newton":
        if lam0 is not None and x0 is not None:
            refined = FixedProblem(disc, nodes, pvec).solve(x0, lam0)
        elif cold_newton and x0 is None:
            refined = homotopy(disc, nodes, pvec)
    if refined is not None and refined.acceptance.ok:
        x, lam, acc = refined.x, refined.lam, refined.acceptance
        status = Status(Solver.NEWTON, _reason(acc))
        iterations, seconds = refined.iterations, refined.seconds
    else:  # no Newton step, or its result fails the stationarity check: IPOPT
        x, _, lam, stats, seconds = ipopt_nlp(disc).solve(nodes, pvec, x0=x0, options=ipopt)
        if refined is not None:
            seconds += refined.seconds
        detail = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", -1))
        finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(lam)))
        if not finite:
            acc = Acceptance(False, np.inf, np.inf)
        else:
            done = bool(stats.get("success", False)) and detail in _IPOPT_DONE

            def floor():
                prob = FixedProblem(disc, nodes, pvec)
                return prob.floor(prob.z_from(x, lam))

            acc = accept(*ipopt_nlp(disc).stationarity(nodes, pvec, x, lam), floor=floor if done else None,
                         turn=turning(disc.split(x).psit))
            if not done:
                acc = Acceptance(False, acc.stationarity, acc.residual, turning=acc.turning)
        status = Status(Solver.IPOPT, _reason(acc), detail)
    if quantities == "light" and refined is not None and acc.ok and status.solver is Solver.NEWTON:
        state = light_state(disc, nodes, pvec, x, refined.energies)
    else:
        state = evaluate_state(disc, nodes, pvec, x, contact) if quantities else None
    return Run(nodes, x, lam, status, acc, iterations, seconds, state)


def _solve_coarse(sc, md, p, coarse, guess, solver, ipopt) -> Run:
    """The coarse solve of the error estimate.  With Newton and no guess, the mesh of
    n/4 intervals is solved first (:func:`homotopy`; IPOPT if that fails and n/4
    resolves the steps) and Newton refines to n/2; IPOPT on n/2 if anything fails.  A
    converged n/4 solution on a mesh that resolves the steps is kept (``quarter``) for
    the three-level extrapolation; an unresolved one is only a start."""
    n2 = len(coarse) - 1
    if solver == "newton" and guess is None and n2 % 2 == 0 and n2 // 2 >= 16:
        rc = _cascade_start(sc, md, p, coarse, ipopt)
        if rc is not None and rc.ok:
            return rc
    disc_c = get_discretisation(sc, md, n2)
    return run_level(sc, md, p, coarse, _guess_on(disc_c, coarse, guess), solver=solver,
                     ipopt=ipopt, contact=False)


def _cascade_start(sc, md, p, coarse, ipopt) -> Run | None:
    """n/4 from the undeformed shape, then Newton on n/2 from it; None if n/4 fails."""
    quarter = coarsen(coarse)
    try:  # an unresolved n/4 still gives a start, but no extrapolation level
        check_resolution(sc, p, quarter)
        resolved = True
    except InputError:
        resolved = False
    disc_q = get_discretisation(sc, md, len(quarter) - 1)
    pvec = sc.vector(p)
    hom = homotopy(disc_q, quarter, pvec)
    if hom is not None:
        rq = Run(quarter, hom.x, hom.lam, Status(Solver.NEWTON, _reason(hom.acceptance)),
                 hom.acceptance, hom.iterations, hom.seconds,
                 light_state(disc_q, quarter, pvec, hom.x, hom.energies))
    elif resolved:
        rq = run_level(sc, md, p, quarter, disc_q.initial_guess(quarter), solver="ipopt",
                       ipopt=ipopt, contact=False)
    else:
        return None
    if not rq.ok:
        return None
    disc_c = get_discretisation(sc, md, len(coarse) - 1)
    x0 = disc_q.layout.resample(rq.x, quarter, disc_c.layout, coarse)
    rc = run_level(sc, md, p, coarse, x0, disc_q.layout.resample_multipliers(rq.lam, quarter, coarse),
                   ipopt=ipopt, quantities="light")
    rc.iterations += rq.iterations
    rc.seconds += rq.seconds
    rc.quarter = rq if resolved else None
    return rc


def _equilibria(sc, md, p, rf: Run, rc: Run | None, err, disc) -> tuple[int, tuple, str]:
    """The stability of the finest solution (negative eigenvalues of its reduced
    Hessian; -1 if not converged or undetermined), the other equilibria the nested
    solves met (coarse levels on another equilibrium: their mesh values), and what to
    tell the user when there are several (or the solution is not a minimum)."""
    if not rf.ok:
        return -1, (), ""
    nneg = FixedProblem(disc, rf.nodes, sc.vector(p)).negative_curvature(rf.x, rf.lam)
    others = []
    for run, gap in ((rc, err.shape_gap), (rc.quarter if rc is not None else None,
                                           err.quarter_shape_gap)):
        if run is not None and run.ok and run.state is not None and gap > SAME_BRANCH_TOL:
            others.append({"n": len(run.nodes) - 1, "energy": run.state.energy,
                           "d": run.state.d, "lower_energy": run.state.energy < rf.state.energy})
    if not others and nneg <= 0:
        return nneg, (), ""
    what = ("a minimum (stable)" if nneg == 0 else
            f"unstable ({nneg} negative eigenvalue{'s' if nneg > 1 else ''} of the reduced "
            f"Hessian)" if nneg > 0 else "of undetermined stability")
    parts = [f"several equilibria exist here: this one (d = {rf.state.d:.6g}, E = "
             f"{rf.state.energy:.6g} on n={len(rf.nodes) - 1}) is {what}"]
    for o in others:
        parts.append(f"the n={o['n']} mesh found another, d = {o['d']:.6g}, E = {o['energy']:.6g}"
                     + (" (lower energy)" if o["lower_energy"] else ""))
    parts.append("trace() finds the others and their stability")
    return nneg, tuple(others), "; ".join(parts)


def _unresolved(acc: Acceptance, run: Run, disc) -> str:
    """Why a state that turns too fast was refused, and where."""
    if not acc.unresolved:
        return ""
    psit = disc.split(run.x).psit
    with np.errstate(invalid="ignore"):
        i = int(np.nanargmax(np.abs(np.diff(psit)))) if np.any(np.isfinite(psit)) else 0
    return (f"; the tangent angle turns by {acc.turning:.3g} rad within one interval (at "
            f"s = {run.nodes[i]:.4g}; at most {MAX_TURN:g} rad): not a resolved midline "
            f"(a kink, or rounding noise), so not accepted; refine the mesh")


def _join(*parts: str) -> str:
    return "; ".join(p for p in parts if p)


def solve(scene: str | Scene = "volvox", model: str | EnergyModel = DEFAULT_MODEL, *,
          n: int = DEFAULT_N, params: Mapping[str, float] | None = None,
          options: Mapping | None = None, mesh: MeshSpec = MeshSpec(),
          error_estimate: bool = True, guess: Solution | None = None, solver: str = "newton",
          ipopt: Mapping | None = None, throw: bool = False, contact=None,
          contact_param: str = "k", contact_start: float = 0.0, _with_contact=None,
          **kw) -> Solution:
    """Equilibrium of ``scene`` under ``model`` on ``n`` intervals.

    Parameters
    ----------
    scene : str or Scene
        A built-in scene's name or a :class:`~casshell.problem.scene.Scene`.
    model : str or EnergyModel
        ``"large-bending"`` (eq:edensk; the default of every analysis), ``"classical"``
        (eq:edens2) or another model.
    n : int
        Intervals of the finest mesh (even, >= 16; with the error estimate the nested
        meshes n/2 and n/4 are solved too).
    params : mapping, optional
        Scene parameters (``params={"k": 8.5, "w": 0.5}``; as keywords, ``k=8.5``, they
        still work but are deprecated).
    options : mapping, optional
        The option keywords below as one mapping (``{"solver": "ipopt"}``); a keyword
        given both ways with two values is refused.
    mesh : MeshSpec
        Where the nodes go (default: concentrated at the steps, graded at the poles).
    error_estimate : bool
        Solve the nested meshes and report the extrapolated values with error bars
        (default); False: one mesh, the plain second-order values, no error bar.
    guess : Solution, optional
        Start from this solution (interpolated) instead of the undeformed shape.
    solver : {"newton", "ipopt"}
        ``"newton"`` (default): Newton's method on the KKT equations (from the undeformed
        shape by a homotopy on the coarsest mesh, checked to be a minimum, then on the
        finer meshes from the interpolated solutions), IPOPT wherever Newton's result is
        not accepted; ``"ipopt"``: IPOPT on every mesh.
    ipopt : mapping, optional
        IPOPT options, used whenever IPOPT runs (they do not change the solver choice).
    throw : bool
        Raise :class:`~casshell.errors.SolverError` if the solve did not converge
        (default: return it with ``converged=False`` and the reason in ``message``).
    contact : bool or ContactSpec, optional
        The sheet may not pass through itself or the axis (True), or the conditions of a
        :class:`~casshell.problem.contact.ContactSpec`.  The equilibrium is then
        reached by continuation with contact (:func:`casshell.trace`) in
        ``contact_param`` from ``contact_start`` (default k from 0, the undeformed
        shape): the value on n, its error bar the larger of the differences between
        the same on n, n/2 and n/4 (``"contact-3"``); the solution holds the thickness
        and the contact pressure.
        A continuation that does not reach the asked value raises SolverError.
        False: no contact conditions.  None (default): for a closed shell (poles at both
        ends) the contact-free equilibrium is returned if it does not pass through
        itself or the axis, else the solve with contact (the message says why: it
        continues in ``contact_param`` from ``contact_start``, whatever ``guess`` and
        ``solver`` chose, so it may be another equilibrium than the crossing one); if
        that cannot run, the contact-free one with a warning.  Other shells: no
        contact.

    Returns
    -------
    Solution
        ``energy`` (eq:E2) and ``d``: the best estimates (three-level extrapolation
        where the nested solves agree) with error bars in ``error``; the plain values on
        the n mesh in ``energy_mesh``, ``d_mesh``; shape and strains on the n mesh.

    Input is validated before any solve: unknown names, bad values, meshes too coarse
    for the steps and inputs outside the model's domain (``|eta| >= 1`` for the
    large-bending model) raise :class:`~casshell.errors.InputError`.
    """
    sc = get_scene(scene)
    md = get_model(model)
    scene_kw, _ = split_keywords("solve", sc, kw)
    params = with_params("solve", params, scene_kw)
    opts = merged_options("solve", options, dict(
        mesh=mesh, error_estimate=error_estimate, solver=solver, ipopt=ipopt, throw=throw,
        contact_param=contact_param, contact_start=contact_start), _SOLVE_OPTIONS)
    mesh, error_estimate, solver, ipopt, throw, contact_param, contact_start = (
        opts[k] for k in _SOLVE_OPTIONS)
    p = sc.resolve(params)
    n = check_n(n)
    check_solver(solver)
    if not isinstance(mesh, MeshSpec):
        raise InputError("mesh must be a casshell.MeshSpec")
    if guess is not None and not all(hasattr(guess, a) for a in ("s", "rt", "psit", "sm", "fs")):
        raise InputError(f"guess must be a casshell.Solution, not {type(guess).__name__}")
    sc.check_intrinsic(p)
    md.check(sc, p)
    spec = contact_spec(contact)
    if spec is not None:
        if _with_contact is None:
            raise InputError("a solve with contact is a continuation: casshell.solve runs it "
                             "(this contact-free core cannot)")
        return _with_contact(sc, md, p, n, mesh, spec, contact_param, contact_start,
                             dict(params or {}), throw, error_estimate)
    nodes = make_mesh(sc, p, n, mesh)
    coarse = coarsen(nodes) if error_estimate else None
    factor = 2 if error_estimate else 1  # the checked mesh is n/2 with the estimate
    check_resolution(sc, p, coarse if coarse is not None else nodes, factor=factor,
                     remesh=lambda m: make_mesh(sc, p, m, mesh)[::factor])

    disc = get_discretisation(sc, md, n)
    if coarse is not None:  # built outside the timing, like the finest
        get_discretisation(sc, md, n // 2)
        if solver == "newton" and (n // 2) % 2 == 0 and n // 4 >= 16:
            get_discretisation(sc, md, n // 4)
    t0 = time.perf_counter()
    start = lam0 = rc = None
    if coarse is not None:
        rc = _solve_coarse(sc, md, p, coarse, guess, solver, ipopt)
        if rc.ok:
            disc_c = get_discretisation(sc, md, n // 2)
            start = disc_c.layout.resample(rc.x, coarse, disc.layout, nodes)
            if solver == "newton":
                lam0 = disc_c.layout.resample_multipliers(rc.lam, coarse, nodes)
    cold = start is None and guess is None and solver == "newton"
    if start is None and not cold:
        start = _guess_on(disc, nodes, guess)
    rf = run_level(sc, md, p, nodes, start, lam0, solver=solver, ipopt=ipopt, cold_newton=cold)
    total = time.perf_counter() - t0
    sol = _solution(sc, md, p, n, mesh, rf, rc, total, throw,
                    {"solver": solver, "ipopt": dict(ipopt or {}),
                     "error_estimate": error_estimate, "guess": guess is not None})
    if contact is None and sc.closed and sol.converged \
            and (sol.self_intersects or sol.interpenetrates):
        sol = _contact_instead(sc, md, p, n, mesh, sol, contact_param, contact_start,
                               dict(params or {}), throw, error_estimate, _with_contact)
    return sol


def _contact_instead(sc, md, p, n, mesh, free: Solution, param, start, given, throw,
                     error_estimate, with_contact) -> Solution:
    """The default for closed shells (``contact=None``) when the contact-free equilibrium
    passes through itself or the axis: the solve with contact (``with_contact``, the
    continuation layer's, given by :func:`casshell.solve`), its message saying why; if
    that cannot run (no parameter ``param`` to continue in, the continuation fails, or
    no solve with contact was given), the contact-free solution with a warning."""
    why = (f"the contact-free equilibrium passes through the sheet itself or the axis "
           f"(min gap {free.min_gap:.3g})")
    try:
        if with_contact is None:
            raise InputError("no solve with contact here (casshell.solve has it)")
        sol = with_contact(sc, md, p, n, mesh, contact_spec(True), param, start, given,
                           throw, error_estimate)
    except (InputError, SolverError) as exc:
        warnings.warn(f"{sc.name}/{md.name}: {why}, and the solve with contact failed: {exc} "
                      f"(contact=False: no contact, and no warning)", CasshellWarning,
                      stacklevel=3)
        free.message = (free.message + "; " if free.message else "") + why
        return free
    sol.message = f"{why}: solved with contact; " + sol.message
    sol.seconds += free.seconds
    return sol


def _solution(sc, md, p, n, mesh, rf: Run, rc: Run | None, total, throw, options) -> Solution:
    """The Solution of the finest run ``rf`` (and the coarse run, for the estimate)."""
    disc = get_discretisation(sc, md, n)
    acc, state = rf.acceptance, rf.state
    message = "" if acc.ok else (
        f"not converged on n={n}: {rf.status}, relative KKT residual {acc.stationarity:.1e} "
        f"(need <= {STATIONARITY_TOL:g}), compatibility residual {acc.residual:.1e} "
        f"(need <= {RESIDUAL_TOL:g})" + _unresolved(acc, rf, disc))
    fine = rf.level(disc)
    if rc is None:
        energy, d, err, note = estimate(fine)
    elif rc.ok:
        disc_c = get_discretisation(sc, md, n // 2)
        quarter = (rc.quarter.level(get_discretisation(sc, md, n // 4))
                   if rc.quarter is not None and rc.quarter.ok else None)
        energy, d, err, note = estimate(fine, rc.level(disc_c), quarter)
    else:
        energy, d, err, _ = estimate(fine)
        note = f"coarse solve (n={n // 2}) for the error estimate stopped: {rc.status}"
    message = _join(message, note)
    t0 = time.perf_counter()
    n_negative, others, several = _equilibria(sc, md, p, rf, rc, err, disc)
    total += time.perf_counter() - t0  # the stability is part of the solve's cost
    message = _join(message, several)
    warn = [m for m in (message,) if m]  # not converged, no error bar, several equilibria
    if acc.at_floor:
        message = _join(message, (
            f"converged at the rounding floor: relative KKT residual {acc.stationarity:.1e} is "
            f"above {STATIONARITY_TOL:g} but within {FLOOR_FACTOR:g} x its rounding level "
            f"{acc.floor:.1e} (a stiff problem: max|eta| near 1 or a fine mesh)"))
    data = state.data
    eta_max = float(np.max(np.abs(data["eta"])))
    if md.eta_limit is None and eta_max >= 1.0:
        i = int(np.argmax(np.abs(data["eta"])))
        past = (f"max|eta| = {eta_max:.4g} >= 1 at s = {data['sm'][i]:.4g}: intrinsic volume "
                f"conservation is impossible there (cells past constriction); the {md.name} "
                f"model does not see this")
        message = _join(message, past)
        warn.append(past)
    contact = state.contact
    if contact["self_intersects"] or contact["interpenetrates"]:
        what = "self-intersects" if contact["self_intersects"] else "interpenetrates"
        message = _join(message, (
            f"the shape {what} (min gap {contact['min_gap']:.3g}): solved without contact, "
            f"so this equilibrium is not physical (contact=True keeps the sheet off itself)"))
    u = disc.split(rf.x)
    sol = Solution(
        scene=sc, model=md, params=dict(p), n=n, s=rf.nodes, rt=u.rt.copy(), zt=state.zt,
        psit=u.psit.copy(), sm=data["sm"], fs=u.fs.copy(), es=data["es"], ephi=data["ephi"],
        Ks=data["Ks"], Kphi=data["Kphi"], eta=data["eta"],
        energy=energy, d=d, error=err, energy_mesh=state.energy, d_mesh=state.d,
        energy_split_mesh=state.split, converged=acc.ok, status=rf.status,
        iterations=rf.iterations, seconds=total, mesh=mesh, options=options,
        versions=versions(), message=message, stationarity=acc.stationarity,
        self_intersects=contact["self_intersects"], interpenetrates=contact["interpenetrates"],
        min_gap=contact["min_gap"], n_negative=n_negative, other_equilibria=others)
    if throw and not acc.ok:
        raise SolverError(f"{sc.name}/{md.name}: {message}")
    for text in warn:
        warnings.warn(f"{sc.name}/{md.name}: {text}", CasshellWarning, stacklevel=3)
    return sol
