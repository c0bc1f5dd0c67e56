"""Extrapolated traces: a branch traced on the finest mesh, re-solved on nested meshes.

A trace with ``levels = 3`` (the default) follows the branch by pseudo-arclength
continuation on the mesh of n intervals; every point and every fold is then solved
again on the nested meshes n/2 and n/4 (every other node), by Newton's method from the
restricted finest solution, and the three levels are extrapolated exactly as
:func:`casshell.solve` extrapolates (:mod:`casshell.solvers.extrapolation`), with
the same error bars and the same check that the levels are one equilibrium.

How a point is matched across the meshes depends on where it lies:

* away from folds the coarse solves are at the same parameter value, and d and the
  energy are extrapolated;
* near a fold the parameter is a poor coordinate (the coarse fold is displaced by
  O(h^2) and the coarse branch may not reach the value at all), so the coarse solves
  are at the same d (``d(z) = d*`` replaces the parameter equation), and the parameter
  and the energy are extrapolated.

A fold is located on each coarse mesh as on the finest one, as the zero of the
tangent's parameter component (regula falsi on the arclength), in a narrow bracket of
solves at fixed d around the vertex of k(d), and extrapolated with its error bar.  (The
vertex alone put the fold's d off by up to 1e-7 on a coarse mesh, k(d) being flat
there: an error that does not shrink with h and spoilt the extrapolation.)  The coarse levels are kept as one-mesh branches (``Branch.levels``),
from which :mod:`casshell.continuation.analysis` extrapolates Maxwell points and
coexisting equilibria.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..discrete.mesh import check_resolution, coarsen
from ..discrete.quantities import evaluate_state, light_state
from ..errors import InputError
from ..results import ErrorEstimate
from ..solvers.extrapolation import Level, best_value, estimate
from ..solvers.extrapolation import richardson
from .branch import Branch, BranchPoint, Fold
from .core import Continuer, State
from .system import ShellSystem

__all__ = ["LevelSystem", "nested_systems", "extrapolate_branch", "D_PARAMETRISED", "COORDINATES"]

COORDINATES = ("d", "r")  # branch coordinates of LevelSystem.coordinate

D_PARAMETRISED = 0.3  # |sin| of the (value, d) tangent's angle below which d is the coordinate
_VERTEX_STEPS = (1e-3, 1e-4)  # half-widths in d of the vertex fits near a coarse fold
_BRACKET = 2e-4  # half-width in d of the bracket of its exact location


class LevelSystem:
    """One mesh of a nested trace: its :class:`ShellSystem` and :class:`Continuer`,
    and the restriction of the finest mesh's states to it."""

    def __init__(self, system: ShellSystem, fine: ShellSystem | None = None):
        self.system, self.fine = system, fine or system
        self.cont = Continuer(system)
        self.layout = system.disc.layout

    @property
    def n(self) -> int:
        return self.system.disc.n

    def restrict(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """w = (z, .) on this mesh from the finest mesh's unknowns (interpolated)."""
        f, s = self.fine, self.system
        xc = f.disc.layout.resample(x, f.nodes, self.layout, s.nodes)
        lc = f.disc.layout.resample_multipliers(lam, f.nodes, s.nodes)
        return np.append(s.kkt.z_from(xc, lc), 0.0)

    def coordinate(self, name: str, x: np.ndarray) -> tuple[float, np.ndarray]:
        """A branch coordinate of :data:`COORDINATES` at unknowns x: its value and its
        gradient over x.  ``"d"``: the posterior displacement; ``"r"``: the mean
        radius (1/L) integral of rt ds (trapezoidal), a second physical coordinate for
        where d is stationary along a branch."""
        s = self.system
        if name == "d":
            return s.disc.d(s.nodes, x), s.disc.layout.d_gradient(s.nodes, x)
        if name == "r":
            h = np.diff(s.nodes)
            wts = np.zeros(len(s.nodes))
            wts[:-1] += 0.5 * h
            wts[1:] += 0.5 * h
            wts /= s.nodes[-1] - s.nodes[0]
            u = self.layout.split(x)
            return float(wts @ u.rt), self.layout.join(wts, np.zeros_like(wts), np.zeros(len(h)))
        raise InputError(f"unknown branch coordinate {name!r} (one of {COORDINATES})")

    def constraint(self, name: str, target: float):
        """The constraint coordinate(z) = target, as (value, gradient over w)."""
        s = self.system
        zero = np.zeros(s.m + 1)

        def constraint(w):
            value, grad = self.coordinate(name, s.x_of_w(w))
            return value - target, np.concatenate([grad[s.kkt.free_idx], zero])

        return constraint

    def tangent_in(self, st: State, name: str = "d") -> np.ndarray:
        """dw/dc along the branch at st parametrised by the coordinate c = ``name``:
        [J, F_mu; grad c, 0] tau = e (exact; st needs F_mu)."""
        _, row = self.constraint(name, 0.0)(st.w)
        e = np.zeros(len(st.w))
        e[-1] = 1.0
        near, st.near = st.near, None
        return self.cont._solve_bordered(st.kkt, row, e, near=near)

    def d_slope(self, st: State) -> float:
        """d(mu)/dd along the branch at st parametrised by d: the parameter component of
        the tangent from [J, F_mu; grad d, 0] tau = e (exact; st needs F_mu)."""
        return float(self.tangent_in(st, "d")[-1])

    def at_value(self, w0: np.ndarray, mu: float) -> State | None:
        w0 = w0.copy()
        w0[-1] = mu
        return self.cont.solve_at(w0)

    def at_d(self, w0: np.ndarray, mu0: float, d: float) -> State | None:
        return self.at_coordinate(w0, mu0, "d", d)

    def at_coordinate(self, w0: np.ndarray, mu0: float, name: str, c: float) -> State | None:
        """The equilibrium with coordinate ``name`` = c (mu free), by Newton from w0."""
        w0 = w0.copy()
        w0[-1] = mu0
        return self.cont.solve_constrained(w0, self.constraint(name, c))

    def level(self, st: State) -> Level:
        """Energy, d, tangent angles and parameter value of a state on this mesh."""
        s = self.system
        x = s.x_of(st)
        pv = s.pvec(float(st.w[-1]))
        if st.kkt.energies is not None:
            q = light_state(s.disc, s.nodes, pv, x, st.kkt.energies)
        else:
            q = evaluate_state(s.disc, s.nodes, pv, x, contact=False)
        return Level(self.n, q.energy, q.d, self.layout.split(x).psit, float(st.w[-1]))

    def fold(self, w0: np.ndarray, mu0: float, d0: float) -> tuple[State, Level] | None:
        """The fold of this mesh near (mu0, d0): first near it, as the vertex of mu(d)
        from solves at fixed d (refined once), then exactly, as on the finest mesh: the
        zero of the tangent's parameter component (:meth:`Continuer.locate_fold`)
        between two solves at fixed d either side of the vertex."""
        w, d, mu = w0, d0, mu0
        for delta in _VERTEX_STEPS:
            sts = [self.at_d(w, mu, dd) for dd in (d - delta, d, d + delta)]
            if any(st is None for st in sts):
                return None
            km, k0, kp = (float(st.w[-1]) for st in sts)
            curv = km - 2 * k0 + kp
            if curv == 0:
                return None
            d = d - delta * (kp - km) / (2 * curv)
            if abs(d - d0) > 0.2:
                return None
            w, mu = sts[1].w, k0
        delta = _BRACKET
        a, b = self.at_d(w, mu, d - delta), self.at_d(w, mu, d + delta)
        if a is None or b is None:
            return None
        return self._fold_between(a, b)

    def _fold_between(self, a: State, b: State) -> tuple[State, Level] | None:
        """The fold between the states a and b (with F_mu) where the parameter component
        of the tangent changes sign (:meth:`Continuer.locate_fold`); None if it does
        not change sign between them or the location fails."""
        cont = self.cont
        chord = b.w - a.w
        ta, tb = cont.tangent(a, chord), cont.tangent(b, chord)
        if not ta[-1] * tb[-1] < 0:
            return None
        found = cont.locate_fold(a, ta, math.sqrt(float(chord @ (cont.W * chord))), tb)
        if found is None:
            return None
        return found[0], self.level(found[0])


    def bifurcation(self, w0: np.ndarray, mu0: float, ends=None) -> tuple[State, Level] | None:
        """The bifurcation of this mesh near mu0: one where the branch folds, between
        ``ends`` (this level's states (x, lam, mu) of the points either side of it), as
        a fold between them (:meth:`Continuer.locate_fold`: solves at fixed d would
        land on the other branch through it); else, from the restricted state w0,
        between two solves at values mu0 -+ delta (delta growing from 1e-4 to 3e-2 times
        max(1, |mu0|) until the parity of their inertia differs), located as on the
        finest mesh (:meth:`Continuer.locate_bifurcation`)."""
        cont = self.cont
        if ends is not None:
            sts = []
            for x, lam, mu in ends:
                st = self.at_value(np.append(self.system.kkt.z_from(x, lam), mu), mu)
                if st is None:
                    return None
                sts.append(cont.full(st))
            return self._fold_between(*sts)
        for delta in (1e-4, 1e-3, 1e-2, 3e-2):
            h = delta * max(1.0, abs(mu0))
            a, b = self.at_value(w0, mu0 - h), self.at_value(w0, mu0 + h)
            if a is None or b is None:
                return None
            if (cont.negative(a) - cont.negative(b)) % 2 == 1:
                break
        else:
            return None
        chord = b.w - a.w
        ta = cont.tangent(cont.full(a), chord)
        found = cont.locate_bifurcation(a, ta, math.sqrt(float(chord @ (cont.W * chord))))
        if found is None:
            return None
        return found, self.level(found)


def nested_systems(fine: ShellSystem, levels: int) -> list[LevelSystem]:
    """The level systems of the meshes n, n/2, ... (up to ``levels``), stopping at a mesh
    that does not resolve the scene's steps (no extrapolation level there)."""
    out = [LevelSystem(fine)]
    nodes = fine.nodes
    for _ in range(levels - 1):
        if (len(nodes) - 1) % 2 or (len(nodes) - 1) // 2 < 16:
            break
        nodes = coarsen(nodes)
        try:
            check_resolution(fine.scene, fine.p, nodes)
        except InputError:
            break
        sys_c = ShellSystem(fine.scene, fine.model, fine.param, fine.p, len(nodes) - 1,
                            nodes=nodes, derived=fine.path.derived)
        out.append(LevelSystem(sys_c, fine))
    return out


def _angle_sine(system: ShellSystem, x: np.ndarray, tau: np.ndarray, span: float) -> float:
    """|sin| of the angle of the branch in the (value/span, d) plane at unknowns x."""
    tx = system.kkt.x_from(tau[:-1], np.zeros(len(system.xfix)))
    dd = float(system.disc.layout.d_gradient(system.nodes, x) @ tx)
    dk = float(tau[-1]) / span
    return abs(dk) / math.hypot(dk, dd) if (dk or dd) else 1.0


def _match(lv: LevelSystem, restricted: np.ndarray, fine: Level, by_d: bool, prev):
    """The equilibrium of a coarse level matching the finest level's point, from the
    restricted finest solution corrected by the previous point's coarse-fine difference
    (``prev``: (restricted previous finest w, previous coarse w), or None)."""
    w0 = restricted if prev is None else restricted + (prev[1] - prev[0])
    if not by_d:
        st = lv.at_value(w0, fine.value)
        if st is not None:
            return st
    return lv.at_d(w0, fine.value, fine.d)


def extrapolate_branch(br: Branch, systems: list[LevelSystem], tangents: list,
                       fold_states: list, span: float, bifurcation_states: list = ()) -> Branch:
    """Re-solve the finest branch's points, folds and bifurcations on the coarse levels,
    keep those as one-mesh branches in ``br.levels``, and replace the branch's values
    by the extrapolated ones (the finest mesh's in ``*_mesh``)."""
    fine_sys = systems[0].system
    coarse = systems[1:]
    level_branches = [replace(br, n=lv.n, nodes=lv.system.nodes, points=[], folds=[], states=[],
                              levels=[], bifurcations=[]) for lv in coarse]
    points = []
    prev = [None] * len(coarse)
    matched: list[list[int]] = [[] for _ in coarse]  # the points each level has
    for i, (pt, (x, lam)) in enumerate(zip(br.points, br.states)):
        t0 = time.perf_counter()
        fine = Level(br.n, pt.energy_mesh, pt.d_mesh, fine_sys.disc.split(x).psit, pt.value)
        by_d = _angle_sine(fine_sys, x, tangents[i], span) < D_PARAMETRISED
        lv_levels = []
        for j, (lv, lb) in enumerate(zip(coarse, level_branches)):
            r = lv.restrict(x, lam)
            st = _match(lv, r, fine, by_d, prev[j])
            if st is None and prev[j] is not None:
                st = _match(lv, r, fine, by_d, None)
            if st is None:
                break
            r[-1] = st.w[-1]
            prev[j] = (r, st.w.copy())
            lev = lv.level(st)
            lv_levels.append(lev)
            lb.points.append(replace(pt, value=lev.value, energy=lev.energy, d=lev.d,
                                     energy_mesh=lev.energy, d_mesh=lev.d, value_mesh=lev.value,
                                     error=ErrorEstimate(), energy_split_mesh={}))
            lb.states.append((lv.system.x_of(st), lv.system.kkt.z.multipliers(st.w[:-1]).copy()))
            matched[j].append(i)
        points.append(_extrapolated_point(pt, fine, lv_levels))
        points[-1].seconds += time.perf_counter() - t0  # the coarse levels' share
    # a coarse level is kept if it has every point, or every point but a tail after the
    # last fold (a trace ending at the constriction limit, which the coarse meshes reach
    # first): its pieces between folds are then the finest's, the last one shorter
    last_fold = max((f.after for f in br.folds), default=0)
    ok = all(m == list(range(len(m))) and (len(m) == len(br.points) or len(m) > last_fold + 1)
             for m in matched)
    folds = []
    for f, (fst, _ftau) in zip(br.folds, fold_states):
        x, lam = fine_sys.x_of(fst), fine_sys.kkt.z.multipliers(fst.w[:-1])
        fine = Level(br.n, f.energy, f.d, fine_sys.disc.split(x).psit, f.value)
        lv_levels = []
        for lv, lb in zip(coarse, level_branches):
            found = lv.fold(lv.restrict(x, lam), f.value, f.d)
            if found is None:
                break
            lev = found[1]
            lv_levels.append(lev)
            lb.folds.append(Fold(lev.value, lev.d, lev.energy, f.after, f.n_negative))
        energy, d, err, _ = estimate(fine, *(lv_levels + [None, None])[:2])
        if err.method == "romberg-3":  # d is a flat coordinate at a fold: see _fold_d_bar
            err = replace(err, d=_fold_d_bar(fine, lv_levels))
        folds.append(Fold(best_value(fine, err), d, energy, f.after, f.n_negative, error=err,
                          value_mesh=f.value, d_mesh=f.d, energy_mesh=f.energy,
                          min_eig=f.min_eig))
    bifurcations = []
    for b, bst in zip(br.bifurcations, bifurcation_states):
        x, lam = fine_sys.x_of(bst), fine_sys.kkt.z.multipliers(bst.w[:-1])
        fine = Level(br.n, b.energy, b.d, fine_sys.disc.split(x).psit, b.value)
        lv_levels = []
        for j, (lv, lb) in enumerate(zip(coarse, level_branches)) if b.located else ():
            if b.after >= len(lb.points):  # beyond a coarse level that misses a tail
                break
            ends = None
            if b.turns:
                if matched[j][b.after - 1:b.after + 1] != [b.after - 1, b.after]:
                    break
                ends = [(*lb.states[i], lb.points[i].value_mesh) for i in (b.after - 1, b.after)]
            found = lv.bifurcation(lv.restrict(x, lam), b.value, ends)
            if found is None:
                break
            lev = found[1]
            lv_levels.append(lev)
            lb.bifurcations.append(replace(b, value=lev.value, d=lev.d, energy=lev.energy,
                                           value_mesh=lev.value, d_mesh=lev.d,
                                           energy_mesh=lev.energy, error=ErrorEstimate()))
        energy, d, err, _ = estimate(fine, *(lv_levels + [None, None])[:2])
        if err.method == "romberg-3" and b.turns:  # d is flat there, as at a fold
            err = replace(err, d=_fold_d_bar(fine, lv_levels))
        bifurcations.append(replace(b, value=best_value(fine, err), d=d, energy=energy, error=err,
                                    value_mesh=b.value, d_mesh=b.d, energy_mesh=b.energy))
    br.points, br.folds, br.bifurcations = points, folds, bifurcations
    # the pieces must be the same on every level: its folds and the bifurcations where
    # the branch turns
    turns = [b.after for b in br.bifurcations if b.turns]
    br.levels = level_branches if ok and all(
        len(lb.folds) == len(br.folds) and [b.after for b in lb.bifurcations if b.turns] == turns
        for lb in level_branches) else []
    return br


def _fold_d_bar(fine: Level, levels: list[Level]) -> float:
    """The error bar of a fold's extrapolated d: |R2 - R2'|, the difference of the
    two-level values of (n, n/2) and (n/2, n/4), which bounds the error of the coarser
    one, instead of |R3 - R2|.  At a fold k(d) is flat, so d is ill-conditioned there and
    the three-level value need not be better than the two-level ones: against the
    Euler-Lagrange folds of the Volvox S-curves at w = 0.8, n = 400, |R3 - R2| was 8.5
    times too small for the large-bending lower fold (1.4e-8 against 1.7e-9), |R2 - R2'|
    (15 times |R3 - R2|) covers all four."""
    return abs(richardson(fine.d, levels[0].d) - richardson(levels[0].d, levels[1].d))


def _extrapolated_point(pt: BranchPoint, fine: Level, levels: list[Level]) -> BranchPoint:
    energy, d, err, _ = estimate(fine, *(levels + [None, None])[:2])
    return replace(pt, value=best_value(fine, err), energy=energy, d=d, error=err,
                   value_mesh=fine.value)
