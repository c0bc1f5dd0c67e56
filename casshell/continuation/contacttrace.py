"""Tracing with contact: pseudo-arclength continuation through contact and release.

Every candidate gap (:meth:`ContactGeometry.candidates`: below a margin of the local
thickness) is in the equations with its force ``nu`` and the smoothed complementarity
condition of Fischer and Burmeister,

    gap/h + nu - sqrt((gap/h)^2 + nu^2 + 2 s^2) = 0,      s = ``SMOOTHING``,

which holds exactly where ``gap > 0``, ``nu > 0`` and ``(gap/h) nu = s^2``: the sheet
never penetrates, a force is never adhesive, and an untouched candidate carries the
force ``s^2 h / gap`` (1e-8 h / gap here), a touching one leaves the gap ``s^2 h / nu``.
The branch through contact and release is then smooth, and Newton's method on the
KKT equations follows it like any other (:class:`ContactSystem` with ``smoothing``):
no active-set switching, no inequality, no IPOPT.  (A hard active set, switched at
located events, was tried first: bending-dominated sheets in contact conform over a
zone whose inner nodes carry almost no force, the degenerate case where gap and force
vanish together, and the switches cycled there.)

The candidates are searched again at every accepted point; when the set changes (a
part comes within the margin, or a sliding node passes the end of its segment), the
equations are rebuilt with the forces carried over (those beyond twice the margin
dropped) and the state solved again at the same parameter (the state carried over
where the new equations accept it as it is); the end point too.  The curve then goes
on at the step it would have taken next, within half the first step and the largest
step (:func:`.contactstep.next_step`), and its corrector keeps the forces positive
(:class:`.contactstep.ContactContinuer`).  **Contact events** are where a gap's force
overtakes its scaled gap (contact starts) or falls below it (release), located
between the points by linear interpolation: they are points of the branch
(``Branch.contact["events"]``).  Stability is the inertia of the equations with the
gaps in contact held as equalities.  Every point's shape also goes through the
independent geometric check :func:`casshell.geometry.contact_check` (``min_gap``,
``self_intersects``).
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import asdict

import numpy as np

from ..discrete.contact import PRESSURE_WIDTH, ContactGeometry
from ..discrete.quantities import evaluate_state
from ..errors import CasshellWarning, InputError, SolverError
from ..geometry import contact_check
from ..progress import Progress
from ..results import ErrorEstimate
from .branch import BranchPoint, Fold
from .contact import ContactSystem, one_blas_thread
from .contactstep import ContactContinuer, carried_tangent, next_step
from .core import Continuer, State
from .solutions import state_solution
from .start import _new_branch, _start_state
from .system import ShellSystem

__all__ = ["trace_contact", "contact_solution", "SMOOTHING"]

SMOOTHING = 1e-4  # s of the smoothed complementarity: gap * nu = s^2 h
CLOSED = 1e-3  # a candidate closed by less than this times the thickness is still taken in


class _Piece:
    """One candidate set's system and its continuer."""

    def __init__(self, base, geometry, gaps, zeta, span, hard=None):
        self.system = ContactSystem(base, geometry, gaps, zeta, smoothing=SMOOTHING, hard=hard)
        self.cont = ContactContinuer(self.system, mu_scale=span)


def trace_contact(sc, md, param, p0, start, stop, n, options, spec, limit_msg="",
                  derived=(), stop_when=()):
    """A one-mesh trace of ``param`` from start to stop with the contact conditions of
    ``spec`` (module docstring); ``stop_when`` events are checked at every point."""
    with one_blas_thread():  # the border's dense algebra is small (one_blas_thread)
        return _trace_contact(sc, md, param, p0, start, stop, n, options, spec, limit_msg,
                              derived, stop_when)


def _trace_contact(sc, md, param, p0, start, stop, n, options, spec, limit_msg, derived,
                   stop_when):

    t_start = time.perf_counter()
    span = abs(stop - start)
    direction = 1.0 if stop > start else -1.0
    o = options
    base = ShellSystem(sc, md, param, p0, n, o.mesh, derived=derived)
    geom = ContactGeometry(base.disc, base.nodes, spec)
    br = _new_branch(sc, md, param, p0, n, o, base)
    st0 = _start_state(base, Continuer(base, mu_scale=span), None, start)
    rt, zt = geom.positions(base.x_of(st0))
    h, _ = geom.thickness(base.pvec(start))
    cands = geom.candidates(rt, zt, h)
    vals = geom.gap_values(cands, rt, zt, h)
    hn = np.array([h[g.node] for g in cands])
    if np.any(vals <= 0):
        g = cands[int(np.argmin(vals / hn))]
        raise SolverError(f"the starting shape at {param} = {start:g} violates a contact "
                          f"condition ({g.kind} at node {g.node}, gap {float(np.min(vals)):.3g}): "
                          f"start from a shape without contact")
    piece = _Piece(base, geom, cands, 0.0, span)
    st = _polish(piece, piece.system.extend(st0.w, nu=_nu0(vals / hn)), float(start))
    if st is None:
        raise SolverError(f"could not solve the start at {param} = {start:g} with its "
                          f"contact candidates")
    info: list[dict] = []
    states: list[tuple] = []
    orient = None
    rebuilds, reason, idle, last_count = 0, "", 0, -1
    tau0 = None  # the first tangent of the curve after a change of candidates, if carried
    made: dict = {}  # points already built for the stop events, by state
    step = first_step = o.step if o.step is not None else 0.01
    max_step = o.max_step if o.max_step is not None else 0.02
    with Progress(f"trace {param} with contact", start, stop, o.progress) as bar:
        while True:
            sysm = piece.system

            def on_point(state, tau, fol, sysm=sysm):
                bar.update(float(state.w[-1]), f"{len(br.points)} points")
                if _changed(sysm, geom, state.w):
                    return "candidates"
                if stop_when:  # the events see the point as the branch's last
                    pt = _point(sysm, geom, state, tau)[0]
                    made[id(state)] = pt
                    br.points.append(pt)
                    try:
                        why = next((r for r in (ev(pt, br) for ev in stop_when) if r), None)
                    finally:
                        br.points.pop()
                    if why:
                        return "stop: " + str(why)
                return None

            fol = piece.cont.follow(
                st, direction, start, stop, step=step,
                max_step=max_step, min_step=o.min_step,
                max_points=max(2, o.max_points - len(br.points)), max_angle=o.max_angle,
                on_point=on_point, orient=orient, tangent=tau0)
            first = 1 if br.points else 0
            b0 = len(br.points) - first
            # a point where the candidates changed was solved without the new ones: kept if
            # none of them is closed there, else solved again from the point before it
            keep = len(fol.states)
            if fol.reason == "candidates" and len(fol.states) > 1 and _closed(sysm, geom, fol.states[-1].w):
                keep -= 1
            for s, tau in zip(fol.states[first:keep], fol.tangents[first:keep]):
                _add_point(br, sysm, geom, s, tau, info, states, made.pop(id(s), None))
            for fs in fol.folds:
                i = b0 + fs.after
                if first <= fs.after < keep:
                    pt = _point(sysm, geom, fs.state, fs.tangent)[0]
                    br.folds.append(Fold(value=pt.value, d=pt.d, energy=pt.energy, after=i,
                                         n_negative=(br.points[i - 1].n_negative, br.points[i].n_negative)))
            if fol.reason.startswith("stop: "):
                reason = fol.reason[len("stop: "):]
                break
            stop_now = next((r for r in (ev(br.points[-1], br) for ev in stop_when) if r), None)
            if stop_now:
                reason = str(stop_now)
                break
            if fol.reason != "candidates":
                reason = fol.reason
                break
            rebuilds += 1
            idle = idle + 1 if len(br.points) == last_count else 0
            last_count = len(br.points)
            if idle > 20:
                reason = (f"the contact candidates changed 20 times without a new point at "
                          f"{param} = {fol.states[-1].w[-1]:.8g}")
                break
            if rebuilds > 50 * n or len(br.points) >= o.max_points:
                reason = f"stopped after {len(br.points)} points and {rebuilds} changes of the contact candidates"
                break
            at, tau_at = fol.states[keep - 1], fol.tangents[keep - 1]
            sysm_W = piece.cont.W
            new = _union(sysm, geom, fol.states[-1].w, at.w)
            if [g.key() for g in new] == [g.key() for g in sysm.gaps]:
                # the step passed candidates that the point before it does not have yet
                # (nodes that slid past more than a segment on a fine mesh): that
                # step again, halved, from the point before (with ``idle``'s bound)
                dw = fol.states[-1].w - at.w
                half = 0.5 * math.sqrt(float(dw @ (sysm_W * dw)))
                if fol.states[-1] is at or half < o.min_step:
                    reason = f"the contact candidates do not settle at {param} = {at.w[-1]:.8g}"
                    break
                st, orient, step, tau0 = at, tau_at, half, None
                continue
            piece, st = _rebuild(sysm, geom, new, at.w, float(at.w[-1]), span)
            if st is None and keep >= 2 + first:  # from the point before, with the same set
                at, tau_at = fol.states[keep - 2], fol.tangents[keep - 2]
                piece, st = _rebuild(sysm, geom, _union(sysm, geom, fol.states[-1].w, at.w),
                                     at.w, float(at.w[-1]), span)
                if st is not None:  # the points after it are solved again
                    del br.points[-1], info[-1], states[-1]
                    br.folds = [f for f in br.folds if f.after < len(br.points)]
            if st is None:
                reason = (f"no solution after the contact candidates changed at {param} = "
                          f"{at.w[-1]:.8g}")
                break
            orient = np.zeros(piece.system.size + 1)
            orient[:piece.system.N] = tau_at[:sysm.N]
            orient[-1] = tau_at[-1]
            # a state carried over as it is keeps the curve's tangent there (carried)
            tau0 = carried_tangent(piece.system, sysm, st, tau_at) if st.iterations == 0 else None
            # the curve goes on at the step it would have taken next, within half the
            # first step and the largest step (from the first step again, it failed on
            # its way round the corner of a contact starting; from far below it,
            # growing back by 1.5 a point took more points than the failures it saved).
            # In contact d and E bend less than before it, so the largest step leaves
            # the points there as accurate to interpolate linearly as those before
            # contact, far inside the error bars: on the Volvox traces (w = 0.8, 0.9;
            # the error from the second differences) a median 2.6e-5 / 4.4e-6 in d and
            # 1.8e-5 / 6.0e-6 in E (at most 2.1e-5) in contact, against 8.2e-5 /
            # 1.1e-4 in d and 1.4e-5 / 1.8e-5 in E (at most 2.9e-5) before it, and
            # error bars of a median 4.7e-3 in d and 2.4e-4 in E in contact (w = 0.9)
            step = next_step(fol, sysm_W, at, max(o.min_step, 0.5 * first_step), max_step,
                             step)
    st_end = fol.states[-1]
    if reason == "reached" and _changed(piece.system, geom, st_end.w):
        sysm = piece.system  # the end point was not seen by on_point: with its new
        piece, again = _rebuild(sysm, geom, _union(sysm, geom, st_end.w, st_end.w),  # ones
                                st_end.w, float(stop), span)           # it is solved again
        if again is None:
            reason = f"no solution at {param} = {stop:g} with the contact candidates of the end"
        else:
            del br.points[-1], info[-1], states[-1]
            _add_point(br, piece.system, geom, again, None, info, states)
    reached = reason == "reached"
    br.stopped = (limit_msg or f"reached {param} = {stop:g}") if reached else reason
    br.complete = reached
    detail = [p.pop("state") for p in info]
    br.contact = {"spec": asdict(spec), "smoothing": SMOOTHING,
                  "events": _events(br, info), "points": info, "states": detail}
    br.states = states if o.shapes else []
    br.seconds = time.perf_counter() - t_start
    tol = spec.tol * float(np.min(geom.thickness(base.pvec(float(stop)))[0]))
    bad = [i for i, p in enumerate(br.points) if p.min_gap < -tol or p.self_intersects]
    if bad:
        warnings.warn(f"trace with contact: {len(bad)} of {len(br.points)} points fail the "
                      f"independent geometric check (first at {param} = "
                      f"{br.points[bad[0]].value:.6g}, min gap {br.points[bad[0]].min_gap:.3g})",
                      CasshellWarning, stacklevel=3)
    return br


def _closed(sysm: ContactSystem, geom, w: np.ndarray) -> bool:
    """Whether a candidate at w that the system does not hold is closed (gap <= 0)."""
    rt, zt = sysm.positions(w)
    h, _ = geom.thickness(sysm.base.pvec(float(w[-1])))
    have = {g.key() for g in sysm.gaps}
    new = [g for g in geom.candidates(rt, zt, h, previous=sysm.gaps) if g.key() not in have]
    return bool(new) and bool(np.any(geom.gap_values(new, rt, zt, h) <= 0))


def _union(sysm: ContactSystem, geom, w_new: np.ndarray, w_at: np.ndarray) -> list:
    """The candidates at w_new and at w_at, and the system's own that are still within
    twice the margin, that are open at w_at (where the equations are rebuilt), or
    closed by less than CLOSED times the thickness (a pair the search missed while it
    closed, behind a node's nearer ones: the solve opens it), and, for self gaps, whose
    node projects onto their segment there."""
    out, keys = [], set()
    rt, zt = sysm.positions(w_at)
    h, _ = geom.thickness(sysm.base.pvec(float(w_at[-1])))
    for w in ((w_new, w_at) if w_new is not w_at else (w_at,)):
        r, z = sysm.positions(w)
        hh, _ = geom.thickness(sysm.base.pvec(float(w[-1])))
        for g in geom.candidates(r, z, hh, previous=sysm.gaps):
            if g.key() not in keys:
                out.append(g)
                keys.add(g.key())
    fresh = set(keys)  # found by the search: kept however far they moved
    for g in sysm.gaps:
        if g.key() not in keys:
            out.append(g)
            keys.add(g.key())
    out = [g for g in out if _in_region(g, rt, zt)]
    if not out:
        return out
    gl = geom.line_gaps(out, rt, zt, h)
    hn = h[[g.node for g in out]]
    return [g for g, v, hh in zip(out, gl, hn)
            if v > -CLOSED * hh and (g.key() in fresh or v < 2 * geom.spec.margin * hh)]


def _in_region(g, rt, zt) -> bool:
    """Whether a self gap's node still projects onto its segment (the other kinds:
    always)."""
    if g.kind != "self":
        return True
    X, A, B = (np.array([rt[p], zt[p]]) for p in g.points)
    t = B - A
    u = float((X - A) @ t / (t @ t))
    return -1e-9 <= u <= 1 + 1e-9


def _nu0(gh: np.ndarray) -> np.ndarray:
    """The force the smoothed condition gives a candidate of scaled gap gh > 0."""
    return SMOOTHING**2 / np.maximum(gh, 1e-300)


def _polish(piece: _Piece, w: np.ndarray, mu: float) -> State | None:
    """The solution at mu from w: w itself where the system accepts it as it is (a
    state carried over to new candidates whose forces change it by less than the
    tolerances), else the corrector of the bordered equations with the parameter held
    at mu (its state has dF/dmu and the factorisation that the first tangent of the
    curve starts from); where that fails, Newton at the fixed parameter first and the
    corrector from there."""
    cont = piece.cont
    w = np.array(w, dtype=float)
    w[-1] = mu
    t0 = time.perf_counter()
    P = piece.system.evaluate(w)
    if piece.system.check(w, P).ok:
        return State(w, P, 0, time.perf_counter() - t0)
    new = cont.correct(w, w, cont.unit_mu(), 0.0)  # (the same equations at mu)
    if new is None:  # from farther: Newton at the fixed parameter first
        st = cont.solve_at(w)
        if st is None:
            return None
        new = cont.correct(st.w, st.w, cont.unit_mu(), 0.0)
    if new is not None and abs(new.w[-1] - mu) > 1e-9 * max(1.0, abs(mu)):
        return None
    return new


def _rebuild(sysm: ContactSystem, geom, new, w: np.ndarray, mu: float, span: float):
    """The equations with the candidates ``new`` at the state w of ``sysm`` (the forces
    carried over) and their solution at mu (None if Newton fails)."""
    rt, zt = sysm.positions(w)
    h, _ = geom.thickness(sysm.base.pvec(float(w[-1])))
    gh = geom.line_gaps(new, rt, zt, h) / h[[g.node for g in new]]
    nu = _carry(sysm, w, new, gh)
    zeta = sysm.zeta_of(w)
    piece = _Piece(sysm.base, geom, new, zeta, span, hard=sysm._hard)
    st = _polish(piece, piece.system.extend(sysm.base_w(w), nu=nu, zeta=zeta), mu)
    have = {g.key() for g in sysm.gaps}
    closed = np.array([x <= 0 and g.key() not in have for g, x in zip(new, gh)], dtype=bool)
    if st is None and closed.any():  # a closed candidate that the large force did not
        # open: from the largest force of the gaps in contact, then the crossing one
        held = sysm.nu_of(w)
        for start in ((float(np.max(held)),) if len(held) else ()) + (SMOOTHING,):
            again = nu.copy()
            again[closed] = start
            st = _polish(piece, piece.system.extend(sysm.base_w(w), nu=again, zeta=zeta), mu)
            if st is not None:
                break
    return piece, st


def _changed(sysm: ContactSystem, geom: ContactGeometry, w: np.ndarray) -> bool:
    """Whether the equations should be rebuilt at w: a new candidate within the margin,
    or a self gap within the margin whose node has slid past its segment's end (beyond
    it the segment's line is not the sheet)."""
    rt, zt = sysm.positions(w)
    h, _ = geom.thickness(sysm.base.pvec(float(w[-1])))
    new = geom.candidates(rt, zt, h, previous=sysm.gaps)
    have = {g.key() for g in sysm.gaps}
    if any(g.key() not in have for g in new):
        return True
    if not sysm.gaps:
        return False
    vals = geom.line_gaps(sysm.gaps, rt, zt, h)
    return any(v < geom.spec.margin * h[g.node] and not _in_region(g, rt, zt)
               for g, v in zip(sysm.gaps, vals))


def _carry(sysm: ContactSystem, w: np.ndarray, new, gh: np.ndarray) -> np.ndarray:
    """Forces for the new candidates: the old gap's; a node's gap that is gone passes its
    force to the node's new gap in contact (a sliding node); else the smoothed force of
    its gap."""
    nu = dict(zip([g.key() for g in sysm.gaps], sysm.nu_of(w)))
    by_node = {}  # the forces of the gaps that are gone, by node
    kept = {g.key() for g in new}
    for g, v in zip(sysm.gaps, sysm.nu_of(w)):
        if g.kind in ("self", "node") and g.key() not in kept:
            by_node[g.node] = max(by_node.get(g.node, 0.0), float(v))
    out = []
    for g, x in zip(new, gh):
        if g.key() in nu:
            out.append(nu[g.key()])
        elif g.kind in ("self", "node") and g.node in by_node and x < 1e-3:
            out.append(by_node[g.node])
        else:  # (a candidate taken in closed, CLOSED: a large force, which opens it)
            out.append(float(_nu0(np.array([max(x, 1e-12)]))[0]))
    return np.array(out)


def _point(sysm: ContactSystem, geom, st: State, tau, quantities: bool = True):
    """The branch point of a state (None without ``quantities``), its unknowns,
    positions and node thicknesses."""
    base = sysm.base
    x = sysm.x_of_w(st.w)
    mu = float(st.w[-1])
    rt, zt = sysm.positions(st.w)
    h, _ = geom.thickness(base.pvec(mu))
    if not quantities:
        return None, x, rt, zt, h
    q = evaluate_state(base.disc, base.nodes, base.pvec(mu), x, contact=False)
    chk = contact_check(rt, zt, h, geom.poles)
    P = st.kkt
    acc = sysm.check(st.w, P)
    pt = BranchPoint(value=mu, value_mesh=mu, energy=q.energy, d=q.d, error=ErrorEstimate(),
                     energy_mesh=q.energy, d_mesh=q.d, energy_split_mesh=q.split,
                     converged=acc.ok, iterations=st.iterations, seconds=st.seconds,
                     n_negative=sysm.n_negative(P, st.w),
                     dvalue=math.nan if tau is None else float(tau[-1]),
                     residual=float(np.max(np.abs(P.F))), stationarity=acc.stationarity,
                     self_intersects=chk["self_intersects"],
                     interpenetrates=chk["interpenetrates"], min_gap=chk["min_gap"])
    return pt, x, rt, zt, h


def _add_point(br, sysm: ContactSystem, geom, st, tau, info, states, pt=None):
    made, x, rt, zt, h = _point(sysm, geom, st, tau, quantities=pt is None)
    br.points.append(pt if pt is not None else made)
    nu = sysm.nu_of(st.w)
    gh = np.asarray(st.kkt.gap_values) / (h[[g.node for g in sysm.gaps]] if sysm.gaps else 1.0)
    strong = sysm.strong(st.w, st.kkt)
    forces = sysm.forces(st.w)
    nodal, pressure = sysm.pressures(st.w, strong)
    info.append({"in_contact": len(strong), "candidates": len(nu),
                 "force": float(np.sum(forces[strong])) if strong else 0.0,
                 "max_pressure": float(np.max(pressure)) if strong else 0.0,
                 "gaps": {g.key(): (float(gh[a]), float(nu[a])) for a, g in enumerate(sysm.gaps)}})
    lam = sysm.base.kkt.z.multipliers(st.w[:sysm.N]).copy()
    states.append((x, lam))
    info[-1]["state"] = {"thickness": h, "pressure": pressure, "nodal_pressure": nodal,
                         "gaps": [[g.kind, g.node, g.segment, float(f)]
                                  for a, (g, f) in enumerate(zip(sysm.gaps, forces)) if a in strong],
                         "zeta": sysm.zeta_of(st.w)}


def _events(br, info) -> list[dict]:
    """Where a gap's force overtakes its scaled gap (contact) or falls below it
    (release), between consecutive points (linear interpolation in the branch's
    parameter and d).  A gap that is a candidate at one of the two points only (the
    candidates were rebuilt between them) makes an event there if it is in contact and
    its node has no gap in contact at the other point (a node that slides onto the
    next segment, its old gap released and its new one in contact, makes none): at the
    point where it is in contact, the bracket's end (``"bracket"``: the two values)."""
    out = []
    for i in range(1, len(info)):
        a, b = info[i - 1]["gaps"], info[i]["gaps"]
        pa, pb = br.points[i - 1], br.points[i]
        for key in set(a) & set(b):
            fa = a[key][1] - a[key][0]
            fb = b[key][1] - b[key][0]
            if (fa > 0) != (fb > 0):
                u = fa / (fa - fb)
                out.append({"kind": "contact" if fb > 0 else "release", "gap": list(key),
                            "value": pa.value + u * (pb.value - pa.value),
                            "d": pa.d + u * (pb.d - pa.d), "after": i})
        touching_a, touching_b = ({key[1] for key, (gh, nu) in g.items() if nu > gh}
                                  for g in (a, b))
        for kind, here, there, other in (("contact", b, a, touching_a),
                                         ("release", a, b, touching_b)):
            for key in set(here) - set(there):
                gh, nu = here[key]
                if nu > gh and key[1] not in other:
                    out.append({"kind": kind, "gap": list(key), "value": pb.value, "d": pb.d,
                                "after": i, "bracket": [pa.value, pb.value]})
    out.sort(key=lambda e: (e["after"], e["value"]))
    for p in info:  # the per-gap detail is what the events came from: not kept
        p.pop("gaps", None)
    return out


def contact_solution(br, index: int = -1):
    """The :class:`~casshell.results.Solution` of point ``index`` of a branch traced with
    contact (one mesh: mesh values, no error bar), with its thickness and contact
    pressure."""

    if not br.states or not br.contact or "states" not in br.contact:
        raise InputError("the branch has no states with contact: trace it with contact=True "
                         "and shapes=True (or load it saved with its states)")
    pt = br.points[index]
    x, _ = br.states[index]
    detail = br.contact["states"][index]
    sc, md = br.scene, br.model
    p = {**br.params, br.param: pt.value}
    if br.derived:
        p = sc.path(br.params, br.param, br.derived).values(pt.value)
    forces = [g[3] for g in detail["gaps"]]
    contact = {"spec": br.contact["spec"], "smoothing": br.contact["smoothing"],
               "gaps": detail["gaps"], "force": float(sum(forces)),
               "in_contact": len(forces), "zeta": detail["zeta"],
               "events": [e for e in br.contact["events"]
                          if e["after"] <= (index % len(br.points))],
               "pressure": np.asarray(detail["pressure"]),
               "nodal_pressure": np.asarray(detail.get("nodal_pressure", detail["pressure"])),
               "pressure_width": PRESSURE_WIDTH}
    message = ("solved with contact by continuation in "
               f"{br.param} from {br.points[0].value:g} on one mesh (n = {br.n}): mesh values, "
               f"no error bar")
    return state_solution(sc, md, p, br.n, br.nodes, x, pt, message,
                          {"contact": True, "trace": br.param}, error=ErrorEstimate(),
                          energy_mesh=pt.energy, d_mesh=pt.d, converged=pt.converged,
                          iterations=pt.iterations, seconds=br.seconds,
                          stationarity=pt.stationarity,
                          thickness=np.asarray(detail["thickness"]), contact=contact)
