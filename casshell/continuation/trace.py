"""Traces: follow equilibria of a scene as one parameter varies.

``trace(..., method="arclength")`` (default) is pseudo-arclength continuation of the KKT
equations (:mod:`casshell.continuation.core` on :class:`~casshell.continuation.system.ShellSystem`):
it goes round folds and along unstable parts.  ``method="natural"`` steps the parameter
and re-solves the NLP with IPOPT warm-started from the previous primal and dual
solution; it stops where the branch folds (a step that jumps in shape even at the
smallest step) and reports the jump, since a minimiser cannot follow the unstable part.

Every point carries its stability (the inertia of the KKT matrix: the number of
negative eigenvalues of the reduced Hessian) and, if asked, its eigenvalue of smallest
magnitude.  All options are one :class:`TraceOptions`, checked on construction.
The non-axisymmetric modes along a branch (option ``modes``) are an analysis of a layer
above: :func:`trace` examines them through its ``_examine`` callable, which
:func:`casshell.trace` supplies (:func:`casshell.api.examine_modes`).
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..discrete.mesh import check_resolution, coarsen, make_mesh
from ..errors import CasshellWarning, InputError, SolverError
from ..numerics import finite_or_zero
from ..problem.arguments import DEFAULT_MODEL, split_keywords
from ..problem.contact import contact_spec
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import Solution
from ..solvers.cascade import DEFAULT_N, check_n
from .branch import Bifurcation, Branch, Fold
from .contactlevels import nested_meshes, with_coarse
from .contacttrace import trace_contact
from .core import Continuer, Followed
from .equilibrium import as_solution
from .levels import extrapolate_branch, nested_systems
from .options import _OPTION_NAMES, METHODS, TraceOptions, trace_options
from .start import _given_of, _new_branch, _origin, _start_state
from .system import ShellSystem

__all__ = ["trace", "TraceOptions", "constriction_value", "METHODS"]



def constriction_value(scene, p: Mapping[str, float], param: str, start: float,
                       stop: float, level: float = 1.0, derived=()) -> float | None:
    """Value of ``param`` between start and stop where max |eta| first reaches ``level``
    (``start`` itself if it is already there; None if it is never reached); ``derived``:
    parameters that follow ``param``."""
    s = scene.sample(p)
    if float(np.max(np.abs(scene.eta(s, scene.path(p, param, derived).values(start))))) >= level:
        return start
    return scene.parameter_at_eta(param, p, start, stop, level, s=s, derived=derived)


def trace(scene=None, model=None, param: str = "k", start: float | None = None,
          stop: float = 12.0, *, n: int | None = None, params: Mapping | None = None,
          options: TraceOptions | Mapping | None = None, start_from=None, index: int = -1,
          stop_when: Sequence = (), contact=None, _examine=None, **kw) -> Branch:
    """Follow equilibria of ``scene`` as ``param`` goes from ``start`` to ``stop``.

    Parameters
    ----------
    scene, model
        As for :func:`casshell.solve` (names or objects); default ``"volvox"`` and
        ``"large-bending"`` (:data:`~casshell.problem.arguments.DEFAULT_MODEL`), or
        those of ``start_from``.
    param : str
        The continued scene parameter.
    start, stop : float
        Its range, in either direction (``start`` defaults to 0, or to the value of
        ``param`` at ``start_from``).
    n : int
        Mesh intervals (default 400, or the mesh of ``start_from``).
    params : mapping, optional
        The other scene parameters (``params={"w": 0.7}``); with ``start_from`` they
        default to its parameters.  (As keywords, ``w=0.7``, they still work but are
        deprecated.)
    options : TraceOptions or mapping, optional
        How to trace; any :class:`TraceOptions` field can also be given as a keyword
        (``step=0.02``), overriding ``options``.  Any other keyword raises
        :class:`~casshell.errors.InputError` naming it.
    start_from : Solution, Branch, an equilibrium of casshell.equilibria, or path, optional
        Start from this equilibrium instead of the undeformed shape: a
        :class:`~casshell.results.Solution`, a :class:`Branch` (its point ``index``,
        default the last) or a saved file of either.  Any continuable parameter, either
        direction; the start is polished by Newton on the trace's mesh.
    stop_when : sequence of callables
        Events (:mod:`casshell.continuation.events`): ``event(point, branch)``
        returns a reason to stop, or None.
    contact : None, bool or ContactSpec
        True (or a :class:`~casshell.problem.contact.ContactSpec`): the sheet may not pass
        through itself or the axis (docs/model.md, "Contact"; one mesh, or n and n/2
        with ``levels=2``, n, n/2 and n/4 with ``levels=3`` for error bars).  False: no
        contact conditions.  None (default): for a closed shell (poles at both ends)
        the contact-free trace is returned if none of its shapes passes through itself
        or the axis, else the trace is run again with contact (on n, n/2 and n/4 unless
        ``levels=1`` or ``2``), and ``branch.contact["auto"]`` says why.  Not redone
        with contact, so contact-free: a trace from an equilibrium (``start_from``), from a shape that already crosses, with
        ``method="natural"`` or whose contact trace fails (with a warning), and one that
        stops at the first crossing (``events.self_intersects()``).  Other shells: no
        contact.

    Returns
    -------
    Branch
        Points and folds (extrapolated with error bars on nested meshes unless
        ``levels=1``), why it stopped (``branch.stopped``; ``branch.complete`` is False
        if it stopped before ``stop`` for any reason but the model's constriction
        limit), with its scene, model, mesh and options.
    """
    options = trace_options(options, kw)
    if options.modes is not None and _examine is None:  # an analysis of a higher layer
        raise InputError("modes: the non-axisymmetric modes of a trace are examined by "
                         "casshell.trace (this core of the continuation layer cannot)")
    if start_from is not None and not isinstance(start_from, (Solution, Branch, str, Path)):
        start_from, index = as_solution(start_from, index), -1  # (an equilibrium of deflation)
    origin = _origin(start_from, index, scene, model) if start_from is not None else None
    sc = get_scene(origin.scene if origin and scene is None else (scene or "volvox"))
    md = get_model(origin.model if origin and model is None else (model or DEFAULT_MODEL))
    kw, _ = split_keywords("trace", sc, kw, _OPTION_NAMES)  # (deprecated: scene parameters)
    if n is None:
        n = origin.n if origin else DEFAULT_N
    n = check_n(n)
    if param not in sc.names:
        key = sc.aliases.get(param)
        hint = f" (use {key[0]!r}: {key[0]} = {key[1]:g} * {param})" if key else ""
        raise InputError(f"cannot continue in {param!r}: not a parameter of scene "
                         f"{sc.name!r}{hint}; parameters: {', '.join(sc.names)}")
    if origin is not None:
        base = _given_of(sc, origin.params, param)
        if params is None:
            params = base
        if start is None:
            start = origin.params[param]
        elif start != origin.params[param]:
            raise InputError(f"start={start!r} differs from {param} = {origin.params[param]:g} "
                             f"of the starting equilibrium")
    start = 0.0 if start is None else start
    for name, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise InputError(f"{name}={v!r} must be a finite number")
    if start == stop:
        raise InputError("start and stop must differ")
    for ev in stop_when:
        if not callable(ev):
            raise InputError(f"stop_when takes callables event(point, branch), not {ev!r}")
    given = {**(params if isinstance(params, Mapping) else {}), **kw}
    if any(sc.aliases.get(k, (k,))[0] == param for k in given):
        raise InputError(f"{param} is the continued parameter (from start to stop): do not "
                         f"also give it in params")
    derived = sc.derived([*given, param])  # re-derived at every value of param
    p0 = sc.resolve(params, **{**kw, param: start})
    sc.resolve(params, **{**kw, param: stop})  # the end value must be valid too
    sc.check_intrinsic(p0)
    limit_msg = ""
    md.check(sc, p0)
    if md.eta_limit is not None:
        level = md.eta_limit - options.constriction_margin
        lim = constriction_value(sc, p0, param, start, stop, level, derived)
        if lim is not None:
            stop = lim
            limit_msg = f"stopped at the constriction limit: max|eta| = {level:g} at {param} = {lim:.6g}"
    spec = contact_spec(contact)
    if options.nested_levels > 1 and spec is None:  # error bars need an n/2 level that
        # resolves the scene (solve() refuses without one; a trace warns, before any work)
        try:
            check_resolution(sc, p0, coarsen(make_mesh(sc, p0, n, options.mesh)), factor=2,
                             remesh=lambda m: make_mesh(sc, p0, m, options.mesh)[::2])
        except InputError as exc:
            warnings.warn(f"levels={options.nested_levels}, but the mesh n/2 = {n // 2} does "
                          f"not resolve the scene, so this trace has no error bars ({exc}; "
                          f"levels=1 for a one-mesh trace without this warning)",
                          CasshellWarning, stacklevel=2)
    if spec is not None:
        if options.method != "arclength" or origin is not None:
            raise InputError("a trace with contact needs method='arclength' and starts from "
                             "the undeformed shape (no start_from)")
        return _trace_with_contact(sc, md, param, p0, float(start), float(stop), n, options,
                                   spec, limit_msg, derived, tuple(stop_when))
    if options.method == "natural":
        if origin is not None or stop_when:
            raise InputError("start_from and stop_when need method='arclength'")
        br = _trace_natural(sc, md, param, p0, float(start), float(stop), n, options,
                            limit_msg, derived)
    else:
        br = _trace_arclength(sc, md, param, p0, float(start), float(stop), n, options,
                              limit_msg, derived, origin, tuple(stop_when))
    if contact is None and sc.closed \
            and not any(getattr(ev, "contact_free", False) for ev in stop_when):
        br = _contact_if_crossing(br, p0, float(start), float(stop), options, limit_msg,
                                  derived, tuple(stop_when), origin)
    if options.modes is not None:
        _examine(br, options)
    return br


def _trace_with_contact(sc, md, param, p0, start, stop, n, options, spec, limit_msg,
                        derived, stop_when, coarse_optional: bool = False) -> Branch:
    """A trace with contact on n, and with ``levels=2`` on n/2 too, with ``levels=3`` on
    n/2 and n/4 (the error bars of its folds, events, Maxwell points and points:
    :func:`~.contactlevels.with_coarse`); ``coarse_optional``: a coarser mesh too coarse
    for the scene (or whose trace fails) leaves the trace on the meshes before it."""
    br = trace_contact(sc, md, param, p0, start, stop, n, options, spec, limit_msg, derived,
                       stop_when)
    coarser = []
    want = max((options.levels or 1) - 1, 0)
    meshes = nested_meshes(n, want)
    if len(meshes) < want:
        why = f"n = {n >> (len(meshes) + 1)} is no nested mesh of n = {n} (an even n >= 16)"
        if not coarse_optional and not meshes:
            raise InputError(f"levels={options.levels} with contact: {why}")
        br.contact["levels_note"] = f"no n = {n >> (len(meshes) + 1)} trace for error bars: {why}"
    for m in meshes:
        try:
            lv = trace_contact(sc, md, param, p0, start, stop, m, options, spec, limit_msg,
                               derived, stop_when)
        except (InputError, SolverError) as exc:
            if not coarse_optional and not coarser:
                raise
            br.contact["levels_note"] = f"no n = {m} trace for error bars: {exc}"
            break
        coarser.append(lv)
        br.seconds += lv.seconds  # the run time is the whole call's
    if coarser:
        with_coarse(br, *coarser)
    return br


def _contact_if_crossing(br: Branch, p0, start, stop, options, limit_msg, derived,
                         stop_when, origin) -> Branch:
    """The default for closed shells (``contact=None``): the contact-free trace if none
    of its shapes passes through itself or the axis (no contact condition is then
    active anywhere), else the trace again with contact (two meshes unless
    ``levels=1``), which records why in ``branch.contact["auto"]``."""
    bad = [p for p in br.points if p.self_intersects or p.interpenetrates]
    if not bad:
        return br
    why = (f"without contact {len(bad)} of {len(br.points)} points pass through the sheet "
           f"itself or the axis (the first at {br.param} = {bad[0].value:.6g})")
    if options.method != "arclength" or origin is not None or bad[0] is br.points[0]:
        warnings.warn(f"{why}: a trace with contact starts from a shape clear of contact, "
                      f"the undeformed one, with method='arclength', so this one is "
                      f"contact-free (contact=False: no contact, and no warning)",
                      CasshellWarning, stacklevel=3)
        return br
    o = replace(options, levels=options.levels or 3)
    try:
        out = _trace_with_contact(br.scene, br.model, br.param, p0, start, stop, br.n, o,
                                  contact_spec(True), limit_msg, derived, stop_when,
                                  coarse_optional=True)
    except (InputError, SolverError) as exc:
        warnings.warn(f"{why}, and the trace with contact failed: {exc}; this one is "
                      f"contact-free (contact=False: no contact, and no warning)",
                      CasshellWarning, stacklevel=3)
        return br
    out.contact["auto"] = why + ": traced with contact" + (
        f" (on one mesh: n/2 = {br.n // 2} is too coarse for the scene, so no error bars)"
        if o.levels > 1 and not out.levels else
        f" (on n and n/2: n/4 = {br.n // 4} is too coarse or failed, so the error bars "
        f"are the differences from n/2 alone)" if o.levels == 3 and len(out.levels) == 1 else "")
    out.seconds += br.seconds  # the contact-free trace's time too
    return out


def bar_label(sc, md, param: str, p: Mapping[str, float], what: str = "trace") -> str:
    """A progress bar's label: what runs, in which parameter, for which model and the
    parameters that differ from the scene's defaults ("trace k (classical, w = 0.8)")."""
    base = sc.resolve({}, **{param: p[param]})
    given = [f"{k} = {v:g}" for k, v in p.items() if k != param and base.get(k) != v]
    return f"{what} {param} ({', '.join([md.name, sc.name] + given)})"


def check_resolution_ok(sc, p, nodes) -> bool:
    """Whether the n/2 mesh of ``nodes`` resolves the scene at ``p`` (where it does not,
    :func:`trace` has already warned before the trace)."""
    try:
        check_resolution(sc, p, coarsen(nodes))
    except InputError:
        return False
    return True


def _trace_arclength(sc, md, param, p0, start, stop, n, o: TraceOptions, limit_msg,
                     derived=(), origin=None, stop_when=(), crossing=None, nodes=None):
    """Pseudo-arclength trace from the undeformed shape, from ``origin``, or along the
    branch crossing at a bifurcation: ``crossing`` = (bifurcation state, the direction
    phi it leaves along, its first state) on the mesh ``nodes``
    (:mod:`casshell.continuation.switching`; the trace then starts at the bifurcation,
    at ``start``, and stops at its next one)."""
    t_start = time.perf_counter()
    span = abs(stop - start)
    direction = 1.0 if stop > start else -1.0
    if nodes is None and origin is not None and len(origin.nodes) - 1 == n:
        nodes = origin.nodes
    system = ShellSystem(sc, md, param, p0, n, o.mesh, nodes=nodes, derived=derived)
    cont = Continuer(system, mu_scale=span)
    br = _new_branch(sc, md, param, p0, n, o, system)
    orient = before = None
    if crossing is None:
        st = _start_state(system, cont, origin, start)
    else:
        bp, phi, st = crossing
        before, orient = (bp, phi), st.w - bp.w
    stop_at_bifurcation = crossing is not None
    start_seconds = time.perf_counter() - t_start
    near_fold = set()
    clock = [time.perf_counter()]

    def add_points(fol: Followed):
        for i in range(len(br.points), len(fol.states)):
            pt, s = system.point(fol.states[i], fol.tangents[i], o.eigenvalues)
            now = time.perf_counter()  # the point's cost: its step, fold location, quantities
            pt.seconds, clock[0] = now - clock[0], now
            br.points.append(pt)
            br.states.append(s)
        for fs in fol.folds[len(br.folds):]:
            if fs.after >= len(br.points):
                break
            fp, _ = system.point(fs.state, fs.tangent, eigenvalues=True)
            br.folds.append(Fold(value=fp.value, d=fp.d, energy=fp.energy, after=fs.after,
                                 n_negative=(br.points[fs.after - 1].n_negative,
                                             br.points[fs.after].n_negative),
                                 min_eig=fp.min_eig))
            near_fold.update((fs.after - 1, fs.after))
        for bs in fol.bifurcations[len(br.bifurcations):]:
            if bs.after >= len(br.points):
                break
            bp, _ = system.point(bs.state, bs.tangent, eigenvalues=True)
            br.bifurcations.append(Bifurcation(
                value=bp.value, d=bp.d, energy=bp.energy, after=bs.after,
                n_negative=(br.points[bs.after - 1].n_negative, br.points[bs.after].n_negative),
                min_eig=bp.min_eig, turns=bs.turns, located=bs.located))
            if stop_at_bifurcation:
                return f"reached a bifurcation at {param} = {bp.value:.8g}"
        return None

    with Progress(bar_label(sc, md, param, p0), start, stop, o.progress) as bar:
        def on_point(state, tau, fol):
            reason = add_points(fol)
            if reason:
                return reason
            bar.update(float(state.w[-1]), f"{len(br.points)} points, {len(br.folds)} folds")
            for ev in stop_when:
                reason = ev(br.points[-1], br)
                if reason:
                    return str(reason)
            return None

        fol = cont.follow(
            st, direction, start, stop, step=o.step if o.step is not None else 0.01,
            max_step=o.max_step if o.max_step is not None else 0.04, min_step=o.min_step,
            max_points=o.max_points, max_angle=o.max_angle, on_point=on_point,
            bifurcations=True, orient=orient, before=before, natural=crossing is None)
        add_points(fol)
        if not o.eigenvalues:  # the smallest eigenvalue where it tells most: beside folds
            for i in sorted(near_fold):
                br.points[i].min_eig = system.min_eig(fol.states[i])
        if o.nested_levels > 1:
            levels = nested_systems(system, o.nested_levels)
            if len(levels) == 1 and check_resolution_ok(sc, p0, system.nodes):
                warnings.warn(
                    f"levels={o.nested_levels} asked, but the mesh n/2 = {n // 2} is too "
                    f"coarse for nested levels: this trace has no error bars",
                    CasshellWarning, stacklevel=3)
            extrapolate_branch(br, levels, fol.tangents,
                               [(fs.state, fs.tangent) for fs in fol.folds[:len(br.folds)]], span,
                               [bs.state for bs in fol.bifurcations[:len(br.bifurcations)]])
        if not o.shapes:
            br.states = []
            for lv in br.levels:
                lv.states = []
    if br.points:
        br.points[0].seconds = start_seconds  # the first point: the start itself
    reached = fol.reason == "reached"
    br.stopped = (limit_msg or f"reached {param} = {stop:g}") if reached else fol.reason
    br.complete = reached
    _check_final_mesh(sc, br, system)
    br.seconds = time.perf_counter() - t_start
    return br


def _check_final_mesh(sc, br, system):
    """The mesh was built for the starting parameters (its nodes at the steps): where it
    no longer resolves the scene (a trace in a step's position s0 or width w), the
    second order of the nested meshes is not assured, so the error bars of those points
    become at least the plain difference of the two finest meshes, which bounds the
    error of the finest value for any order >= 1; and a warning says so."""
    if not br.points:
        return
    unresolved, why = [], ""
    for i, pt in enumerate(br.points):
        try:
            check_resolution(sc, system.path.values(pt.value), system.nodes)
        except InputError as exc:
            unresolved.append(i)
            why = why or str(exc)
    widened = 0
    for i in unresolved:
        pt = br.points[i]
        lv = pt.error.levels
        if len(lv) < 2:
            continue
        plain_e, plain_d = abs(lv[0][1] - lv[1][1]), abs(lv[0][2] - lv[1][2])
        if not (pt.error.energy >= plain_e and pt.error.d >= plain_d):
            pt.error = replace(pt.error, energy=max(finite_or_zero(pt.error.energy), plain_e),
                               d=max(finite_or_zero(pt.error.d), plain_d),
                               method=f"{pt.error.method} (unresolved: plain difference)")
            widened += 1
    if unresolved:
        first = br.points[unresolved[0]].value
        warnings.warn(f"trace of {br.param}: from {br.param} = {first:.6g} on, the mesh (made "
                      f"for the start) no longer resolves the scene ({why}); the error bars "
                      f"of those {len(unresolved)} points are at least the difference of the "
                      f"two finest meshes ({widened} widened); a solve there re-meshes",
                      CasshellWarning, stacklevel=4)


_WARM = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-12,
         "warm_start_mult_bound_push": 1e-12}


def _trace_natural(sc, md, param, p0, start, stop, n, o: TraceOptions, limit_msg, derived):
    """Natural-parameter continuation: the one continuation core
    (:meth:`Continuer.follow` with ``arclength=False``) steps the parameter by
    ``o.step`` (default 2 % of the span, at most ``o.max_step``, default 10 %) and
    solves at each value by Newton from the polynomial predictor; a step that fails
    or turns the shape by more than ``o.max_angle`` is halved, and the trace ends
    where the step falls below ``o.min_step`` (in the parameter): at a fold, or where
    the branch jumps.  One mesh, no error bars."""
    t_start = time.perf_counter()
    span = abs(stop - start)
    direction = 1.0 if stop > start else -1.0
    system = ShellSystem(sc, md, param, p0, n, o.mesh, derived=derived)
    cont = Continuer(system, mu_scale=span)
    br = _new_branch(sc, md, param, p0, n, o, system)
    st = _start_state(system, cont, None, start)
    clock = [time.perf_counter()]

    def add(state, tau):
        pt, s = system.point(state, tau, o.eigenvalues)
        now = time.perf_counter()
        pt.seconds, clock[0] = now - clock[0], now
        br.points.append(pt)
        if o.shapes:
            br.states.append(s)

    with Progress(bar_label(sc, md, param, p0), start, stop, o.progress) as bar:
        add(st, None)

        def on_point(state, tau, fol):
            add(state, tau)
            bar.update(float(state.w[-1]), f"{len(br.points)} points")
            return None

        ds = (o.step if o.step is not None else 0.02 * span) / span
        fol = cont.follow(st, direction, start, stop, step=ds,
                          max_step=(o.max_step if o.max_step is not None else 0.1 * span) / span,
                          min_step=min(o.min_step / span, ds), max_points=o.max_points,
                          max_angle=o.max_angle, on_point=on_point, arclength=False)
        if fol.reason == "reached":
            add(fol.states[-1], fol.tangents[-1])
    reached = fol.reason == "reached"
    if reached:
        br.stopped = limit_msg or f"reached {param} = {stop:g}"
    elif fol.reason.startswith("step size collapsed"):
        br.stopped = (f"the branch folds (or jumps) at {param} = {br.points[-1].value:.8g}: "
                      f"a step at a fixed {param} past it finds no nearby solution; use "
                      f"method='arclength' to follow it")
    else:
        br.stopped = fol.reason
    br.complete = reached
    br.seconds = time.perf_counter() - t_start
    return br
