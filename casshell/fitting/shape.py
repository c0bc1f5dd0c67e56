"""The equilibrium midline as a function of the fitted parameters, with its exact
sensitivities.

:class:`ShapeModel` solves the KKT equations of one scene, model and mesh at values of
the free parameters (Newton from the last state; split steps, then the undeformed
shape, where that fails) and differentiates the solution: with the KKT matrix J
factorised once at the solution, the sensitivity of the unknowns to parameter j is
``dz/dtheta_j = -J^-1 dF/dtheta_j`` (dF/dtheta_j from the compiled kernels, along the
parameter's direction in the scene's parameter vector), one back-substitution per
parameter.  The midline's positions follow: rt, psit and fs are unknowns, zt the sum
``zt' = fs sin psit`` (midpoint rule), differentiated in closed form.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..continuation.core import Continuer, State
from ..continuation.system import ShellSystem
from ..discrete.mesh import MeshSpec, coarsen, make_mesh
from ..errors import InputError, SolverError
from .curve import Midline

__all__ = ["ShapeModel", "FitState"]


@dataclass
class FitState:
    """An equilibrium at the free parameters ``theta`` on a ShapeModel's mesh."""

    theta: np.ndarray
    system: ShellSystem
    state: State

    @property
    def x(self) -> np.ndarray:
        return self.system.x_of(self.state)

    @property
    def multipliers(self) -> np.ndarray:
        return self.system.kkt.z.multipliers(self.state.w[:-1]).copy()


class ShapeModel:
    """Equilibria of ``scene``/``model`` on ``nodes`` at values of the parameters
    ``free`` (the others ``params``), and their sensitivities."""

    def __init__(self, scene, model, free: tuple[str, ...], params: dict, nodes: np.ndarray):
        self.scene, self.model, self.free = scene, model, tuple(free)
        self.params = {k: v for k, v in params.items() if k not in self.free}
        self.nodes = np.asarray(nodes, dtype=float)
        self.n = len(self.nodes) - 1
        # parameters with a derived default that nothing sets follow the fitted ones
        # (volvox's sf = s0): in the solves (values) and in the sensitivities alike
        self.derived = scene.derived([*self.params, *self.free])
        self.solves = 0  # Newton solves made (each from a close start)

    @classmethod
    def for_values(cls, scene, model, free, params, theta, n, mesh: MeshSpec = MeshSpec()):
        """A ShapeModel on the mesh made for the parameters at ``theta``."""
        p = scene.resolve({**params, **dict(zip(free, map(float, theta)))})
        return cls(scene, model, free, params, make_mesh(scene, p, n, mesh))

    def coarse(self) -> "ShapeModel":
        """The same on the nested mesh of every other node."""
        return ShapeModel(self.scene, self.model, self.free, self.params, coarsen(self.nodes))

    def values(self, theta) -> dict:
        """All scene parameters at theta (InputError outside the scene's ranges)."""
        return self.scene.resolve({**self.params, **dict(zip(self.free, map(float, theta)))})

    def system(self, theta) -> ShellSystem:
        return ShellSystem(self.scene, self.model, self.free[0], self.values(theta), self.n,
                           nodes=self.nodes, derived=self.derived)

    def solve(self, theta, start: FitState | None = None) -> FitState:
        """The equilibrium at theta: Newton from ``start``'s state (its parameters'
        equilibrium on this mesh), in 2, 4 or 8 steps where one fails, or from the
        undeformed shape without a start; SolverError if none converges, InputError
        outside the scene's ranges."""
        theta = np.asarray(theta, dtype=float)
        system = self.system(theta)
        cont = Continuer(system)
        mu = float(theta[0])
        if start is None:
            st = system.start(cont, mu)
            self.solves += 1
            return FitState(theta, system, st)
        w0 = start.state.w.copy()
        w0[-1] = mu
        st = cont.solve_at(w0)
        self.solves += 1
        if st is not None:
            return FitState(theta, system, st)
        for m in (2, 4, 8):
            cur = start
            for i in range(1, m + 1):
                th = start.theta + (theta - start.theta) * i / m
                sy = system if i == m else self.system(th)
                w = cur.state.w.copy()
                w[-1] = float(th[0])
                st = Continuer(sy).solve_at(w)
                self.solves += 1
                if st is None:
                    break
                cur = FitState(th, sy, st)
            else:
                return cur
        raise SolverError(f"no equilibrium reached at {self._name(theta)} from the one at "
                          f"{self._name(start.theta)}")

    def at_state(self, theta, x, lam) -> FitState:
        """The equilibrium of given unknowns and multipliers on this mesh at theta,
        polished by Newton."""
        theta = np.asarray(theta, dtype=float)
        system = self.system(theta)
        w = np.append(system.kkt.z_from(np.asarray(x), np.asarray(lam)), float(theta[0]))
        st = Continuer(system).solve_at(w)
        self.solves += 1
        if st is None:
            raise SolverError(f"the given state is not an equilibrium at {self._name(theta)}")
        return FitState(theta, system, st)

    def moved(self, fs: FitState, other: "ShapeModel") -> FitState:
        """fs's state interpolated to ``other``'s mesh and solved there (the same branch)."""
        system = other.system(fs.theta)
        lay = fs.system.disc.layout
        x = lay.resample(fs.x, self.nodes, system.disc.layout, other.nodes)
        lam = lay.resample_multipliers(fs.multipliers, self.nodes, other.nodes)
        return other.at_state(fs.theta, x, lam)

    def _name(self, theta) -> str:
        return ", ".join(f"{k} = {v:.6g}" for k, v in zip(self.free, theta))

    # ------------------------------------------------------------------ the midline
    def midline_parts(self, fs: FitState):
        """(rt, zt, psit at the nodes, fs per interval)."""
        disc = fs.system.disc
        x = fs.x
        u = disc.split(x)
        zt, _ = disc.deformed_z(self.nodes, x)
        return u.rt.copy(), zt, u.psit.copy(), u.fs.copy()

    def midline(self, fs: FitState) -> Midline:
        rt, zt, psit, f = self.midline_parts(fs)
        return Midline(rt, zt, psit, np.diff(self.nodes) * f)

    def sensitivities(self, fs: FitState):
        """d(rt, zt, psit) at the nodes ((n+1) x k) and d(segment tangent length) per
        interval (n x k) with respect to the free parameters, at fs (exact: one
        factorisation of the KKT matrix, one back-substitution per parameter)."""
        system, st = fs.system, fs.state
        kkt = system.kkt
        P = system.evaluate(st.w, derivative=True)
        fac = system.factor(P)
        p = self.values(fs.theta)
        pvec = system.pvec(float(fs.theta[0]))
        geo, _ = kkt.data(self.nodes, pvec, False)
        cols = []
        for j, name in enumerate(self.free):
            if j == 0:
                Fmu = P.Fmu
            else:
                direction = self.scene.path(p, name, self.derived).direction(float(p[name]))
                _, dgeo = kkt.data(self.nodes, pvec, True, direction)
                Fmu = kkt.evaluate(st.w[:-1], geo, dgeo, system.c, system.xfix).Fmu
            dz = fac.solve(-np.asarray(Fmu, dtype=float))
            if not np.all(np.isfinite(dz)):
                raise SolverError("the KKT matrix is singular at the fitted state (a fold): "
                                  "no sensitivities")
            dx = np.zeros(len(fs.x))
            dx[kkt.free_idx] = dz[:kkt.nf]
            cols.append(dx)
        disc = system.disc
        u = disc.split(fs.x)
        h = np.diff(self.nodes)
        pm = 0.5 * (u.psit[1:] + u.psit[:-1])
        k = len(self.free)
        dr, dz, dpsi = (np.zeros((self.n + 1, k)) for _ in range(3))
        dL = np.zeros((self.n, k))
        for j, dx in enumerate(cols):
            v = disc.split(dx)
            dr[:, j], dpsi[:, j] = v.rt, v.psit
            dpm = 0.5 * (v.psit[1:] + v.psit[:-1])
            ddz = h * (v.fs * np.sin(pm) + u.fs * np.cos(pm) * dpm)
            dz[:, j] = -np.concatenate([np.cumsum(ddz[::-1])[::-1], [0.0]])
            dL[:, j] = h * v.fs
        return dr, dz, dpsi, dL


def check_free(scene, free) -> tuple[str, ...]:
    """The free parameters, validated: scene parameters, distinct, at least one."""
    free = tuple(free)
    if not free:
        raise InputError("fit needs at least one free parameter")
    for name in free:
        if name not in scene.names:
            raise InputError(f"scene {scene.name!r} has no parameter {name!r} to fit "
                             f"(its parameters: {', '.join(scene.names)})")
    if len(set(free)) != len(free):
        raise InputError(f"free parameters repeated: {', '.join(free)}")
    return free

