"""Branch switching: the branch that crosses a traced one at a bifurcation.

A trace records the bifurcations it passes (:class:`~casshell.continuation.branch.
Bifurcation`: the inertia changes without a fold, or the branch folds without an
inertia change; :mod:`casshell.continuation.core`).  :func:`switch_branch` relocates
one on the branch's finest mesh from the states either side of it, takes the null
vector phi of the bordered matrix there (the direction of the crossing branch, in the
null space of [J, F_mu] and orthogonal to the traced branch), steps off along
``side * phi`` and traces the crossing branch by pseudo-arclength continuation, on the
same nested meshes as its parent (its first point, the bifurcation, with the parent's
extrapolated values), until its own next bifurcation (where it meets its parent again,
or a secondary one), the end of the parent's range or a given ``stop``.  A bifurcation
where the traced branch turns (it meets its parent) is not switched at: the branch to
switch to there is the parent.
At a pitchfork the two sides are the two halves of the bifurcated branch (mirror
images of each other where a symmetry breaks); at a transcritical point they go to
either side of it in the parameter.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import InputError, SolverError
from .branch import Branch
from .core import Continuer
from .system import ShellSystem
from .trace import _OPTION_NAMES, TraceOptions, _trace_arclength, constriction_value

__all__ = ["switch_branch"]

_FIRST_STEPS = 8  # halvings of the first step off the bifurcation before giving up


def switch_branch(branch: Branch, which: int = 0, side: int = 1, stop: float | None = None,
                  *, options: TraceOptions | None = None, **kw) -> Branch:
    """The branch crossing ``branch`` at its bifurcation ``which`` (an index into
    ``branch.bifurcations``), traced from there (module docstring).

    Parameters
    ----------
    branch : Branch
        A traced branch with its states (``shapes=True``, the default) and contact-free.
    which : int
        Which of its bifurcations.
    side : {1, -1}
        Which way to leave along the crossing branch: 1 where d increases (if d does not
        change to first order along it: where the parameter increases; if neither does,
        where its largest component does), -1 the other.
    stop : float, optional
        The parameter value to trace to (default: the end of the parent's range that the
        crossing branch heads for); for the large-bending model no farther than its
        constriction limit.
    options, **kw
        :class:`TraceOptions` (default the parent's); keywords override its fields.

    Returns
    -------
    Branch
        Its first point is the bifurcation; ``stopped`` says why it ended (``"reached a
        bifurcation at ..."`` where it meets another branch).
    """
    if not isinstance(branch, Branch):
        raise InputError(f"switch_branch takes a Branch, not {type(branch).__name__}")
    if branch.contact is not None:
        raise InputError("branch switching needs a contact-free branch (contact=False)")
    if not branch.bifurcations:
        raise InputError("the branch has no bifurcations to switch at")
    if isinstance(which, (bool, np.bool_)) or not isinstance(which, (int, np.integer)) \
            or not -len(branch.bifurcations) <= which < len(branch.bifurcations):
        raise InputError(f"which={which!r} is not the index of one of the branch's "
                         f"{len(branch.bifurcations)} bifurcations")
    if side not in (1, -1):
        raise InputError(f"side must be 1 or -1, not {side!r}")
    if not branch.states:
        raise InputError("the branch has no states: trace it with shapes=True (or load it "
                         "from a file saved with states=True)")
    which = int(which)
    b = branch.bifurcations[which]
    if not b.located:
        raise InputError(f"the bifurcation at {branch.param} = {b.value:.6g} was not located "
                         f"(the inertia changes by two there, or its location failed): no "
                         f"branch to switch to")
    if b.turns:
        raise InputError(f"at {branch.param} = {b.value:.6g} the branch turns back where it "
                         f"meets another at a pitchfork: switch at that branch's bifurcation "
                         f"(trace it, then switch_branch on it)")
    if stop is not None and (isinstance(stop, bool) or not isinstance(stop, (int, float))
                             or not math.isfinite(stop)):
        raise InputError(f"stop={stop!r} must be a finite number")
    opt_kw = {k: kw.pop(k) for k in list(kw) if k in _OPTION_NAMES}
    if kw:
        raise InputError(f"unknown argument(s) {', '.join(sorted(kw))}: the crossing branch "
                         f"has its parent's scene, model, parameters and mesh")
    if options is not None and not isinstance(options, TraceOptions):
        raise InputError("options must be a casshell.TraceOptions")
    base = options or branch.options
    o = replace(base if isinstance(base, TraceOptions) else TraceOptions(), **opt_kw)
    if o.method != "arclength":
        o = replace(o, method="arclength")
    sc, md, param = branch.scene, branch.model, branch.param
    values = branch.mesh_values()
    span = float(np.ptp(values)) or 1.0
    system = ShellSystem(sc, md, param, branch.params, branch.n, o.mesh, nodes=branch.nodes,
                         derived=branch.derived)
    cont = Continuer(system, mu_scale=span)
    bp, tau = _relocated(system, cont, branch, b)
    phi, residual = cont.kernel(bp, tau)
    phi = _oriented(system, bp, phi) * side
    ds = o.step if o.step is not None else 0.01
    first = None
    for _ in range(_FIRST_STEPS):
        first = cont.branch_off(bp, phi, ds)
        if first is not None:
            break
        ds *= 0.5
    if first is None:
        raise SolverError(f"could not step off the bifurcation at {param} = {b.value:.6g} "
                          f"(null vector residual {residual:.1e})")
    mu0 = float(bp.w[-1])
    direction = 1.0 if first.w[-1] >= mu0 else -1.0
    heads = "larger" if direction > 0 else "smaller"
    if stop is None:
        stop = float(values.max() if direction > 0 else values.min())
        if (stop - mu0) * direction <= 1e-9 * span:  # the bifurcation is at the parent's end
            stop = mu0 + direction * span
    elif (stop - mu0) * direction <= 1e-9 * span:
        raise InputError(f"the crossing branch on side {side} leaves the bifurcation at "
                         f"{param} = {mu0:.8g} towards {heads} values: stop={stop:g} is not "
                         f"beyond it that way (the other side, side={-side}, may head the "
                         f"other way: at a transcritical point, not at a pitchfork)")
    limit_msg = ""
    p0 = dict(branch.params)
    if md.eta_limit is not None:
        level = md.eta_limit - o.constriction_margin
        lim = constriction_value(sc, p0, param, mu0, float(stop), level, branch.derived)
        if lim is not None:
            if (lim - mu0) * direction <= 1e-9 * span:
                raise InputError(f"the crossing branch heads for {heads} {param} from "
                                 f"{param} = {mu0:.8g}, where max|eta| already reaches the "
                                 f"constriction limit {level:g}")
            stop = lim
            limit_msg = f"stopped at the constriction limit: max|eta| = {level:g} at {param} = {lim:.6g}"
    out = _trace_arclength(sc, md, param, p0, mu0, float(stop), branch.n, o, limit_msg,
                           branch.derived, crossing=(bp, phi, first), nodes=branch.nodes)
    if out.points:  # the first point is the bifurcation: its best values are the parent's
        out.points[0] = replace(out.points[0], value=b.value, d=b.d, energy=b.energy,
                                error=b.error)
    out.switched = {"from": param, "value": b.value, "which": which, "side": side,
                    "null_residual": residual}
    return out


def _relocated(system: ShellSystem, cont: Continuer, br: Branch, b):
    """The bifurcation b of br located again on br's finest mesh, from the states either
    side of it, and the parent's tangent there (that of the point before it)."""
    ends = []
    for i in (b.after - 1, b.after):
        x, lam = br.states[i]
        w = np.append(system.kkt.z_from(x, lam), br.points[i].value_mesh
                      if math.isfinite(br.points[i].value_mesh) else br.points[i].value)
        st = cont.solve_at(w)
        st = cont.fixed(st, float(w[-1])) if st is not None else None
        if st is None:
            raise SolverError(f"the state of point {i} does not solve the branch's equations "
                              f"on its mesh")
        ends.append(st)
    a, c = ends
    chord = c.w - a.w
    ta = cont.tangent(a, chord)
    ds = math.sqrt(float(chord @ (cont.W * chord)))
    found = cont.locate_bifurcation(a, ta, ds)
    if found is None:
        raise SolverError(f"could not locate the bifurcation at {br.param} = {b.value:.6g} again")
    return found, ta


def _oriented(system: ShellSystem, st, phi: np.ndarray) -> np.ndarray:
    """phi with the sign for side 1: d increases along it, or (d stationary to first
    order) the parameter does, or (neither changes to first order) its largest
    component is positive."""
    x = system.x_of(st)
    tx = system.kkt.x_from(phi[:-1], np.zeros(len(system.xfix)))
    grad = system.disc.layout.d_gradient(system.nodes, x)
    dd = float(grad @ tx)
    if abs(dd) > 1e-6 * float(np.abs(grad) @ np.abs(tx)):
        return phi if dd > 0 else -phi
    if abs(phi[-1]) * math.sqrt(system.W[-1]) > 1e-6:
        return phi if phi[-1] > 0 else -phi
    return phi if phi[int(np.argmax(np.abs(phi)))] > 0 else -phi
