"""The shell's continuation systems at values of a second parameter, for the curves in
two parameters (:mod:`casshell.continuation.foldcurve`, :mod:`casshell.continuation.maxwell`).

A :class:`ShellFamily` holds one mesh level's :class:`~casshell.continuation.levels.LevelSystem`
at each value of the second parameter ``param2`` (w), its mesh made for that value (and
coarsened ``level`` times, nested).  A :class:`Probe` is one solve at (param2, c) with
the branch coordinate c (d, or the mean radius r) fixed and ``param`` (k) free: k, the
slope k'(c) from one bordered solve (the fold condition is k'(c) = 0), the energy and
the state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..discrete.mesh import MeshSpec, check_resolution, coarsen, make_mesh
from ..errors import InputError, SolverError
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..solvers.cascade import check_n
from .events import after_folds
from .levels import LevelSystem
from .system import ShellSystem
from .trace import trace

__all__ = ["Probe", "ShellFamily", "start_on", "probe_near", "checked_curve_input"]


@dataclass
class Probe:
    """One solve at (param2, c) for the branch coordinate c = ``coord`` (d or r): k,
    k'(c), the energy, d and r, d(other coordinate)/dc along the branch (``cross``), and
    the state to start from."""

    v2: float
    d: float
    k: float
    slope: float
    energy: float
    ctx: object = None
    state: object = None
    rate: float = math.nan  # d slope / d sigma of the secant search that found it
    rate_v2: float = math.nan  # d slope / d param2 at fixed c, estimated from rate
    coord: str = "d"
    r: float = math.nan
    cross: float = 0.0
    tangent: np.ndarray | None = None  # d state / dc along the branch at fixed param2
    dw: np.ndarray | None = None  # d state / d param2 at fixed c, where estimated
    rate_c: float = math.nan  # |d slope / dc| at fixed param2, where estimated

    def at(self, coord: str) -> float:
        """The value of a branch coordinate."""
        return self.d if coord == "d" else self.r


def start_on(lv: LevelSystem, ctx: LevelSystem, st) -> np.ndarray:
    """w on lv from a state st of ctx: the same w, or interpolated to lv's mesh."""
    if ctx is lv:
        return st.w.copy()
    s = ctx.system
    return LevelSystem(lv.system, fine=s).restrict(s.x_of(st), s.kkt.z.multipliers(st.w[:-1]))


def probe_near(fam, base: Probe, v2: float, c: float, coord: str = "d",
               moved: bool = True) -> Probe | None:
    """``fam``'s probe at (param2 = v2, coord = c) from the probe ``base``: started from
    base's state moved along its branch tangent and its derivative in param2 (where it
    has them on the same mesh, and ``moved``), and again from base's state itself where
    that start fails."""
    start = None
    if moved and base.tangent is not None and len(base.tangent) == len(base.state.w):
        start = base.state.w + (c - base.at(coord)) * base.tangent
        if base.dw is not None:
            start = start + (v2 - base.v2) * base.dw
    p = fam.probe(v2, base, c, coord, start=start)
    if p is None and start is not None:
        p = fam.probe(v2, base, c, coord)
    return p


class ShellFamily:
    """The scene's continuation systems in ``param`` at values of ``param2``, on the
    mesh ``level`` (0: n intervals, 1: n/2, 2: n/4; nested at each param2)."""

    def __init__(self, scene, model, param: str, param2: str, params: dict, n: int,
                 level: int = 0, mesh: MeshSpec = MeshSpec()):
        self.scene, self.model, self.param, self.param2 = scene, model, param, param2
        self.params, self.n, self.level, self.mesh = dict(params), n, level, mesh
        self.derived = scene.derived([*params, param, param2])
        self._cache: dict[float, LevelSystem] = {}
        self.probes = 0  # solves made, for the cost report

    def context(self, v2: float) -> LevelSystem:
        if v2 not in self._cache:
            p = self.scene.resolve(self.params, **{self.param2: v2, self.param: 0.0})
            nodes = make_mesh(self.scene, p, self.n, self.mesh)
            for _ in range(self.level):  # nested: every other node of the finer mesh
                nodes = coarsen(nodes)
            check_resolution(self.scene, p, nodes)
            system = ShellSystem(self.scene, self.model, self.param, p, len(nodes) - 1,
                                 nodes=nodes, derived=self.derived)
            if len(self._cache) > 8:
                self._cache.pop(next(iter(self._cache)))
            self._cache[v2] = LevelSystem(system)
        return self._cache[v2]

    def probe(self, v2: float, seed: Probe, c: float, coord: str = "d",
              start: np.ndarray | None = None) -> Probe | None:
        """The solve at (param2 = v2, coord = c) from the state of ``seed``, or from
        ``start`` (w on this family's mesh, e.g. extrapolated from two probes)."""
        self.probes += 1
        try:
            lv = self.context(v2)
        except InputError:  # param2 out of the scene's range, or a mesh that does not
            return None     # resolve the scene there
        if start is None:
            st = lv.at_coordinate(start_on(lv, seed.ctx, seed.state), seed.k, coord, c)
        else:
            st = lv.at_coordinate(start, float(start[-1]), coord, c)
        if st is None:
            return None
        try:
            tau = lv.tangent_in(st, coord)
        except (np.linalg.LinAlgError, RuntimeError):
            return None
        lev = lv.level(st)
        s = lv.system
        x = s.x_of(st)
        r, _ = lv.coordinate("r", x)
        _, grad = lv.coordinate("r" if coord == "d" else "d", x)
        cross = float(grad[s.kkt.free_idx] @ tau[:s.nf])
        return Probe(v2, lev.d, float(st.w[-1]), float(tau[-1]), lev.energy, lv, st,
                     coord=coord, r=r, cross=cross, tangent=tau)

    def first_folds(self, through: float, stop: float) -> list[Probe]:
        """Probes at the first two folds of the one-parameter trace at param2 = through."""
        out = self.folds_of(through, stop, count=2)
        if len(out) < 2:
            raise SolverError(f"the branch at {self.param2} = {through:g} has "
                              f"{len(out)} fold(s): start the fold curve where it has two")
        return out[:2]

    def folds_of(self, through: float, stop: float, count: int | None = None) -> list[Probe]:
        """Probes at the folds of the one-parameter trace at param2 = through (from 0 to
        ``stop`` in param, or to its ``count``-th fold), on this family's mesh."""
        br = trace(self.scene, self.model, self.param, 0.0, stop, n=self.n,
                   params={**self.params, self.param2: through}, levels=1, progress=False,
                   contact=False, stop_when=[after_folds(count)] if count else ())
        lv = self.context(through)
        out = []
        for f in br.folds:
            i = int(np.argmin([abs(p.d - f.d) + abs(p.value - f.value) for p in br.points]))
            x, lam = br.states[i]
            st = lv.at_d(np.append(lv.system.kkt.z_from(x, lam), 0.0), br.points[i].value, f.d)
            if st is None:
                raise SolverError(f"could not solve at the fold d = {f.d:.6g}")
            out.append(Probe(through, f.d, float(st.w[-1]), 0.0, math.nan, lv, st))
        return out


def checked_curve_input(what, scene, model, param, param2, n, levels, params, lo, through,
                        hi, step):
    """The validated input of a curve in two parameters (fold or Maxwell curve):
    (n, scene, model, params, lo, through, hi, step), or InputError naming the problem."""
    n = check_n(n)
    sc, md = get_scene(scene), get_model(model)
    for name in (param, param2):
        if name not in sc.names:
            raise InputError(f"scene {sc.name!r} has no parameter {name!r}")
    if param == param2:
        raise InputError(f"the two parameters of a {what} must differ")
    params = dict(params or {})
    for name in (param, param2):
        if name in params:
            raise InputError(f"parameter {name!r} is varied by the {what}; do not set it")
    if levels not in (1, 2, 3):
        raise InputError("levels must be 1, 2 or 3")
    lo = 0.0 if lo is None else float(lo)
    through, hi, step = float(through), float(hi), float(step)
    if not all(math.isfinite(v) for v in (lo, hi, through)) or not lo < through <= hi:
        raise InputError(f"need finite lo < through <= hi, not lo={lo:g}, through="
                         f"{through:g}, hi={hi:g}")
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"step must be > 0, not {step!r}")
    return n, sc, md, params, lo, through, hi, step
