"""Analysis of traced branches: coexisting equilibria, the lowest-energy path, Maxwell points.

A branch with folds is split into segments, each monotone in the parameter; at a
parameter value every segment that spans it holds one equilibrium.  Equilibria between
traced points are computed exactly (Newton on the KKT equations at that value, from
the nearest traced state), not interpolated.  The lowest-energy path follows, at each
value, the equilibrium of least energy; where it switches segment is a Maxwell point,
located by the secant method on the energy difference to ~1e-10 in the parameter.
Maxwell points are distinct from the folds: between a Maxwell point and a fold the
higher-energy equilibrium is metastable (hysteresis).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..discrete.mesh import MeshSpec
from ..errors import InputError
from .branch import Branch, Maxwell
from .core import Continuer, State
from .system import ShellSystem

__all__ = ["Equilibrium", "equilibria_at", "lowest_path", "maxwell_points",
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
        mesh = getattr(br.options, "mesh", None)
        self.system = ShellSystem(br.scene, br.model, br.param, br.params, br.n,
                                  mesh if mesh is not None else MeshSpec(), nodes=br.nodes,
                                  derived=tuple(br.derived))
        self.cont = Continuer(self.system)
        self.segments = br.segments()
        self.values = br.values()

    def state(self, i: int) -> State:
        x, lam = self.br.states[i]
        return self.system.state_at(x, lam, self.values[i])

    def spanning(self, mu: float) -> list[int]:
        out = []
        for k, (i, j) in enumerate(self.segments):
            lo, hi = sorted((self.values[i], self.values[j]))
            if lo <= mu <= hi:
                out.append(k)
        return out

    def solve(self, seg: int, mu: float):
        i, j = self.segments[seg]
        idx = i + int(np.argmin(np.abs(self.values[i:j + 1] - mu)))
        st = self.cont.fixed(self.state(idx), mu)
        if st is None:
            return None
        pt, _ = self.system.point(st, None, eigenvalues=False)
        return pt


def equilibria_at(branches: Branch | list[Branch], value: float) -> list[Equilibrium]:
    """Every equilibrium known on the branches at parameter ``value``, with energy and
    stability; the one of least energy is flagged ``lowest``."""
    branches = [branches] if isinstance(branches, Branch) else list(branches)
    out = []
    for b, br in enumerate(branches):
        solver = _Solver(br)
        for seg in solver.spanning(value):
            pt = solver.solve(seg, value)
            if pt is not None:
                out.append(Equilibrium(value, b, seg, pt.d, pt.energy, pt.n_negative))
    if out:
        min(out, key=lambda e: e.energy).lowest = True
    return out


def _segment_curves(br: Branch):
    vals, E, d = br.values(), br.column("energy"), br.column("d")
    for k, (i, j) in enumerate(br.segments()):
        v, e, dd = vals[i:j + 1], E[i:j + 1], d[i:j + 1]
        order = np.argsort(v)
        yield k, v[order], e[order], dd[order]


def lowest_path(br: Branch, grid: np.ndarray | None = None) -> list[dict]:
    """The lowest-energy equilibrium at each value of ``grid`` (default: the traced
    values), by interpolation along the segments: [{value, d, energy, segment}]."""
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
    secant method on the exact energy difference of the two equilibria."""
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
            pa, pb = solver.solve(sa, mu), solver.solve(sb, mu)
            if pa is None or pb is None:
                return None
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
