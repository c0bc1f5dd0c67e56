"""``casshell.fit``: which intrinsic geometry, in which theory, made a measured shape.

For each start (the given free parameters' values, or the scene's; with ``branches``
each equilibrium that deflation finds there, so that a target on another branch than
the one reached from the undeformed shape is fitted on its own branch):

1. the offset (and scale) alone, at the start's equilibrium;
2. everything by Levenberg-Marquardt (:mod:`casshell.fitting.lm`) on the mesh made for
   the start's parameters, then again on the mesh made for the optimum's, until the
   mesh is that of the fitted parameters;
3. the same from that optimum on the nested meshes n/2 and n/4 (its state
   interpolated): the parameters, d and the energy extrapolated over the three, with
   error bars (the discretisation's);
4. the statistics at the finest mesh's optimum (:mod:`casshell.fitting.stats`) and the
   equilibrium's stability; for the best optimum, whether it is the lowest-energy
   equilibrium at the fitted parameters (deflation there, one mesh).

Optima that coincide (parameters within 1e-6 relative) are kept once.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..continuation.analysis import equilibria_at
from ..continuation.deflation import equilibria
from ..continuation.trace import trace
from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import versions
from ..solvers.cascade import DEFAULT_N, check_n
from ..solvers.extrapolation import extrapolate
from .lm import MisfitProblem, levenberg_marquardt
from .result import FitComparison, FitOptimum, FitResult
from .shape import ShapeModel, check_free
from .stats import fit_statistics
from .target import enough_points, finite_number, read_target

__all__ = ["fit", "fit_theories"]

_DEFAULTS = dict(scale=False, half="auto", branches="trace", lowest=True, levels=3,
                 max_iter=60, starts=None)
_ROUNDS = 5  # meshes made for the optimum's parameters, at most
_SAME = 1e-6  # optima whose parameters agree to this (relative) are one
_IMPLAUSIBLE = 0.1  # rms distance (undeformed radii) of a best fit that means no shape fits


def _bounds(sc, free, bounds):
    lo, hi = [], []
    bounds = dict(bounds or {})
    for name in free:
        P = {q.name: q for q in sc.params}[name]
        a = -math.inf if P.lower is None else P.lower
        b = math.inf if P.upper is None else P.upper
        if name in bounds:
            ua, ub = bounds.pop(name)
            a, b = max(a, finite_number(ua, f"bounds[{name}][0]")), \
                min(b, finite_number(ub, f"bounds[{name}][1]"))
        span = 1e-9 * max(1.0, abs(a) if math.isfinite(a) else 1.0, abs(b) if math.isfinite(b) else 1.0)
        lo.append(a + span if math.isfinite(a) else a)
        hi.append(b - span if math.isfinite(b) else b)
        if not lo[-1] < hi[-1]:
            raise InputError(f"bounds of {name}: empty range [{a:g}, {b:g}]")
    if bounds:
        raise InputError(f"bounds given for parameters not fitted: {', '.join(bounds)}")
    return np.array(lo), np.array(hi)


def _starts(sc, free, params, start, starts):
    base = sc.resolve(params)
    first = {k: float(base[k]) for k in free}
    if start is not None:
        unknown = set(start) - set(free)
        if unknown:
            raise InputError(f"start given for parameters not fitted: {', '.join(sorted(unknown))}")
        first.update({k: finite_number(v, f"start[{k}]") for k, v in start.items()})
    out = [first]
    for s in starts or ():
        extra = dict(first)
        extra.update({k: finite_number(v, f"starts[{k}]") for k, v in dict(s).items()})
        out.append(extra)
    return out


_BRANCHES = ("trace", "deflation", "none")


def _along(free) -> str:
    """The parameter the branches are traced in: k where it is fitted (the paper's), else
    the first free one."""
    return "k" if "k" in free else free[0]


def _trace_to(sc, md, free, params, values, n):
    """The contact-free branch from the undeformed shape (parameter ``_along(free)`` from
    0) through the value of ``values`` (a dict of the free parameters), one mesh."""
    name = _along(free)
    v = float(values[name])
    held = {**params, **{k: x for k, x in values.items() if k != name}}
    stop = v + max(4.0, abs(v)) if v >= 0 else v - max(4.0, abs(v))
    return trace(sc, md, name, 0.0, stop, n=n, params=held, levels=1, contact=False,
                 progress=False), name, v


def _branch_starts(sc, md, free, params, s, n, how, fine: ShapeModel):
    """(label, FitState at the start on ``fine``'s mesh) for every equilibrium at the
    start ``s``: on the traced branch (each of its pieces between folds that passes the
    start's value), or found by deflation."""
    theta0 = np.array([s[k] for k in free])
    if how == "none":
        return [("the solve from the undeformed shape", fine.solve(theta0))]
    if how == "deflation":
        eq = equilibria(sc, md, n=n, params={**params, **s}, levels=1)
        return [(f"the equilibrium d = {e.d:.5g} (deflation)", fine.at_state(theta0, *st))
                for e, st in zip(eq.equilibria, eq.states)]
    br, name, v = _trace_to(sc, md, free, params, s, n)
    on = ShapeModel(sc, md, free, params, br.nodes)
    j = free.index(name)
    out = []
    for piece, a, b in br.pieces():
        vals = [br.points[i].value for i in range(a, b + 1)]
        if not min(vals) <= v <= max(vals) or not br.states:
            continue
        i = a + int(np.argmin([abs(x - v) for x in vals]))
        th = theta0.copy()
        th[j] = br.points[i].value
        try:
            near = on.at_state(th, *br.states[i])
            got = on.solve(theta0, near)
            if np.max(np.abs(on.nodes - fine.nodes)) > 1e-12:
                got = on.moved(got, fine)
        except (SolverError, InputError):
            continue
        out.append((f"the traced branch's piece {piece} (d = {br.points[i].d:.5g})", got))
    return out or [("the solve from the undeformed shape", fine.solve(theta0))]


def _optimise(problem_of, model, q, state, max_iter):
    """Steps 1-2 on ``model`` from q and the equilibrium ``state`` there: (misfit, the
    final ShapeModel, iterations, refused, why it stopped)."""
    prob = problem_of(model)
    cur = prob.at(q, state)
    cur, info = levenberg_marquardt(prob, cur, max_iter=max_iter, only_nuisance=True)
    its, refused = info["iterations"], info["refused"]
    last = None
    for _ in range(_ROUNDS):
        cur, info = levenberg_marquardt(prob, cur, max_iter=max_iter)
        its, refused = its + info["iterations"], refused + info["refused"]
        theta = cur.q[:prob.k]
        if last is not None and np.all(np.abs(theta - last) <= 1e-9 * (1 + np.abs(theta))):
            break  # (the mesh of the last round's optimum gives the same one)
        last = theta.copy()
        new = ShapeModel.for_values(model.scene, model.model, model.free, model.params, theta,
                                    model.n)
        if np.max(np.abs(new.nodes - model.nodes)) <= 1e-10:
            break
        new.solves = model.solves
        moved = model.moved(cur.state, new)
        new.solves += 1
        model = new
        prob = problem_of(model)
        cur = prob.at(cur.q, moved)
    return cur, model, its, refused, info["stopped"]


def _one(sc, md, free, params, target, n, o, q0, state0, model0, label):
    t0 = time.perf_counter()
    lower, upper = o["_bounds"]

    def problem_of(model):
        return MisfitProblem(model, target.points, target.weights, o["scale"], lower, upper)

    best, model, its, refused, why = _optimise(problem_of, model0, q0, state0, o["max_iter"])
    solves = model.solves
    fine = best
    per_level = [(fine, model)]
    cur_model, cur = model, fine
    for _ in range(o["levels"] - 1):
        try:
            coarse = cur_model.coarse()
            st = cur_model.moved(cur.state, coarse)
        except (InputError, SolverError):  # a mesh that does not resolve the scene: the
            break                          # levels so far (the error bar says which)
        prob = problem_of(coarse)
        cur, info = levenberg_marquardt(prob, prob.at(cur.q, st), max_iter=o["max_iter"])
        solves += coarse.solves
        its += info["iterations"]
        per_level.append((cur, coarse))
        cur_model = coarse
    values, error = {}, {}
    for j, name in enumerate(free):
        v, e, _ = extrapolate([m.q[j] for m, _ in per_level])
        values[name], error[name] = float(v), float(e)
    points = [m.state.system.point(m.state.state)[0] for m, _ in per_level]
    d, d_err, _ = extrapolate([p.d for p in points])
    energy, e_err, _ = extrapolate([p.energy for p in points])
    prob = problem_of(model)
    J = prob.jacobian(fine)
    st = fit_statistics(J, fine.residual, fine.q, prob.names, target.weighted)
    _, z0, sigma = prob.split(fine.q)
    nuisance = {"z0": {"value": z0, "std": st["std"]["z0"], "interval": st["intervals"]["z0"]}}
    if o["scale"]:
        nuisance["scale"] = {"value": sigma, "std": st["std"]["scale"],
                             "interval": st["intervals"]["scale"]}
    mid = prob.curve(fine.state, fine.q)
    s_foot = model.nodes[fine.feet.j] + fine.feet.u * np.diff(model.nodes)[fine.feet.j]
    return FitOptimum(
        values=values, error=error, values_mesh={nm: float(fine.q[j]) for j, nm in enumerate(free)},
        std={nm: st["std"][nm] for nm in free},
        intervals={nm: None if st["intervals"][nm] is None else
                   [values[nm] - st["t"] * st["std"][nm], values[nm] + st["t"] * st["std"][nm]]
                   for nm in free}, correlation=st["correlation"],
        names=st["names"], singular_values=st["singular_values"],
        undetermined=st["undetermined"], nuisance=nuisance, rms=st["rms"], noise=st["noise"],
        rss=st["rss"], p_value=st["p_value"], dof=st["dof"], aic=st["aic"], bic=st["bic"], d=float(d),
        energy=float(energy), d_error=float(d_err), energy_error=float(e_err),
        d_mesh=float(points[0].d), energy_mesh=float(points[0].energy),
        interpenetrates=bool(points[0].interpenetrates), min_gap=float(points[0].min_gap),
        n_negative=int(points[0].n_negative), lowest=None, lower=[], start=label,
        solves=int(solves), iterations=int(its), seconds=time.perf_counter() - t0,
        stopped=why, curve={"r": mid.P[:, 0].tolist(), "z": mid.P[:, 1].tolist(),
                            "s_nodes": model.nodes.tolist(),
                            "distance": fine.feet.distance.tolist(), "s": s_foot.tolist()})


def _distinct(optima):
    out = []
    for o in sorted(optima, key=lambda o: o.rss):
        if not any(all(abs(o.values[k] - p.values[k]) <= _SAME * max(1.0, abs(p.values[k]))
                       for k in o.values) for p in out):
            out.append(o)
    return out


def _fit_start(sc, md, free, params, tg, n, o, s, found, failures) -> None:
    """The fits from one start ``s``: from each of its equilibria (``o["branches"]``),
    appended to ``found``; what failed to ``failures``."""
    theta0 = np.array([s[k] for k in free])
    if np.any(theta0 <= o["_bounds"][0]) or np.any(theta0 >= o["_bounds"][1]):
        raise InputError(f"start {s} outside the bounds")
    fine = ShapeModel.for_values(sc, md, free, params, theta0, n)
    try:
        starts_here = _branch_starts(sc, md, free, params, s, n, o["branches"], fine)
    except (SolverError, InputError) as exc:
        failures.append(f"no equilibrium at the start {s}: {exc}")
        return
    for label, state in starts_here:
        try:
            q0 = np.concatenate([theta0, [0.0], [1.0] if o["scale"] else []])
            found.append(_one(sc, md, free, params, tg, n, o, q0, state,  # (its own count
                              ShapeModel(sc, md, free, params, fine.nodes),  # of solves)
                              {**s, "from": label}))
        except SolverError as exc:
            failures.append(f"from {s} ({label}): {exc}")


def _lowest(sc, md, free, params, n, best: FitOptimum) -> None:
    """Whether the best optimum's equilibrium is the lowest in energy among those on the
    branch traced from the undeformed shape at the fitted parameters (one mesh; its
    energy compared with the others' there, to the tolerance of the two meshes' values)."""
    br, name, v = _trace_to(sc, md, free, params, best.values_mesh, n)
    others = equilibria_at(br, v)
    mine = best.energy_mesh
    tol = 1e-7 * max(1.0, abs(mine)) + abs(best.energy - mine)
    lower = [{"d": e.d, "energy": e.energy, "stable": e.stable} for e in others
             if e.energy < mine - tol]
    best.lower, best.lowest = lower, not lower


def fit(scene="volvox", model=DEFAULT_MODEL, target=None, free=("k", "w"), *,
        start: dict | None = None, bounds: dict | None = None, sigma=None,
        n: int = DEFAULT_N, params: dict | None = None, options=None,
        scale: bool = False, half: str = "auto", branches: str = "trace", lowest: bool = True,
        levels: int = 3, max_iter: int = 60, starts=None,
        progress: bool | None = None) -> FitResult:
    """Fit the equilibria of ``model`` to a measured midline (module docstring).

    Parameters
    ----------
    scene, model, n, params
        As for :func:`casshell.solve` (``params``: the parameters held).
    target
        The measured points (r, z) in units of the undeformed radius: an array, a CSV or
        JSON file, a saved Solution (:func:`casshell.fitting.target.read_target`).
    free
        The scene parameters fitted.
    start, starts
        The free parameters' values to start from (default the scene's), and further
        starts (a list of such mappings).
    bounds
        ``{name: (low, high)}`` within the scene's ranges.
    sigma
        The points' uncertainty: a number or one per point (absolute: the intervals then
        use it, and the residual tests it); default: estimated from the residual.
    scale
        Fit a scale factor of the target's coordinates too.
    half
        ``"auto"`` (points with r < 0 mirrored), ``"right"`` or ``"left"``.
    branches
        Which equilibria at each start the fit starts from: ``"trace"`` (default) every
        one on the branch traced from the undeformed shape (in k, or the first free
        parameter; contact-free, one mesh), ``"deflation"`` every one that deflation
        finds (also on branches not connected to it; slower), ``"none"`` the one a solve
        reaches from the undeformed shape.
    lowest
        Say whether the best optimum is the lowest-energy equilibrium at its parameters
        (among those on the branch traced there).
    levels
        Nested meshes for the parameters' discretisation error bars (1 to 3).
    max_iter
        Levenberg-Marquardt iterations per stage, at most.
    options
        The keywords from ``scale`` on (but ``progress``) as one mapping.
    progress
        A bar over the starts (None: in a terminal or notebook; False: none; a callable:
        called with the progress).

    Returns
    -------
    FitResult
        Every distinct local optimum, best first.
    """
    o = merged_options("fit", options, dict(scale=scale, half=half, branches=branches,
                                            lowest=lowest, levels=levels, max_iter=max_iter,
                                            starts=starts), _DEFAULTS)
    t0 = time.perf_counter()
    sc, md = get_scene(scene), get_model(model)
    if target is None:
        raise InputError("fit needs a target: the measured points (r, z)")
    free = check_free(sc, free)
    n = check_n(n)
    if o["levels"] not in (1, 2, 3):
        raise InputError("levels must be 1, 2 or 3")
    if n % (2 ** (o["levels"] - 1)) or n // 2 ** (o["levels"] - 1) < 16:
        raise InputError(f"n = {n} cannot be halved {o['levels'] - 1} time(s) to at least 16 "
                         "intervals")
    params = {k: v for k, v in dict(params or {}).items()}
    clash = {sc.aliases.get(k, (k,))[0] for k in params} & set(free)  # (kb is -k)
    if clash:
        raise InputError(f"parameters both fitted and held: {', '.join(sorted(clash))}")
    tg = read_target(target, o["half"])
    if sigma is not None:  # (absolute weights: the target is then "weighted")
        sig = np.asarray(sigma, dtype=float)
        if not np.all(np.isfinite(sig)) or np.any(sig <= 0):
            raise InputError("sigma must be finite and > 0")
        tg = read_target(tg, "auto", np.broadcast_to(1.0 / sig, (len(tg),)).copy()  # (its
                         if sig.ndim == 0 else 1.0 / sig)  # points already on their half)
    unknowns = len(free) + 1 + (1 if o["scale"] else 0)
    enough_points(tg, unknowns)
    o["absolute"] = tg.weighted  # (recorded: the weights are 1 / sigma)
    if o["branches"] not in _BRANCHES:
        raise InputError(f"branches must be one of {', '.join(_BRANCHES)}, not {o['branches']!r}")
    o["_bounds"] = _bounds(sc, free, bounds)
    found, failures = [], []
    all_starts = _starts(sc, free, params, start, o["starts"])
    with Progress(f"fit ({md.name}: {', '.join(free)})", 0, len(all_starts), progress) as bar:
        for i, s in enumerate(all_starts):
            _fit_start(sc, md, free, params, tg, n, o, s, found, failures)
            bar.update(i + 1, f"start {i + 1} of {len(all_starts)}; {len(found)} fitted")
    if not found:
        raise SolverError("no fit converged: " + "; ".join(failures))
    optima = _distinct(found)
    best = optima[0]
    far = math.sqrt(float(np.mean(np.square(best.curve["distance"]))))
    if far > _IMPLAUSIBLE:
        raise InputError(
            f"the target is off every {md.name} shape reached from the starts: the best fit "
            f"({', '.join(f'{k} = {v:.4g}' for k, v in best.values.items())}) leaves an rms "
            f"distance of {far:.3g} undeformed radii (more than {_IMPLAUSIBLE:g}); check that "
            f"the points are (r, z) in units of the undeformed radius (or fit a scale), or "
            f"give starts nearer the shape")
    if o["lowest"]:
        try:
            _lowest(sc, md, free, params, n, best)
        except (SolverError, InputError):
            best.lowest = None
    opts = {k: v for k, v in o.items() if not k.startswith("_")}
    opts["bounds"] = {k: [float(a) if math.isfinite(a) else None,  # (None: unbounded)
                          float(b) if math.isfinite(b) else None]
                      for k, a, b in zip(free, *o["_bounds"])}
    opts["failures"] = failures
    return FitResult(scene=sc, model=md, params=params, n=n, free=free, target=tg.to_dict(),
                     optima=optima, seconds=time.perf_counter() - t0, options=opts,
                     versions=versions())


def fit_theories(scene="volvox", models=("classical", "large-bending"), target=None,
                 free=("k", "w"), **kw) -> FitComparison:
    """:func:`fit` of ``target`` (the measured points) with each of ``models`` on the
    scene ``scene``, the parameters ``free`` fitted (``kw``: :func:`fit`'s keywords), and
    their comparison (residual, AIC, BIC: :attr:`FitComparison.table`)."""
    t0 = time.perf_counter()
    fits = [fit(scene, m, target, free, **kw) for m in models]
    return FitComparison(scene=fits[0].scene, model=fits[0].model, params=fits[0].params,
                         n=fits[0].n, fits=fits, seconds=time.perf_counter() - t0,
                         options={"models": list(models), **fits[0].options},
                         versions=versions())
