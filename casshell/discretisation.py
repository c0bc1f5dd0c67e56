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
(MODEL.md section 1), and quadrature points are interval midpoints.  A free edge has no
condition (the natural boundary conditions follow from the minimisation).

The NLP is built once per (scene, model, n) and cached for the life of the process.
The nodes and the scene's parameters are CasADi parameters: a new mesh, thickness or
bend curvature is a new parameter vector, never a rebuild.  The objective is scaled by
``1/(2 pi t)`` and the compatibility residual by ``1/h_i``, so both are O(1) per unit
length whatever the thickness and the spacing.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import Mapping

import casadi as ca
import numpy as np

from .errors import InputError
from .jit import BufferedFunction, HotMap, compiled
from .models import MODULI, EnergyModel
from .scene import POLE, Scene, casadi_name

__all__ = ["Discretisation", "get_discretisation", "DEFAULT_IPOPT"]

DEFAULT_IPOPT = {
    "tol": 1e-12,
    "constr_viol_tol": 1e-10,
    # stiff scenes (|eta| -> 1, fine meshes) have a rounding floor above tol: stop there
    # after four acceptable iterations; casshell's own KKT check then decides convergence
    "acceptable_tol": 1e-9,
    "acceptable_iter": 4,
    "acceptable_constr_viol_tol": 1e-10,
    "max_iter": 500,
    "print_level": 0,
    "sb": "yes",
    "linear_solver": "mumps",
    "nlp_scaling_method": "none",  # casshell scales the NLP itself, independent of x0
}


GEOMETRY_KEYS = ("sm", "h", "r", "t", "eta", "f0s", "f0phi", "k0s", "k0phi")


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
    if model.uses_eta:
        coeffs = model.coefficients(eta)
        geo += [coeffs[k] for k in MODULI]
    return ca.Function("geometry", [sa, sb, pv], [ca.densify(ca.vertcat(*geo))])


def cell_functions(model: EnergyModel):
    """SX functions of one interval: (scaled energy, residual) and post-processing data."""
    R0, R1, P0, P1, F = (ca.SX.sym(n) for n in ("R0", "R1", "P0", "P1", "F"))
    ng = len(GEOMETRY_KEYS) + (len(MODULI) if model.uses_eta else 0)
    geo = ca.SX.sym("geo", ng)
    g = dict(zip(GEOMETRY_KEYS, ca.vertsplit(geo[: len(GEOMETRY_KEYS)])))
    moduli = dict(zip(MODULI, ca.vertsplit(geo[len(GEOMETRY_KEYS):]))) if model.uses_eta else None
    h, r, t = g["h"], g["r"], g["t"]
    f0s, f0phi, k0s, k0phi = g["f0s"], g["f0phi"], g["k0s"], g["k0phi"]
    Pm = 0.5 * (P0 + P1)
    es = F / f0s - 1
    ephi = 0.5 * (R0 + R1) / (r * f0phi) - 1
    Ks = ((P1 - P0) / h - f0s * k0s) / (f0s**2 * f0phi)
    Kphi = (ca.sin(Pm) / r - f0phi * k0phi) / (f0s * f0phi**2)
    parts = model.parts(es, ephi, Ks, Kphi, t, moduli=moduli)
    weight = h * r
    energy = weight * (parts[0] + parts[1] + parts[2])
    residual = (R1 - R0) / h - F * ca.cos(Pm)
    args = [R0, R1, P0, P1, F, geo]
    core = ca.Function("cell", args, [energy / t, residual])
    post = ca.Function("cell_post", args,
                       [ca.densify(ca.vertcat(es, ephi, Ks, Kphi, weight * parts[0],
                                              weight * parts[1], weight * parts[2]))])
    return core, post


POST_KEYS = ("es", "ephi", "Ks", "Kphi", "w_stretch", "w_couple", "w_bend")


@dataclass(eq=False)
class Discretisation:
    """The NLP of one (scene, model, n): unknowns ``x = [rt (n+1), psit (n+1), fs (n)]``,
    parameters ``[nodes (n+1), scene parameters]``."""

    scene: Scene
    model: EnergyModel
    n: int
    expand: bool = True
    build_seconds: float = 0.0  # the functions built so far (IPOPT itself: ipopt_build_seconds)
    ipopt_build_seconds: float = math.nan  # set when IPOPT is first built
    post: ca.Function = field(init=False, repr=False)

    def __post_init__(self):
        t0 = time.perf_counter()
        n = self.n
        self.geometry = HotMap(geometry_function(self.scene, self.model), n)
        core, _ = cell_functions(self.model)
        self.ngeo = core.size1_in(5)
        self.scale = n / self.scene.length  # per unit length: gradients O(1), not O(h)
        self.post = HotMap(cell_functions(self.model)[1], n, _compiled_post(self.model))
        self.build_seconds = time.perf_counter() - t0

    @cached_property
    def _graph(self) -> dict:
        """The NLP as a CasADi MX graph (objective, constraints, the KKT-check function),
        built on first use: only IPOPT and the check of IPOPT's results need it (its
        build time is added to ``build_seconds``)."""
        t0 = time.perf_counter()
        n = self.n
        core, _ = cell_functions(self.model)
        x = ca.MX.sym("x", 3 * n + 2)
        geo = ca.MX.sym("geo", self.ngeo, n)
        stiffness = ca.MX.sym("stiffness")  # largest modulus: objective O(1) at any eta
        R, P, F = x[: n + 1], x[n + 1: 2 * n + 2], x[2 * n + 2:]
        e, g = core.map(n)(R[:-1].T, R[1:].T, P[:-1].T, P[1:].T, F.T, geo)
        scale = self.scale
        nlp = {"x": x, "p": ca.vertcat(ca.vec(geo), stiffness),
               "f": scale / stiffness * ca.sum2(e), "g": g.T}
        # KKT check: Lagrangian gradient and the magnitudes of the terms that cancel in it
        lam = ca.MX.sym("lam", n)
        xs = [R[:-1].T, R[1:].T, P[:-1].T, P[1:].T, F.T]
        local = ca.vertcat(*[ca.SX.sym(f"v{i}") for i in range(5)])
        gsym = ca.SX.sym("geo", self.ngeo)
        ce, cg = core(*ca.vertsplit(local), gsym)
        cell_grads = ca.Function("cell_grads", [local, gsym],
                                 [ca.gradient(ce, local), ca.gradient(cg, local)]).map(n)
        ge, gg = cell_grads(ca.vertcat(*xs), geo)
        kkt = BufferedFunction(ca.Function(
            "kkt", [x, ca.vec(geo), stiffness, lam],
            [ca.densify(scale / stiffness * ge), ca.densify(gg * ca.repmat(lam.T, 5, 1)),
             ca.densify(g.T)]))
        self.build_seconds += time.perf_counter() - t0
        return {"nlp": nlp, "kkt": kkt}

    # ---------------------------------------------------------------- layout
    @property
    def nx(self) -> int:
        return 3 * self.n + 2

    def split(self, x):
        n = self.n
        x = np.asarray(x, dtype=float).ravel()
        return x[: n + 1], x[n + 1: 2 * n + 2], x[2 * n + 2:]

    def stiffness(self, geo: np.ndarray) -> float:
        """Largest stretching modulus over the mesh, relative to its classical value 4:
        divides the objective so that its gradients stay O(1) as |eta| -> 1."""
        if not self.model.uses_eta:
            return 1.0
        return float(np.max(geo[len(GEOMETRY_KEYS)]) / 4.0)  # abar_ss = 4/(1-eta^2)^2

    def geometry_data(self, nodes: np.ndarray, pvec: np.ndarray) -> np.ndarray:
        """Per-interval data (rows GEOMETRY_KEYS, then the moduli), shape (ngeo, n);
        read-only (the last few are remembered: a solve asks for them several times)."""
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
        n = self.n
        lbx = np.full(self.nx, -np.inf)
        ubx = np.full(self.nx, np.inf)
        for i, end in enumerate(self.scene.ends):
            if end == POLE:
                j = 0 if i == 0 else n
                psi = float(self.scene.midline(float(nodes[j]))[2])
                lbx[j] = ubx[j] = 0.0
                lbx[n + 1 + j] = ubx[n + 1 + j] = psi
        return lbx, ubx

    def initial_guess(self, nodes: np.ndarray) -> np.ndarray:
        """The undeformed shape: compatible up to O(h^2)."""
        r, _, psi = self.scene.midline(nodes)
        r = np.asarray(r, dtype=float).ravel()
        psi = np.asarray(psi, dtype=float).ravel()
        F = np.ones(self.n)
        return np.concatenate([r, psi, F])

    def nlp_parameters(self, geo: np.ndarray, stiffness: float | None = None) -> np.ndarray:
        """The NLP's parameter vector from the per-interval data (and the scaling)."""
        return np.append(geo.ravel(order="F"), self.stiffness(geo) if stiffness is None else stiffness)

    def solve(self, nodes, pvec, x0=None, lam_x0=None, lam_g0=None, ipopt=None):
        """Run IPOPT; returns (x, lam_x, lam_g, stats, seconds)."""
        solver = self._solver_with(()) if not ipopt else self.solver_with(ipopt)
        lbx, ubx = self.bounds(nodes)
        geo = self.geometry_data(nodes, pvec)
        args = dict(x0=self.initial_guess(nodes) if x0 is None else x0,
                    p=self.nlp_parameters(geo), lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        if lam_x0 is not None:
            args["lam_x0"] = lam_x0
        if lam_g0 is not None:
            args["lam_g0"] = lam_g0
        t0 = time.perf_counter()
        res = solver(**args)
        seconds = time.perf_counter() - t0
        return (np.asarray(res["x"]).ravel(), np.asarray(res["lam_x"]).ravel(),
                np.asarray(res["lam_g"]).ravel(), solver.stats(), seconds)

    def solver_with(self, ipopt: Mapping) -> ca.Function:
        """IPOPT with extra options; a bad option is an InputError, not a CasADi error."""
        if not isinstance(ipopt, Mapping):
            raise InputError(f"ipopt options must be a mapping, not {type(ipopt).__name__}")
        try:
            return self._solver_with(tuple(sorted(ipopt.items())))
        except (RuntimeError, TypeError, NotImplementedError) as exc:
            msg = str(exc).strip().splitlines()[-1]
            raise InputError(f"invalid IPOPT options {dict(ipopt)!r}: {msg}") from None

    def _solver_with(self, ipopt_items: tuple) -> ca.Function:
        """IPOPT on this NLP with DEFAULT_IPOPT updated by ``ipopt_items``, built on first
        use (most solves never need IPOPT) and cached on the instance (a cache on the
        method would keep every Discretisation alive)."""
        cache = self.__dict__.setdefault("_solvers", {})
        if ipopt_items not in cache:
            if len(cache) >= 8:
                cache.pop(next(iter(cache)))
            opts = dict(DEFAULT_IPOPT)
            opts.update(dict(ipopt_items))
            t0 = time.perf_counter()
            cache[ipopt_items] = ca.nlpsol(
                "casshell_" + casadi_name(self.scene.name), "ipopt", self._graph["nlp"],
                {"ipopt": opts, "print_time": False, "error_on_fail": False,
                 "expand": self.expand})
            self.ipopt_build_seconds = time.perf_counter() - t0
        return cache[ipopt_items]

    def stationarity(self, nodes, pvec, x, lam_g) -> tuple[float, float]:
        """Independent KKT check of a solution: (relative stationarity, max residual).

        The gradient of the Lagrangian is assembled cell by cell; its largest entry on
        the free unknowns is divided, entry by entry, by the sum of the absolute values
        of the cell contributions that cancel in it, so the measure is scale-free and
        holds each region to its own stiffness: its floor is the rounding of those
        terms, whatever the thickness, mesh or stiffness.  The residual is that of the compatibility relation per unit length.
        """
        n = self.n
        geo = self.geometry_data(nodes, pvec)
        ge, gg, res = self._graph["kkt"](x, geo.ravel(order="F"), self.stiffness(geo), lam_g)
        idx = np.concatenate([off + shift + np.arange(n) for off, shift in
                              ((0, 0), (0, 1), (n + 1, 0), (n + 1, 1), (2 * n + 2, 0))])
        grad = np.bincount(idx, weights=(ge + gg).ravel(), minlength=self.nx)
        mag = np.bincount(idx, weights=(np.abs(ge) + np.abs(gg)).ravel(), minlength=self.nx)
        lbx, ubx = self.bounds(nodes)
        free = lbx != ubx
        rel = float(np.max(np.abs(grad[free]) / stationarity_units(mag[free])))
        return rel, float(np.max(np.abs(res)))

    def postprocess(self, nodes, pvec, x) -> dict[str, np.ndarray]:
        """Midpoint data of a solution: geometry, strains, weighted energy parts per cell."""
        R, P, F = self.split(x)
        geo = self.geometry_data(nodes, pvec)
        out = self.post(R[:-1][None], R[1:][None], P[:-1][None], P[1:][None], F[None], geo)
        data = {k: geo[i].copy() for i, k in enumerate(GEOMETRY_KEYS)}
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
    """The cached NLP for (scene, model, n): built on first use only."""
    return Discretisation(scene, model, n)
