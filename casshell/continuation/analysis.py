"""Analysis of traced branches: coexisting equilibria, the lowest-energy path, Maxwell points.

A branch with folds is split into segments, each monotone in the parameter; at a
parameter value every segment that spans it holds one equilibrium.  Equilibria between
traced points are computed exactly (Newton on the KKT equations at that value, from
the nearest traced state), not interpolated.  The lowest-energy path follows, at each
value, the equilibrium of least energy; where it switches segment is a Maxwell point,
located by the secant method on the energy difference to ~1e-10 in the parameter.
Maxwell points are distinct from the folds: between a Maxwell point and a fold the
higher-energy equilibrium is metastable (hysteresis).

For an extrapolated branch (traced on nested meshes, ``Branch.levels``) every
equilibrium and Maxwell point is computed on each mesh from that mesh's states and
extrapolated, with error bars, as :func:`casshell.solve` does.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..results import ErrorEstimate
from ..solvers.extrapolation import Level, estimate, extrapolate
from .branch import Branch, Maxwell
from .core import Continuer, State
from .system import ShellSystem

__all__ = ["Equilibrium", "equilibria_at", "equilibria_on_grid", "lowest_path", "maxwell_points",
           "lowest_d_has_lowest_energy"]


@dataclass
class Equilibrium:
    """One equilibrium at a parameter value: which segment of which branch, its d,
    energy and stability, and whether it is the global minimum among those known."""

    value: float
    branch: int
    segment: int
    d: float
    energy: float
    n_negative: int
    lowest: bool = False
    error: ErrorEstimate = ErrorEstimate()  # error bars of d and energy
    d_mesh: float = float("nan")  # the values on the finest mesh
    energy_mesh: float = float("nan")
    energy_split_mesh: dict | None = None  # stretch, couple, bend on the finest mesh
    self_intersects: bool = False  # the finest mesh's shape check
    interpenetrates: bool = False
    min_gap: float = float("nan")

    @property
    def stable(self) -> bool:
        return self.n_negative == 0


class _Solver:
    """Newton solves at fixed parameter on the segments of one branch."""

    def __init__(self, br: Branch):
        if not br.states or len(br.states) != len(br.points):
            raise InputError("this analysis needs the branch's states: trace with shapes=True")
        if br.nodes is None:
            raise InputError("this analysis needs the branch's mesh (nodes)")
        self.br = br
        self.system = ShellSystem(br.scene, br.model, br.param, br.params, br.n, nodes=br.nodes,
                                  derived=tuple(br.derived))
        self.cont = Continuer(self.system)
        self.segments = br.segments()
        self.values = br.mesh_values()
        # each segment reaches the folds at its ends, beyond its last traced points
        fold_at = {f.after: f for f in br.folds}
        self.ranges, self.fold_ends = [], []
        for i, j in self.segments:
            folds = [(fold_at[a], end) for a, end in ((i, i), (j + 1, j)) if a in fold_at]
            ends = [self.values[i], self.values[j]] + [
                f.value_mesh if math.isfinite(f.value_mesh) else f.value for f, _ in folds]
            self.ranges.append((min(ends), max(ends)))
            self.fold_ends.append(folds)  # (fold, the segment's traced point beside it)

    def state(self, i: int) -> State:
        x, lam = self.br.states[i]
        return self.system.state_at(x, lam, self.values[i])

    def spanning(self, mu: float) -> list[int]:
        return [k for k, (lo, hi) in enumerate(self.ranges) if lo <= mu <= hi]

    def solve(self, seg: int, mu: float):
        """(branch point, nodal tangent angles) of the equilibrium of segment ``seg`` at
        mu, by Newton from the nearest traced state; None if Newton fails or, between
        the last traced point and a fold, reaches the other side of the fold (another
        stability than the segment's)."""
        i, j = self.segments[seg]
        idx = i + int(np.argmin(np.abs(self.values[i:j + 1] - mu)))
        st = self.cont.fixed(self.state(idx), mu)
        if st is None:
            return None
        pt, (x, _) = self.system.point(st, None, eigenvalues=False)
        lo, hi = sorted((self.values[i], self.values[j]))
        if not lo <= mu <= hi:  # between the last traced point and a fold: the segment's
            end = self.br.points[idx]  # side of it (stability and d), else another one
            if pt.n_negative < 0 or pt.n_negative != end.n_negative:
                return None
            for f, k in self.fold_ends[seg]:
                fd = f.d_mesh if math.isfinite(f.d_mesh) else f.d
                if k == idx and (pt.d - fd) * (self.br.points[k].d - fd) < 0:
                    return None
        return pt, self.system.disc.split(x).psit


def _solvers(br: Branch) -> list[_Solver]:
    """One solver per mesh of the branch, finest first."""
    return [_Solver(br)] + [_Solver(lv) for lv in br.levels]


def _levels(solvers, seg: int, mu: float) -> list[Level]:
    out = []
    for s in solvers:
        found = s.solve(seg, mu)
        if found is None:
            break
        pt, psit = found
        out.append((pt, Level(s.br.n, pt.energy, pt.d, psit)))
    return out


def equilibria_at(branches: Branch | list[Branch], value: float) -> list[Equilibrium]:
    """Every equilibrium known on the branches at parameter ``value``, with energy and
    stability (extrapolated, with error bars, for branches traced on nested meshes);
    the one of least energy is flagged ``lowest``.  On a branch traced with contact
    they are interpolated along its pieces between folds (docs/model.md, 7b)."""
    branches = [branches] if isinstance(branches, Branch) else list(branches)
    return _equilibria([_solvers_of(br) for br in branches], value)


def equilibria_on_grid(branches: Branch | list[Branch], values) -> list[list[Equilibrium]]:
    """:func:`equilibria_at` at each of ``values`` (the solvers built once)."""
    branches = [branches] if isinstance(branches, Branch) else list(branches)
    solvers = [_solvers_of(br) for br in branches]
    return [_equilibria(solvers, float(v)) for v in values]


def _solvers_of(br: Branch):
    """The Newton solvers of a branch's meshes, or the branch itself if it was traced
    with contact (its equilibria are interpolated, never re-solved without contact)."""
    return br if getattr(br, "contact", None) is not None else _solvers(br)


def along_segments(b: Branch, value: float) -> list[tuple[int, int, float, float]]:
    """Where each piece of a branch between its folds (:meth:`Branch.pieces`) passes ``value``:
    (piece, the point before, d, E), d and E interpolated linearly between the two
    points."""
    vals, E, d = b.values(), b.column("energy"), b.column("d")
    out = []
    for k, i, j in b.pieces():
        v = vals[i:j + 1]
        lo, hi = sorted((v[0], v[-1]))
        if not lo <= value <= hi or j == i:
            continue
        a = i + int(np.nonzero((v[:-1] - value) * (v[1:] - value) <= 0)[0][0])
        u = 0.0 if vals[a + 1] == vals[a] else (value - vals[a]) / (vals[a + 1] - vals[a])
        out.append((k, a, float(d[a] + u * (d[a + 1] - d[a])),
                    float(E[a] + u * (E[a + 1] - E[a]))))
    return out


def contact_chain(br: Branch) -> list[Branch]:
    """The coarser traces of a branch traced with contact (``br.levels``: n/2, then
    n/4) that have as many folds as it, in order, up to the first that has not: the
    meshes its error bars come from (``contact_bar``)."""
    out = []
    for lv in br.levels:
        if len(lv.folds) != len(br.folds):
            break
        out.append(lv)
    return out


def contact_bar(values) -> float:
    """The error bar of a value with contact from its values on n, n/2 (, n/4): the
    largest difference between consecutive meshes (no order of convergence assumed: the
    nodes that carry the contact forces change with the mesh, and one difference alone
    can be small by chance)."""
    v = [float(x) for x in values]
    return max(abs(a - b) for a, b in zip(v, v[1:]))


def _interpolated_equilibria(br: Branch, value: float) -> list[Equilibrium]:
    """The equilibria of a branch traced with contact at ``value``: d and E interpolated
    linearly between the traced points on either side along each piece between folds
    that spans it (not between a piece's last point and its fold); stability and the
    shape check those of both points (n_negative -1 where they differ); with coarser
    levels (``levels=2``: n/2, 3: n/2 and n/4) the error bar is :func:`contact_bar` of
    the same interpolation on each, piece by piece where they have the same folds
    (method ``"interpolated, contact-2"`` or ``"-3"``), else none (``"interpolated"``)."""
    fine = along_segments(br, value)
    chain = contact_chain(br)
    by_level = [{k: (dd, ee) for k, _, dd, ee in along_segments(lv, value)} for lv in chain]
    out = []
    for k, a, dd, ee in fine:
        p, q = br.points[a], br.points[a + 1]
        hits = [b[k] for b in by_level if k in b]
        if chain and len(hits) == len(chain):
            err = ErrorEstimate(method=f"interpolated, contact-{len(chain) + 1}",
                                d=contact_bar([dd] + [h[0] for h in hits]),
                                energy=contact_bar([ee] + [h[1] for h in hits]))
        else:
            err = ErrorEstimate(method="interpolated")
        out.append(Equilibrium(value, 0, k, dd, ee,
                               p.n_negative if p.n_negative == q.n_negative else -1, error=err,
                               d_mesh=dd, energy_mesh=ee,
                               self_intersects=bool(p.self_intersects or q.self_intersects),
                               interpenetrates=bool(p.interpenetrates or q.interpenetrates),
                               min_gap=float(min(p.min_gap, q.min_gap))))
    return out


def _equilibria(solvers_of: list, value: float) -> list[Equilibrium]:
    out = []
    for b, solvers in enumerate(solvers_of):
        if isinstance(solvers, Branch):  # traced with contact
            for e in _interpolated_equilibria(solvers, value):
                e.branch = b
                out.append(e)
            continue
        for seg in solvers[0].spanning(value):
            found = _levels(solvers, seg, value)
            if not found:
                continue
            pt = found[0][0]
            levels = [lv for _, lv in found]
            energy, d, err, _ = estimate(*(levels + [None, None])[:3])
            out.append(Equilibrium(value, b, seg, d, energy, pt.n_negative, error=err,
                                   d_mesh=pt.d, energy_mesh=pt.energy,
                                   energy_split_mesh=dict(pt.energy_split_mesh or {}),
                                   self_intersects=bool(pt.self_intersects),
                                   interpenetrates=bool(pt.interpenetrates),
                                   min_gap=float(pt.min_gap)))
    if out:
        min(out, key=lambda e: e.energy).lowest = True
    return out


def barriers_between(eqs) -> list[dict]:
    """The energy barriers between coexisting equilibria (anything with ``d``,
    ``energy``, ``n_negative`` and ``error``): for every index-1 saddle whose
    neighbours in d are stable, the rise from each of them to it, with the sum of the
    energies' error bars (NaN where one has none): [{"saddle_d", "from_d", "barrier",
    "error", "side"}], ``side`` "below" or "above" the saddle in d."""
    eqs = sorted(eqs, key=lambda e: e.d)
    out = []
    for i in range(1, len(eqs) - 1):
        s = eqs[i]
        if s.n_negative != 1:
            continue
        for side, m in (("below", eqs[i - 1]), ("above", eqs[i + 1])):
            if m.n_negative == 0:
                out.append({"saddle_d": s.d, "from_d": m.d, "barrier": s.energy - m.energy,
                            "error": float(s.error.energy + m.error.energy), "side": side})
    return out


def barriers_along(br: Branch, values) -> list[dict]:
    """The barriers of :func:`barriers_between` at each of ``values`` of a branch's
    parameter, from its coexisting equilibria (:func:`equilibria_on_grid`): [{"value",
    "below", "above", "error_below", "error_above"}] (the rise from the less and from
    the more invaginated minimum; NaN where there is no such saddle).  They vanish at
    the folds, where the saddle meets a minimum.  ``br``: the branch (a
    :class:`~casshell.Branch`, with states); ``values``: its parameter's values."""
    out = []
    for v, eqs in zip(values, equilibria_on_grid(br, values)):
        row = {"value": float(v), "below": math.nan, "above": math.nan,
               "error_below": math.nan, "error_above": math.nan}
        for b in barriers_between(eqs):
            row[b["side"]] = b["barrier"]
            row["error_" + b["side"]] = b["error"]
        out.append(row)
    return out


def _segment_curves(br: Branch):
    vals, E, d = br.values(), br.column("energy"), br.column("d")
    for k, (i, j) in enumerate(br.segments()):
        v, e, dd = vals[i:j + 1], E[i:j + 1], d[i:j + 1]
        order = np.argsort(v)
        yield k, v[order], e[order], dd[order]


def lowest_path(br: Branch, grid: np.ndarray | None = None) -> list[dict]:
    """The lowest-energy equilibrium of the branch ``br`` at each value of ``grid``
    (default: the traced values), by interpolation along the segments: [{value, d,
    energy, segment}]."""
    curves = list(_segment_curves(br))
    grid = np.unique(br.values()) if grid is None else np.asarray(grid, float)
    out = []
    for mu in grid:
        best = None
        for k, v, e, dd in curves:
            if v[0] <= mu <= v[-1]:
                cand = (float(np.interp(mu, v, e)), float(np.interp(mu, v, dd)), k)
                if best is None or cand[0] < best[0]:
                    best = cand
        if best is not None:
            out.append({"value": float(mu), "energy": best[0], "d": best[1], "segment": best[2]})
    return out


def maxwell_points(br: Branch, tol: float = 1e-10) -> list[Maxwell]:
    """Values where the lowest-energy equilibrium switches segment, located by the
    secant method on the exact energy difference of the two equilibria; for a branch
    traced on nested meshes, located on each mesh and extrapolated (error bars of the
    value and the energy in ``error``).  A branch traced with contact: where the
    energies interpolated along the two segments cross (its equilibria are not
    re-solved without contact), ``error.method`` ``"interpolated"``.  ``br``: the
    branch; ``tol``: the secant method's tolerance in the parameter."""
    if getattr(br, "contact", None) is not None:
        out = _maxwell_interpolated(br)
        others = []  # (coarser traces with contact: the error bars, contact_bar)
        for lv in br.levels:
            other = _maxwell_interpolated(lv)
            if len(other) != len(out):
                break
            others.append(other)
        if others:
            for m, *qs in zip(out, *others):
                m.error = ErrorEstimate(method=f"interpolated, contact-{len(others) + 1}",
                                        value=contact_bar([m.value] + [q.value for q in qs]),
                                        energy=contact_bar([m.energy] + [q.energy for q in qs]))
        return out
    found = [_maxwell_on(b, tol) for b in [br] + list(br.levels)]
    if len(found) == 1 or any(len(f) != len(found[0]) for f in found):
        return found[0]
    out = []
    for pts in zip(*found):
        value, ev, method = extrapolate([m.value for m in pts])
        energy, ee, _ = extrapolate([m.energy for m in pts])
        d_from = extrapolate([m.d_from for m in pts])[0]
        d_to = extrapolate([m.d_to for m in pts])[0]
        out.append(Maxwell(value, energy, d_from, d_to,
                           error=ErrorEstimate(method=method, value=ev, energy=ee)))
    return out


def _maxwell_interpolated(br: Branch) -> list[Maxwell]:
    """Maxwell points from the traced points alone: the crossing of the energies
    interpolated (linearly) along the two segments between which the lowest path
    switches."""
    curves = {k: (v, e, dd) for k, v, e, dd in _segment_curves(br)}
    path = lowest_path(br)
    out = []
    for a, b in zip(path[:-1], path[1:]):
        if a["segment"] == b["segment"]:
            continue
        (va, ea, da), (vb, eb, db) = curves[a["segment"]], curves[b["segment"]]
        lo, hi = max(a["value"], va[0], vb[0]), min(b["value"], va[-1], vb[-1])

        def gap(mu):
            return float(np.interp(mu, va, ea) - np.interp(mu, vb, eb))

        if not lo < hi or gap(lo) * gap(hi) > 0:
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if gap(lo) * gap(mid) <= 0:
                hi = mid
            else:
                lo = mid
        mu = 0.5 * (lo + hi)
        out.append(Maxwell(mu, float(np.interp(mu, va, ea)), float(np.interp(mu, va, da)),
                           float(np.interp(mu, vb, db)), error=ErrorEstimate(method="interpolated")))
    return out


def _maxwell_on(br: Branch, tol: float) -> list[Maxwell]:
    """Maxwell points on the finest mesh of ``br`` alone."""
    path = lowest_path(br)
    if len(path) < 2:
        return []
    solver = None
    out = []
    for a, b in zip(path[:-1], path[1:]):
        if a["segment"] == b["segment"]:
            continue
        solver = solver or _Solver(br)
        sa, sb = a["segment"], b["segment"]

        def diff(mu):
            fa, fb = solver.solve(sa, mu), solver.solve(sb, mu)
            if fa is None or fb is None:
                return None
            pa, pb = fa[0], fb[0]
            return pa.energy - pb.energy, pa, pb

        x0, x1 = a["value"], b["value"]
        r0, r1 = diff(x0), diff(x1)
        if r0 is None or r1 is None:
            continue
        for _ in range(60):
            f0, f1 = r0[0], r1[0]
            if f1 == f0:
                break
            x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
            lo, hi = sorted((a["value"], b["value"]))
            x2 = min(max(x2, lo), hi)
            r2 = diff(x2)
            if r2 is None:
                break
            x0, r0, x1, r1 = x1, r1, x2, r2
            if abs(x1 - x0) < tol * max(1.0, abs(x1)):
                break
        _, pa, pb = r1
        out.append(Maxwell(value=float(x1), energy=float(pb.energy), d_from=float(pa.d),
                           d_to=float(pb.d)))
    return out


def lowest_d_has_lowest_energy(br: Branch) -> list[dict]:
    """The paper's statement, checked at every traced value where several equilibria
    coexist: is the equilibrium with the lowest d the one with the lowest energy?"""
    curves = list(_segment_curves(br))
    out = []
    for mu in np.unique(br.values()):
        eq = [(float(np.interp(mu, v, e)), float(np.interp(mu, v, dd)))
              for _, v, e, dd in curves if v[0] <= mu <= v[-1]]
        if len(eq) < 2:
            continue
        by_e = min(eq, key=lambda q: q[0])
        by_d = min(eq, key=lambda q: q[1])
        out.append({"value": float(mu), "n": len(eq), "holds": by_e == by_d,
                    "energy_gap": float(sorted(q[0] for q in eq)[1] - by_e[0])})
    return out
