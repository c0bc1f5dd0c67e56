"""One equilibrium solve: validate, mesh, minimise, post-process, estimate the error.

The solve runs on three nested meshes, n/4, n/2 and n intervals (every other node of
the next): Newton's method on the KKT equations from the undeformed shape on n/4
(:func:`_homotopy`; the result must be a minimum), then Newton on n/2 and on n from
the interpolated coarser solution; IPOPT takes over wherever Newton does not converge.

The error estimate of the values on n comes from the nested solve on n/2: the box
scheme is second order, so with ``X_n`` the result on ``n`` intervals the error of
``X_n`` is estimated as ``|X_n - X_{n/2}| / (2**2 - 1)`` (Richardson).  The
extrapolated values ``extrapolated_energy``/``extrapolated_d`` use all three levels
(Romberg: the h^2 and h^4 terms removed), with ``extrapolated_error_*`` the change from
the two-level value, an upper estimate.  In the large-bending model the weak
singularity at the poles (rt ~ s^lambda, lambda = 0.908 at the posterior pole) would
leave an O(h^(2 lambda)) ~ O(h^1.82) term; the default mesh is graded at the poles
(:class:`casshell.mesh.MeshSpec`) so that it does not (benchmarks/accuracy.py).
"""
from __future__ import annotations

import math
import time
from typing import Mapping, NamedTuple

import numpy as np

from .discretisation import get_discretisation
from .errors import InputError, SolverError
from .mesh import MeshSpec, check_resolution, coarsen, make_mesh
from .models import EnergyModel, get_model
from .geometry import contact_check, deformed_thickness
from .scene import POLE, Scene
from .scenes import get_scene
from .solution import Solution, versions

__all__ = ["solve", "evaluate_state", "DEFAULT_N", "ORDER", "STATIONARITY_TOL", "RESIDUAL_TOL"]

DEFAULT_N = 400
ORDER = 2  # formal order of the box scheme
STATIONARITY_TOL = 1e-6  # per-unknown relative KKT residual (Discretisation.stationarity)
RESIDUAL_TOL = 1e-10  # compatibility residual per unit length
SAME_BRANCH_TOL = 0.05  # max tangent-angle difference (rad) of nested solves of one equilibrium
FLOOR_FACTOR = 10.0  # a KKT residual above STATIONARITY_TOL is accepted within this factor
#                      of its rounding floor (the change under a few-ulp perturbation)
_IPOPT_DONE = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Newton_KKT_Converged")


def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise InputError(f"mesh size n={n!r} must be an integer")
    n = int(n)
    if n < 16 or n % 2:
        raise InputError(f"mesh size n={n} must be an even integer >= 16")
    return n


def _guess_on(disc, nodes, guess):
    """Initial point on ``nodes`` from a previous Solution (interpolated) or the undeformed shape."""
    if guess is None:
        return disc.initial_guess(nodes)
    sm = 0.5 * (nodes[1:] + nodes[:-1])
    return np.concatenate([np.interp(nodes, guess.s, guess.rt),
                           np.interp(nodes, guess.s, guess.psit),
                           np.interp(sm, guess.sm, guess.fs)])


class NewtonResult(NamedTuple):
    """A converged Newton solve: unknowns, multipliers, cost, its own KKT check
    (relative stationarity, compatibility residual) and the cell energies."""

    x: np.ndarray
    lam: np.ndarray
    iterations: int
    seconds: float
    kkt: float
    residual: float
    energies: np.ndarray


def _fixed_system(disc, nodes: np.ndarray, pvec: np.ndarray):
    """What Newton's method at fixed scene parameters needs on ``nodes``: the KKT system,
    the per-interval data, the objective's scale and the values of the fixed unknowns."""
    from .kkt import get_kkt

    K = get_kkt(disc, None, nodes)
    lbx, _ = disc.bounds(nodes)
    geo, _ = K.data(nodes, pvec, derivative=False)
    return K, geo, disc.scale / disc.stiffness(geo), lbx[K.fix_idx]


def _newton(disc, nodes: np.ndarray, pvec: np.ndarray, x0: np.ndarray, lam0: np.ndarray,
            max_iter: int = 8):
    """Newton on the KKT equations from a close starting point (the interpolated coarse
    solution): a few sparse solves instead of an IPOPT run.  Returns a NewtonResult or
    None if it does not converge; the caller then runs IPOPT."""
    t0 = time.perf_counter()
    K, geo, c, xfix = _fixed_system(disc, nodes, pvec)
    out = _newton_on(K, K.z_from(x0, lam0), geo, None, c, xfix, max_iter)
    if out is None:
        return None
    z, it = out
    P = K.residual(z, geo, c, xfix)
    return NewtonResult(K.x_from(z, xfix), z[K.nf:], it, time.perf_counter() - t0,
                        *K.stationarity(P), P.energies)


def _newton_on(K, z, geo, dgeo, c, xfix, max_iter: int = 8, tol: float | None = None):
    """Newton on K's equations for fixed per-interval data from z: (z, iterations) or
    None.  Converged by :func:`casshell.continuation.converged_step`, or (``tol``) once
    an update is below tol relative to z (a loose solve on the way)."""
    from .kkt import converged_step

    last = np.inf
    for it in range(1, max_iter + 1):
        P = K.evaluate(z, geo, dgeo, c, xfix)
        if not np.all(np.isfinite(P.F)):
            return None
        try:
            dz = K.factor(P).solve(-P.F)
        except np.linalg.LinAlgError:
            return None
        z = z + dz
        if not np.all(np.isfinite(z)):
            return None
        if tol is not None and np.max(np.abs(dz)) <= tol * (1 + np.max(np.abs(z))):
            return z, it
        if tol is None and converged_step(dz, z, last):
            return z, it
        last = float(np.max(np.abs(dz)))
    return None


def _rest_geometry(disc, nodes: np.ndarray, geo: np.ndarray) -> np.ndarray | None:
    """Per-interval data of the scene with its intrinsic geometry replaced by the
    undeformed one (f0 = 1, k0 = the discrete curvatures of the undeformed midline):
    the undeformed shape is then the minimiser, E = 0.  None if |eta| >= 1 there."""
    from .coefficients import coefficients
    from .discretisation import GEOMETRY_KEYS
    from .models import MODULI

    row = {k: i for i, k in enumerate(GEOMETRY_KEYS)}
    _, _, psi = disc.scene.midline(nodes)
    psi = np.asarray(psi, dtype=float).ravel()
    rest = geo.copy()
    h, r, t = geo[row["h"]], geo[row["r"]], geo[row["t"]]
    rest[row["f0s"]] = rest[row["f0phi"]] = 1.0
    rest[row["k0s"]] = np.diff(psi) / h
    rest[row["k0phi"]] = np.sin(0.5 * (psi[1:] + psi[:-1])) / r
    rest[row["eta"]] = eta = rest[row["k0s"]] * t / 2
    if disc.model.uses_eta:
        if not np.max(np.abs(eta)) < 0.9:
            return None
        moduli = coefficients(eta)
        for j, name in enumerate(MODULI):
            rest[len(GEOMETRY_KEYS) + j] = moduli[name]
    return rest


def _homotopy(disc, nodes: np.ndarray, pvec: np.ndarray, min_step: float = 1 / 16):
    """A minimiser from the undeformed shape by Newton's method, continued in the
    intrinsic geometry when a direct Newton solve fails.

    The per-interval data (intrinsic stretches, curvatures, moduli) are blended,
    geo(a) = (1 - a) geo_rest + a geo, from a = 0, where the undeformed shape is the
    minimiser (E = 0), to a = 1: first in one step (Newton from the undeformed shape),
    then in halved steps with secant predictors, loosely converged on the way.  Blending
    the moduli keeps the energy positive definite (a convex combination of positive
    definite forms).  The end point must be a minimum (no negative curvature of the
    reduced Hessian).  Returns a NewtonResult or None (a fold on the way, no
    convergence, or a saddle); the caller then runs IPOPT.
    """
    t0 = time.perf_counter()
    K, geo1, c, xfix = _fixed_system(disc, nodes, pvec)
    geo0 = _rest_geometry(disc, nodes, geo1)
    if geo0 is None:
        return None
    z = K.z_from(disc.initial_guess(nodes), np.zeros(disc.n))
    a, step, its = 0.0, 1.0, 0
    prev = None
    while a < 1.0:
        b = min(1.0, a + step)
        pred = z if prev is None else z + (z - prev[1]) * (b - a) / (a - prev[0])
        out = _newton_on(K, pred, (1 - b) * geo0 + b * geo1, None, c, xfix,
                         max_iter=8 if b == 1.0 else 4, tol=None if b == 1.0 else 1e-3)
        if out is None:
            step *= 0.5
            if step < min_step:
                return None
            continue
        prev, (z, k) = (a, z), out
        a = b
        its += k
        if k <= 2:
            step = min(2 * step, 1.0)
    P = K.evaluate(z, geo1, None, c, xfix)
    if K.negative_curvature(P) != 0:
        return None
    return NewtonResult(K.x_from(z, xfix), z[K.nf:], its, time.perf_counter() - t0,
                        *K.stationarity(P), P.energies)


def _solve_coarse(sc, md, p, coarse, disc_c, guess, ipopt, newton):
    """The coarse solve of the error estimate.  With ``newton`` and no guess, the mesh
    of n/4 intervals is solved first (:func:`_homotopy`; IPOPT if that fails and n/4
    resolves the steps) and Newton refines to n/2; IPOPT on n/2 if anything fails.  A
    converged n/4 solution on a mesh that resolves the steps is kept in the result
    ("quarter") for the three-level extrapolation; an unresolved one is only a start."""
    n2 = len(coarse) - 1
    rc = None
    if newton and not ipopt and guess is None and n2 % 2 == 0 and n2 // 2 >= 16:
        rc = _cascade_start(sc, md, p, coarse, n2 // 2)
    if rc is not None and rc["ok"]:
        return rc
    return _run(sc, md, p, coarse, _guess_on(disc_c, coarse, guess), ipopt, contact=False)


def _cascade_start(sc, md, p, coarse, nq):
    """n/4 (``nq`` intervals) from the undeformed shape, then Newton on n/2 from it;
    None if the n/4 solve fails."""
    quarter = coarsen(coarse)
    try:  # an unresolved n/4 still gives a start, but no extrapolation level
        check_resolution(sc, p, quarter)
        resolved = True
    except InputError:
        resolved = False
    disc_q = get_discretisation(sc, md, nq)
    pvec = sc.vector(p)
    hom = _homotopy(disc_q, quarter, pvec)
    if hom is not None:
        rq = _light_state(disc_q, quarter, pvec, hom.x, hom.energies)
        rq.update(x=hom.x, lam_g=hom.lam, iterations=hom.iterations, seconds=hom.seconds,
                  kkt=hom.kkt, residual=hom.residual, status="Newton_KKT_Converged",
                  ok=hom.kkt <= STATIONARITY_TOL and hom.residual <= RESIDUAL_TOL)
    elif resolved:
        rq = _run(sc, md, p, quarter, disc_q.initial_guess(quarter), None, contact=False)
    else:
        return None
    if not rq["ok"]:
        return None
    R, P, F = disc_q.split(rq["x"])
    disc_c = get_discretisation(sc, md, len(coarse) - 1)
    x0 = _guess_on(disc_c, coarse, _as_guess(quarter, {"R": R, "P": P, "F": F}))
    rc = _run(sc, md, p, coarse, x0, None, _interp_lam(quarter, rq["lam_g"], coarse),
              quantities="light")
    rc["iterations"] += rq["iterations"]
    rc["seconds"] += rq["seconds"]
    rc["quarter"] = rq if resolved else None
    return rc


def _interp_lam(coarse_nodes, lam_c, nodes):
    """Multipliers of the compatibility constraints, interpolated between nested meshes
    (in this scaling they are O(1) per interval, independent of n)."""
    mc = 0.5 * (coarse_nodes[1:] + coarse_nodes[:-1])
    m = 0.5 * (nodes[1:] + nodes[:-1])
    return np.interp(m, mc, lam_c)


def _run(scene: Scene, model: EnergyModel, p: Mapping[str, float], nodes: np.ndarray,
         x0, ipopt, lam0=None, quantities: bool | str = True, contact: bool = True,
         cold_newton: bool = False):
    """Solve on ``nodes``: Newton from (x0, lam0) when both are given, Newton from the
    undeformed shape with ``cold_newton`` (and no x0), IPOPT otherwise or if Newton
    fails; then the checks and (``quantities``) E, d, strains and the contact check
    (``quantities="light"``: E and d alone, from Newton's cell energies, where Newton
    converged)."""
    disc = get_discretisation(scene, model, len(nodes) - 1)
    pvec = scene.vector(p)
    def check(x, lam_g, stats, measured=None):
        status = str(stats.get("return_status", "unknown"))
        finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(lam_g)))
        if not finite:
            kkt, residual = np.inf, np.inf
        elif measured is not None:  # Newton's own evaluation at its solution
            kkt, residual = measured
        else:
            kkt, residual = disc.stationarity(nodes, pvec, x, lam_g)
        ok = (bool(stats.get("success", False)) and status in _IPOPT_DONE and finite
              and kkt <= STATIONARITY_TOL and residual <= RESIDUAL_TOL)
        if (not ok and finite and kkt > STATIONARITY_TOL and residual <= RESIDUAL_TOL
                and status in _IPOPT_DONE and bool(stats.get("success", False))):
            # stiff problems (|eta| -> 1, fine meshes): is the residual rounding?
            floor = _kkt_floor(disc, nodes, pvec, x, lam_g)
            if kkt <= FLOOR_FACTOR * floor:
                floors["kkt_floor"] = floor
                ok = True
        return status, kkt, residual, ok

    floors = {}

    refined = None
    if lam0 is not None and x0 is not None and not ipopt:
        refined = _newton(disc, nodes, pvec, x0, lam0)
    elif cold_newton and x0 is None and not ipopt:
        refined = _homotopy(disc, nodes, pvec)
    ok = False
    if refined is not None:
        x, lam_g, seconds = refined.x, refined.lam, refined.seconds
        stats = {"success": True, "return_status": "Newton_KKT_Converged",
                 "iter_count": refined.iterations}
        status, kkt, residual, ok = check(x, lam_g, stats, (refined.kkt, refined.residual))
    if not ok:  # no Newton step, or its result fails the stationarity check: IPOPT
        newton_seconds = refined.seconds if refined is not None else 0.0
        x, lam_x, lam_g, stats, seconds = disc.solve(nodes, pvec, x0=x0, ipopt=ipopt)
        seconds += newton_seconds
        status, kkt, residual, ok = check(x, lam_g, stats)
    if quantities == "light" and refined is not None and ok and status == "Newton_KKT_Converged":
        out = _light_state(disc, nodes, pvec, x, refined.energies)
    else:
        out = evaluate_state(disc, nodes, pvec, x, contact) if quantities else {}
    out.update(x=x, lam_g=lam_g, kkt=kkt, residual=residual, ok=ok, status=status,
               iterations=int(stats.get("iter_count", -1)), seconds=seconds,
               kkt_floor=floors.get("kkt_floor") if ok else None)
    return out


def _kkt_floor(disc, nodes, pvec, x, lam) -> float:
    """The rounding level of casshell's stationarity measure at (x, lam)
    (:meth:`casshell.kkt.KKTSystem.rounding_floor`)."""
    K, geo, c, xfix = _fixed_system(disc, nodes, pvec)
    return K.rounding_floor(K.z_from(x, lam), geo, c, xfix)


def _light_state(disc, nodes: np.ndarray, pvec: np.ndarray, x: np.ndarray,
                 energies: np.ndarray) -> dict:
    """E and d of a coarse level of the cascade, from the cell energies of Newton's last
    evaluation (the same sum as evaluate_state's, without the post-processing)."""
    scene = disc.scene
    R, P, F = disc.split(x)
    zt, z0 = _deformed_z(scene, nodes, P, F)
    t = float(pvec[scene.names.index("t")])
    return dict(R=R, P=P, F=F, d=float(zt[0] - z0),
                energy=2 * math.pi * t * float(np.sum(energies)))


def _deformed_z(scene: Scene, nodes: np.ndarray, P: np.ndarray, F: np.ndarray):
    """zt at the nodes, the anterior end held at its undeformed place (MODEL.md: d),
    and the undeformed z of the first node."""
    dz = np.diff(nodes) * F * np.sin(0.5 * (P[1:] + P[:-1]))
    z_end = float(scene.midline(float(nodes[-1]))[1])
    zt = z_end - np.concatenate([np.cumsum(dz[::-1])[::-1], [0.0]])
    return zt, float(scene.midline(float(nodes[0]))[1])


def evaluate_state(disc, nodes: np.ndarray, pvec: np.ndarray, x: np.ndarray,
                   contact: bool = True) -> dict:
    """Energy (eq:E2) and its split, zt, d and the midpoint data of the unknowns x, and
    (``contact``) the self-intersection/interpenetration check of the shape."""
    scene = disc.scene
    data = disc.postprocess(nodes, pvec, x)
    R, P, F = disc.split(x)
    zt, z0 = _deformed_z(scene, nodes, P, F)
    split = {k: 2 * math.pi * float(np.sum(data["w_" + k])) for k in ("stretch", "couple", "bend")}
    if contact:
        p = dict(zip(scene.names, pvec))
        g = scene.evaluate(nodes, p)
        contact = contact_check(R, zt, deformed_thickness(p["t"], g["f0s"], g["f0phi"]),
                                tuple(end == POLE for end in scene.ends))
    else:
        contact = None
    return dict(R=R, P=P, F=F, zt=zt, d=float(zt[0] - z0), data=data, split=split,
                energy=sum(split.values()), contact=contact)


def solve(scene: str | Scene = "volvox", model: str | EnergyModel = "large-bending",
          n: int = DEFAULT_N, *, params: Mapping[str, float] | None = None,
          mesh: MeshSpec = MeshSpec(), error_estimate: bool = True,
          guess: Solution | None = None, ipopt: Mapping | None = None,
          throw: bool = False, newton: bool = True, **kw) -> Solution:
    """Equilibrium of ``scene`` under ``model`` on ``n`` intervals.

    Scene parameters are given as keywords (``k=8.5, w=0.5``) or as ``params``.
    Input is validated before any solve: unknown names, bad values, meshes too coarse
    for the steps and, for the large-bending model, ``|eta| >= 1`` anywhere raise
    :class:`InputError`.  A solve that IPOPT did not converge is returned with
    ``converged=False`` and the reason in ``status``/``message``, or raises
    :class:`SolverError` when ``throw=True``.

    With the error estimate, the meshes n/4, n/2 and n are solved by Newton's method on
    the KKT equations (see the module docstring; ``newton=False``: IPOPT on n/2 and n);
    if Newton does not converge, IPOPT runs.  Either way the fine solution must pass
    casshell's own stationarity check to be converged.

    Returns a :class:`Solution` with the energy (eq:E2) and its split, ``d``, the
    shape and strains, the error estimate of energy and ``d`` (from the nested coarse
    mesh, see module docstring) and the wall time.
    """
    sc = get_scene(scene)
    md = get_model(model)
    p = sc.resolve(params, **kw)
    n = _check_n(n)
    if not isinstance(mesh, MeshSpec):
        raise InputError("mesh must be a casshell.MeshSpec")
    if guess is not None and not all(hasattr(guess, a) for a in ("s", "rt", "psit", "sm", "fs")):
        raise InputError(f"guess must be a casshell.Solution, not {type(guess).__name__}")
    sc.check_intrinsic(p)
    if md.uses_eta:
        sc.check_constriction(p)
    nodes = make_mesh(sc, p, n, mesh)
    coarse = coarsen(nodes) if error_estimate else None
    check_resolution(sc, p, coarse if coarse is not None else nodes)

    disc = get_discretisation(sc, md, n)
    disc_c = get_discretisation(sc, md, n // 2) if coarse is not None else None
    if coarse is not None and newton and (n // 2) % 2 == 0 and n // 4 >= 16:
        get_discretisation(sc, md, n // 4)  # built outside the timing, like the others
    t0 = time.perf_counter()
    runs = []
    lam0 = None
    if coarse is not None:
        rc = _solve_coarse(sc, md, p, coarse, disc_c, guess, ipopt, newton)
        runs.append(rc)
        start = _guess_on(disc, nodes, _as_guess(coarse, rc)) if rc["ok"] else None
        if rc["ok"] and newton:
            lam0 = _interp_lam(coarse, rc["lam_g"], nodes)
    else:
        start = None
    cold = start is None and guess is None and newton
    if start is None and not cold:
        start = _guess_on(disc, nodes, guess)
    rf = _run(sc, md, p, nodes, start, ipopt, lam0, cold_newton=cold)
    runs.insert(0, rf)
    total = time.perf_counter() - t0

    converged = rf["ok"]
    message = "" if converged else (
        f"not converged on n={n}: solver status {rf['status']}, relative KKT residual "
        f"{rf['kkt']:.1e} (need <= {STATIONARITY_TOL:g}), compatibility residual "
        f"{rf['residual']:.1e} (need <= {RESIDUAL_TOL:g})")
    err = {"method": "richardson-nested", "order": ORDER}
    if coarse is not None:
        rc = runs[1]
        factor = 2**ORDER - 1
        # the nested solves must be the same equilibrium: their tangent angles at the
        # coarse nodes differ by O(h^2); a large difference means two branches
        gap = float(np.max(np.abs(rf["P"][::2] - rc["P"]))) if rc["ok"] else math.nan
        err["shape_gap"] = gap
        if rc["ok"] and not gap <= SAME_BRANCH_TOL:
            err.update(energy=math.nan, d=math.nan, reliable=False)
            message = (message + "; " if message else "") + (
                f"the coarse solve (n={n // 2}) found another equilibrium (tangent angles differ "
                f"by up to {gap:.2g} rad): no error estimate; refine the mesh or start from a guess")
        elif rc["ok"]:
            err.update(energy=abs(rf["energy"] - rc["energy"]) / factor,
                       d=abs(rf["d"] - rc["d"]) / factor,
                       coarse_energy=rc["energy"], coarse_d=rc["d"])
            err.update(_extrapolations(rf, rc, rc.get("quarter")))
        else:
            err.update(energy=math.nan, d=math.nan)
            message = (message + "; " if message else "") + \
                f"coarse solve (n={n // 2}) for the error estimate stopped with {rc['status']}"
    if converged and rf.get("kkt_floor") is not None:
        message = (message + "; " if message else "") + (
            f"converged at the rounding floor: relative KKT residual {rf['kkt']:.1e} is above "
            f"{STATIONARITY_TOL:g} but within {FLOOR_FACTOR:g} x its rounding level "
            f"{rf['kkt_floor']:.1e} (a stiff problem: max|eta| near 1 or a fine mesh)")
    eta_max = float(np.max(np.abs(rf["data"]["eta"])))
    if not md.uses_eta and eta_max >= 1.0:
        i = int(np.argmax(np.abs(rf["data"]["eta"])))
        message = (message + "; " if message else "") + (
            f"max|eta| = {eta_max:.4g} >= 1 at s = {rf['data']['sm'][i]:.4g}: intrinsic volume "
            f"conservation is impossible there (cells past constriction); the classical "
            f"model does not see this")
    contact = rf["contact"]
    if contact["self_intersects"] or contact["interpenetrates"]:
        what = "self-intersects" if contact["self_intersects"] else "interpenetrates"
        message = (message + "; " if message else "") + (
            f"the shape {what} (min gap {contact['min_gap']:.3g}): the model has no contact, "
            f"so this equilibrium is not physical")
    data = rf["data"]
    sol = Solution(
        scene=sc.name, model=md.name, params=p, n=n, s=nodes, rt=rf["R"], zt=rf["zt"],
        psit=rf["P"], sm=data["sm"], fs=rf["F"], es=data["es"], ephi=data["ephi"],
        Ks=data["Ks"], Kphi=data["Kphi"], eta=data["eta"], energy=rf["energy"],
        energy_split=rf["split"], d=rf["d"], converged=converged, status=rf["status"],
        iterations=rf["iterations"], solve_seconds=total, error_estimate=err,
        mesh=mesh.kind, options={"ipopt": dict(ipopt or {}), "mesh": vars(mesh).copy(),
                                 "error_estimate": error_estimate, "newton": newton},
        versions=versions(), message=message, stationarity=rf["kkt"],
        self_intersects=contact["self_intersects"],
        interpenetrates=contact["interpenetrates"], min_gap=contact["min_gap"])
    if throw and not converged:
        raise SolverError(f"{sc.name}/{md.name}: {message}")
    return sol


def richardson(fine: float, coarse: float) -> float:
    """Two-level extrapolation of a second-order value from n and n/2 intervals."""
    return fine + (fine - coarse) / 3


def romberg(fine: float, coarse: float, quarter: float) -> float:
    """Three-level extrapolation from n, n/2 and n/4 intervals (h^2 and h^4 removed)."""
    r2, r2c = richardson(fine, coarse), richardson(coarse, quarter)
    return r2 + (r2 - r2c) / 15


def _extrapolations(rf: dict, rc: dict, rq: dict | None) -> dict:
    """Richardson extrapolation of energy and d from the nested solves on n and n/2,
    and, when the n/4 solve converged on the same equilibrium, the three-level
    (Romberg) extrapolation, which also removes the h^4 term.

    ``extrapolated_*`` are the most accurate values available, with
    ``extrapolated_error_*`` their estimated error: for three levels, the difference
    between the three- and two-level values (the two-level value's error, an upper
    estimate of the three-level one's); for two levels there is none (no key).
    """
    out = {}
    for key in ("energy", "d"):
        out[f"richardson_{key}"] = out[f"extrapolated_{key}"] = richardson(rf[key], rc[key])
    out["extrapolation"] = "richardson-2"
    if rq is not None and rq.get("ok"):
        gap = float(np.max(np.abs(rc["P"][::2] - rq["P"])))
        out["quarter_shape_gap"] = gap
        if gap <= SAME_BRANCH_TOL:
            out["extrapolation"] = "romberg-3"
            for key in ("energy", "d"):
                out[f"quarter_{key}"] = rq[key]
                out[f"extrapolated_{key}"] = romberg(rf[key], rc[key], rq[key])
                out[f"extrapolated_error_{key}"] = abs(
                    out[f"extrapolated_{key}"] - out[f"richardson_{key}"])
    return out


class _Shape(NamedTuple):
    """The unknowns of a solve on its mesh: what a warm start interpolates from."""

    s: np.ndarray
    rt: np.ndarray
    psit: np.ndarray
    sm: np.ndarray
    fs: np.ndarray


def _as_guess(nodes, run) -> _Shape:
    return _Shape(nodes, run["R"], run["P"], 0.5 * (nodes[1:] + nodes[:-1]), run["F"])
