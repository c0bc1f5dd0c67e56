"""Discretisation of the energy minimisation into a CasADi NLP (a box scheme).

Unknowns on nodes ``s_0 < ... < s_n``: the deformed radius ``rt_i`` and tangent angle
``psit_i`` at the nodes and the meridional stretch ``fs`` at the interval midpoints.
``fs`` enters the energy and the compatibility relation algebraically, never
differentiated, so it belongs with the first differences of ``rt`` and ``psit`` at the
midpoints: on each interval ``[s_i, s_{i+1}]`` (length ``h_i``, midpoint ``m_i``)

* compatibility (eq:drz): ``(rt_{i+1} - rt_i)/h_i = fs_i cos(psit_m)``;
* strains at ``m_i`` (eq:EsEphi, eq:KsKphi): ``es = fs_i/f0s - 1``,
  ``ephi = rt_m/(r(m_i) f0phi) - 1``, ``Ks = ((psit_{i+1}-psit_i)/h_i - f0s k0s)/(f0s^2 f0phi)``,
  ``Kphi = (sin(psit_m)/r(m_i) - f0phi k0phi)/(f0s f0phi^2)`` with ``x_m`` the average
  of the two nodal values;
* energy (eq:E2): ``E = 2 pi sum_i h_i r(m_i) e2d(m_i)`` (midpoint quadrature).

The scheme is centred and second order, has no spurious modes, and never evaluates
``1/r`` at a pole: the pole is a node where ``rt = 0`` and ``psit`` are imposed
(docs/model.md), and quadrature points are interval midpoints.  A free edge has no
condition (the natural boundary conditions follow from the minimisation).

The discretisation is built once per (scene, model, n) and cached for the life of the process.
The nodes and the scene's parameters are CasADi parameters: a new mesh, thickness or
bend curvature is a new parameter vector, never a rebuild.  The objective is scaled by
``1/(2 pi t)`` and the compatibility residual by ``1/h_i``, so both are O(1) per unit
length whatever the thickness and the spacing.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from ..jit import compiled
from ..kernels import HotMap
from ..problem.models import EnergyModel
from ..problem.scene import POLE, Scene
from .layout import LOCAL, Blocks, Layout

__all__ = ["Discretisation", "get_discretisation", "GEOMETRY_KEYS", "POST_KEYS",
           "geometry_blocks", "stationarity_units"]

#: per-interval data that do not depend on the unknowns, then the model's moduli
GEOMETRY_KEYS = ("sm", "h", "r", "t", "eta", "f0s", "f0phi", "k0s", "k0phi")
#: per-interval output of the post-processing kernel
POST_KEYS = ("es", "ephi", "Ks", "Kphi", "w_stretch", "w_couple", "w_bend")


def geometry_blocks(model: EnergyModel) -> Blocks:
    """Rows of the per-interval data of a model: GEOMETRY_KEYS, then its moduli."""
    return Blocks(*((k, 1) for k in GEOMETRY_KEYS + tuple(model.moduli)))


@lru_cache(maxsize=32)
def geometry_function(scene: Scene, model: EnergyModel) -> ca.Function:
    """SX function of one interval's ends and the scene parameters: everything the
    energy needs that does not depend on the unknowns (midpoint data and moduli).

    It is evaluated once per solve, outside the NLP's iterations, and its outputs are
    the NLP's parameters; continuation composes it symbolically when it needs
    derivatives with respect to a scene parameter.  Built once per (scene, model): the
    large-bending moduli make a large expression.
    """
    sa, sb = ca.SX.sym("sa"), ca.SX.sym("sb")
    pv = ca.SX.sym("p", len(scene.params))
    p = {n: pv[i] for i, n in enumerate(scene.names)}
    m = 0.5 * (sa + sb)
    r, _, _ = scene.midline(m)
    f0s, f0phi, k0s, k0phi = scene.intrinsic(m, p)
    t = p["t"]
    eta = k0s * t / (2 * f0s * f0phi)
    geo = [m, sb - sa, r, t, eta, f0s, f0phi, k0s, k0phi]
    moduli = model.moduli_of(eta)
    geo += [moduli[k] for k in model.moduli]
    return ca.Function("geometry", [sa, sb, pv], [ca.densify(ca.vertcat(*geo))])


@lru_cache(maxsize=8)
def cell_functions(model: EnergyModel):
    """SX functions of one interval: (scaled energy, residual) and post-processing data.

    Arguments: the five local unknowns (:data:`casshell.discrete.layout.LOCAL`) and the
    interval's data (:func:`geometry_blocks`)."""
    R0, R1, P0, P1, F = (ca.SX.sym(n) for n in LOCAL)
    rows = geometry_blocks(model)
    geo = ca.SX.sym("geo", rows.size)
    g = {k: geo[rows.row(k)] for k in rows.names}
    h, r, t = g["h"], g["r"], g["t"]
    f0s, f0phi, k0s, k0phi = g["f0s"], g["f0phi"], g["k0s"], g["k0phi"]
    Pm = 0.5 * (P0 + P1)
    es = F / f0s - 1
    ephi = 0.5 * (R0 + R1) / (r * f0phi) - 1
    Ks = ((P1 - P0) / h - f0s * k0s) / (f0s**2 * f0phi)
    Kphi = (ca.sin(Pm) / r - f0phi * k0phi) / (f0s * f0phi**2)
    parts = model.parts(es, ephi, Ks, Kphi, t, {k: g[k] for k in model.moduli})
    weight = h * r
    energy = weight * (parts[0] + parts[1] + parts[2])
    residual = (R1 - R0) / h - F * ca.cos(Pm)
    args = [R0, R1, P0, P1, F, geo]
    core = ca.Function("cell", args, [energy / t, residual])
    post = ca.Function("cell_post", args,
                       [ca.densify(ca.vertcat(es, ephi, Ks, Kphi, weight * parts[0],
                                              weight * parts[1], weight * parts[2]))])
    return core, post


@dataclass(eq=False)
class Discretisation:
    """The box scheme of one (scene, model, n): the layout of its unknowns, the
    per-interval data, bounds and post-processing; the IPOPT NLP is :attr:`nlp`."""

    scene: Scene
    model: EnergyModel
    n: int
    build_seconds: float = 0.0  # the functions built so far (IPOPT's own: nlp.build_seconds)
    layout: Layout = field(init=False)

    def __post_init__(self):
        t0 = time.perf_counter()
        n = self.n
        self.layout = Layout(n)
        self.rows = geometry_blocks(self.model)
        self.geometry = HotMap(geometry_function(self.scene, self.model), n)
        self.ngeo = self.rows.size
        self.scale = n / self.scene.length  # per unit length: gradients O(1), not O(h)
        self.post = HotMap(cell_functions(self.model)[1], n, _compiled_post(self.model))
        self.build_seconds = time.perf_counter() - t0

    @property
    def nx(self) -> int:
        return self.layout.nx

    def split(self, x):
        return self.layout.split(x)

    def moduli(self, geo: np.ndarray) -> dict[str, np.ndarray]:
        """The model's moduli rows of per-interval data."""
        return {k: geo[self.rows.row(k)] for k in self.model.moduli}

    def row(self, geo: np.ndarray, key: str) -> np.ndarray:
        """One named row of per-interval data."""
        return geo[self.rows.row(key)]

    def stiffness(self, geo: np.ndarray) -> float:
        """The model's stiffness scale of the objective (EnergyModel.stiffness)."""
        return self.model.stiffness(self.moduli(geo))

    def objective_scale(self, geo: np.ndarray) -> float:
        """Factor of the summed cell energies in the scaled objective."""
        return self.scale / self.stiffness(geo)

    def geometry_data(self, nodes: np.ndarray, pvec: np.ndarray) -> np.ndarray:
        """Per-interval data (rows :func:`geometry_blocks`), shape (ngeo, n); read-only
        (the last few are remembered: a solve asks for them several times)."""
        key = (np.asarray(nodes, dtype=float).tobytes(), np.asarray(pvec, dtype=float).tobytes())
        memo = self.__dict__.setdefault("_geometry_memo", {})
        if key not in memo:
            self._remember(memo, key, self.geometry(nodes[:-1][None], nodes[1:][None], pvec))
        return memo[key]

    def remember_geometry(self, nodes, pvec, geo: np.ndarray) -> None:
        """Store per-interval data computed elsewhere (the KKT system's compiled copy)."""
        key = (np.asarray(nodes, dtype=float).tobytes(), np.asarray(pvec, dtype=float).tobytes())
        self._remember(self.__dict__.setdefault("_geometry_memo", {}), key, geo)

    @staticmethod
    def _remember(memo: dict, key, geo: np.ndarray) -> None:
        if len(memo) >= 4:
            memo.pop(next(iter(memo)))
        geo = np.array(geo, dtype=float)
        geo.setflags(write=False)
        memo[key] = geo

    def bounds(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds: the pole conditions rt = 0, psit = psi(pole), nothing else.

        No inequality is imposed (rt >= 0 would turn IPOPT's Newton steps into a
        barrier path); a solution through the axis is flagged after the solve.
        """
        lbx = np.full(self.nx, -np.inf)
        ubx = np.full(self.nx, np.inf)
        for i, end in enumerate(self.scene.ends):
            if end == POLE:
                j = 0 if i == 0 else self.n
                psi = float(self.scene.midline(float(nodes[j]))[2])
                rt, psit = self.layout.node_dofs(j)
                lbx[rt] = ubx[rt] = 0.0
                lbx[psit] = ubx[psit] = psi
        return lbx, ubx

    def initial_guess(self, nodes: np.ndarray) -> np.ndarray:
        """The undeformed shape: compatible up to O(h^2)."""
        r, _, psi = self.scene.midline(nodes)
        return self.layout.join(np.asarray(r, dtype=float), np.asarray(psi, dtype=float),
                                np.ones(self.n))

    def deformed_z(self, nodes: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, float]:
        """zt at the nodes, the last node held at its undeformed place (the convention
        of d), and the undeformed z of the first node."""
        z_end = float(self.scene.midline(float(nodes[-1]))[1])
        return (self.layout.deformed_z(nodes, x, z_end),
                float(self.scene.midline(float(nodes[0]))[1]))

    def d(self, nodes: np.ndarray, x: np.ndarray) -> float:
        """The posterior displacement d = zt(0) - z(0)."""
        zt, z0 = self.deformed_z(nodes, x)
        return float(zt[0] - z0)

    def postprocess(self, nodes, pvec, x) -> dict[str, np.ndarray]:
        """Midpoint data of a solution: geometry, strains, weighted energy parts per cell."""
        geo = self.geometry_data(nodes, pvec)
        u = self.layout.cell_values(x)
        out = self.post(*(u[i][None] for i in range(len(LOCAL))), geo)
        data = {k: geo[self.rows.row(k)].copy() for k in GEOMETRY_KEYS}
        data.update({k: out[i] for i, k in enumerate(POST_KEYS)})
        return data


def stationarity_units(mag: np.ndarray) -> np.ndarray:
    """The unit of each free unknown's entry of the Lagrangian gradient in the relative
    stationarity measure: ``mag``, the sum of the absolute values of the terms that
    cancel in it (a soft region must balance its own forces, not only to the scale of
    the stiffest one), floored at 1e-8 of the largest and at 1e-8 of a unit strain's
    (O(1) in this scaling) for equilibria with (nearly) vanishing stresses."""
    return np.maximum(mag, max(1e-8 * float(np.max(mag)), 1e-8))


@lru_cache(maxsize=4)
def _compiled_post(model: EnergyModel) -> ca.Function:
    """The post-processing cell function of a model, compiled (it depends on the model
    only)."""
    return compiled(cell_functions(model)[1])


@lru_cache(maxsize=64)
def get_discretisation(scene: Scene, model: EnergyModel, n: int) -> Discretisation:
    """The cached discretisation for (scene, model, n): built on first use only."""
    return Discretisation(scene, model, n)
