"""The energy along d at fixed parameters: the stationary points of E at prescribed d.

At prescribed d a stationary point of the energy satisfies the KKT equations with one
more multiplier, the force ``nu`` conjugate to d:

    F(z) + nu grad d(z) = 0,      d(z) = d*,

(F the KKT equations of the shell, ``grad d`` the gradient of the posterior
displacement over the unknowns, scaled like the objective).  :class:`ProfileSystem` is
that family with ``nu`` as its parameter (its Jacobian the banded KKT matrix plus
``nu H_d``, the Hessian of d cell by cell), so the continuation core follows it by
pseudo-arclength in nu through its folds in d.  By the envelope theorem
dE/dd = -(2 pi t / c) nu along it (the objective is c / (2 pi t) times E, ``c`` its
scale): E is stationary along d exactly
where nu = 0, at the equilibria, which are located there by Newton at zero force.

d is not a reaction coordinate of every landscape: on the Volvox S-curves
(classical w = 0.8, k = 5) the family through the lowest minimum rises in E with d to a
fold in d, turns back at a second fold right beside the index-1 saddle (a cusp of the
curve in the (d, E) plane) and passes the saddle, where E along the family is stationary
(at fixed d the saddle is itself a saddle), so the barrier between two minima
is not the maximum of a single-valued E(d): it is E(saddle) - E(minimum), from the
equilibria themselves (:meth:`casshell.Equilibria.barriers`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps

from ..discrete.kkt import KKTPoint
from ..discrete.quantities import light_state
from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options, split_keywords, with_params
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import ResultBase, _int, _num, loading, read_provenance, versions
from ..results.base import checked_header
from ..solvers.cascade import DEFAULT_N, check_n
from ..solvers.newton import accept, turning
from .core import Continuer
from .deflation import Equilibria, equilibria
from .system import ShellSystem

__all__ = ["energy_profile", "EnergyProfile", "ProfileSystem"]


class ProfileSystem:
    """F(z) + nu grad d(z) = 0 at the fixed scene parameters of ``base``, with nu the
    continuation parameter (module docstring): the system protocol of
    :class:`~casshell.continuation.core.Continuer`."""

    def __init__(self, base: ShellSystem, mu: float):
        self.base, self.mu = base, float(mu)
        self.kkt, self.disc, self.nodes = base.kkt, base.disc, base.nodes
        self.nf, self.m = base.nf, base.m
        self.W = np.array(base.W, dtype=float)
        self.W[-1] = 1.0
        self._h = np.diff(self.nodes)

    def _d_terms(self, z: np.ndarray):
        x = self.kkt.x_from(z, self.base.xfix)
        g = self.disc.layout.d_gradient(self.nodes, x)
        gz = np.concatenate([g[self.kkt.free_idx], np.zeros(self.m)])
        u = self.disc.layout.split(x)
        pm = 0.5 * (u.psit[1:] + u.psit[:-1])
        H = np.zeros((5, 5, len(pm)))  # d = const - sum h fs sin(pm), per cell
        a = 0.25 * self._h * u.fs * np.sin(pm)  # in LOCAL order (rt0, rt1, psit0, psit1, fs)
        b = -0.5 * self._h * np.cos(pm)
        for i in (2, 3):
            for j in (2, 3):
                H[i, j] = a
            H[i, 4] = H[4, i] = b
        return gz, H

    def evaluate(self, w: np.ndarray, derivative: bool = True) -> KKTPoint:
        z, nu = w[:-1], float(w[-1])
        P = self.base.evaluate(np.append(z, self.mu), derivative=False)
        gz, H = self._d_terms(z)
        return KKTPoint(P.F + nu * gz, None, gz, None, P.cells,
                        data=P.data + nu * self.kkt.cell_hessian_data(H),
                        pattern=P._pattern, energies=P.energies)

    def residual(self, w: np.ndarray) -> KKTPoint:
        return self.evaluate(w, False)

    def factor(self, P: KKTPoint):
        return self.kkt.factor(P)

    def bordered(self, P: KKTPoint, row: np.ndarray):
        return sps.bmat([[P.J, P.Fmu[:, None]], [row[None, :]]], format="csc")

    def check(self, w: np.ndarray, P: KKTPoint, floor: bool = True):
        nf = self.nf
        units = self.kkt.units(P) + abs(float(w[-1])) * np.abs(P.Fmu[:nf])
        rel = float(np.max(np.abs(P.F[:nf]) / units))
        psit = self.disc.split(self.kkt.x_from(w[:-1], self.base.xfix)).psit
        return accept(rel, float(np.max(np.abs(P.F[nf:]))), turn=turning(psit))


@dataclass(eq=False)
class EnergyProfile(ResultBase):
    """The energy along d at fixed parameters (one mesh, n): ``curves``, each the family
    of stationary points of E at prescribed d through some of the equilibria, followed by
    pseudo-arclength continuation in the force (it may fold in d: E is then not a
    single-valued function of d), as {"d", "energy", "force"} arrays (force = -dE/dd,
    C = 1 units); ``stationary`` the points where the force vanishes, located by Newton
    at zero force from the curve (the equilibria, by a method independent of the
    search that found them): [{"d", "energy", "curve"}]; ``equilibria`` the deflation
    result the curves started from (saved inside its file); ``options``: the call's
    (margin, max_points)."""

    kind = "energyprofile"
    version = 1

    scene: object
    model: object
    params: dict
    n: int
    curves: list
    stationary: list
    equilibria: object
    seconds: float
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {**self.header(), **self.provenance(),
                "curves": [{k: np.asarray(v).tolist() for k, v in c.items()}
                           for c in self.curves],
                "stationary": self.stationary, "equilibria": self.equilibria.to_dict(states=True)}

    @classmethod
    def from_dict(cls, data: dict, scene=None, model=None, source: str = "data") -> "EnergyProfile":
        with loading(source, cls.kind):
            checked_header(cls, data, source)
            prov = read_provenance(data, scene, model, source)
            curves = []
            for c in data["curves"]:
                if set(c) != {"d", "energy", "force"}:
                    raise ValueError("a curve holds d, energy and force")
                arr = {k: np.asarray([_num(v) for v in c[k]], dtype=float) for k in c}
                if len({a.shape for a in arr.values()}) != 1:
                    raise ValueError("a curve's d, energy and force differ in length")
                curves.append({k: arr[k] for k in ("d", "energy", "force")})
            stationary = [{"d": _num(q["d"]), "energy": _num(q["energy"]),
                           "curve": _int(q["curve"], "curve", 0)} for q in data["stationary"]]
            if any(q["curve"] >= len(curves) for q in stationary):
                raise ValueError("a stationary point's curve is not one of the curves")
            found = Equilibria.from_dict(data["equilibria"], prov["scene"], prov["model"],
                                         source)
            return cls(**prov, curves=curves, stationary=stationary, equilibria=found)


def energy_profile(scene="volvox", model=DEFAULT_MODEL, *, n: int = DEFAULT_N,
                   params=None, options=None, margin: float = 0.3, max_points: int = 600,
                   found=None, progress: bool | None = None, **kw) -> EnergyProfile:
    """The energy along d at fixed parameters (module docstring): from every equilibrium
    that :func:`casshell.equilibria` finds (or of ``found``, its result for the same
    problem and n) not already on a curve, the family of constrained stationary points
    followed both ways until d leaves the range of the equilibria widened by ``margin``.
    Contact-free; one mesh.  ``model`` defaults to ``"large-bending"`` (as every
    analysis); ``params``: the scene parameters (as keywords: deprecated); ``options``:
    ``margin`` and ``max_points`` as one mapping; ``progress``: a bar over the
    equilibria started from (None: in a terminal or notebook; False: none; a callable)."""
    t0 = time.perf_counter()
    sc, md = get_scene(scene), get_model(model)
    scene_kw, _ = split_keywords("energy_profile", sc, kw)
    params = with_params("energy_profile", params, scene_kw)
    margin, max_points = merged_options("energy_profile", options, {
        "margin": margin, "max_points": max_points}, {"margin": 0.3, "max_points": 600}).values()
    n = check_n(n)
    p = sc.resolve(params)
    if isinstance(margin, bool) or not (isinstance(margin, (int, float)) and math.isfinite(margin)
                                        and margin > 0):
        raise InputError(f"margin must be a positive number, not {margin!r}")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 2:
        raise InputError(f"max_points must be an integer >= 2, not {max_points!r}")
    if found is None:
        found = equilibria(sc, md, n=n, params=p,  # (its own bar; a callable gets the
                           progress=False if callable(progress) else progress)  # profile's)
    elif not (found.scene.name == sc.name and found.model.name == md.name and found.n == n
              and found.params == p):
        raise InputError("found must be the equilibria of the same scene, model, n and "
                         "parameters")
    if not len(found):
        raise SolverError("no equilibrium found to start the energy profile from")
    base = ShellSystem(sc, md, "t", p, n)
    mu = float(p["t"])
    pv = sc.vector(p)
    ds = [e.d_mesh for e in found]
    lo, hi = min(ds) - margin, max(ds) + margin
    span = 50.0  # force range in the objective's scaling (a hundred times Volvox's)
    prof = ProfileSystem(base, mu)
    cont = Continuer(prof, mu_scale=span)

    def state_d(w):
        return base.disc.d(base.nodes, base.x_of_w(np.append(w[:-1], mu)))

    def measured(st):  # (d, E) from the cell energies of the point's own evaluation
        q = light_state(base.disc, base.nodes, pv, base.x_of_w(np.append(st.w[:-1], mu)),
                        st.kkt.energies)
        return q.d, q.energy

    unit = 2 * math.pi * mu / base.c  # nu to C = 1 units: E = (2 pi t / c) objective
    curves, stationary, covered = [], [], set()
    with Progress(f"energy profile ({md.name})", 0, len(found), progress) as bar:
        for i, (e, (x, lam)) in enumerate(zip(found, found.states)):
            if i in covered:
                continue
            st = cont.solve_at(np.append(base.kkt.z_from(x, lam), 0.0))
            if st is None:
                continue
            halves = []
            for direction in (1.0, -1.0):
                def on_point(state, tau, fol):
                    return "d left the range" if not lo <= state_d(state.w) <= hi else None

                fol = cont.follow(st, direction, -direction * span, direction * span, step=0.002,
                                  max_step=0.005, min_step=1e-8, max_points=max_points,
                                  max_angle=20.0, on_point=on_point)
                halves.append(fol.states)
            states = halves[1][::-1] + halves[0][1:]
            dE = np.array([measured(q) for q in states])
            nu = np.array([q.w[-1] for q in states])
            k = len(curves)
            curves.append({"d": dE[:, 0], "energy": dE[:, 1], "force": nu * unit})
            for j in range(len(states) - 1):
                if nu[j] == 0.0 or nu[j] * nu[j + 1] < 0:
                    w0 = states[j].w if abs(nu[j]) <= abs(nu[j + 1]) else states[j + 1].w
                    root = cont.solve_at(np.append(w0[:-1], 0.0))  # zero force: an equilibrium
                    if root is None:
                        continue
                    d, energy = measured(root)
                    if any(abs(d - q["d"]) < 1e-9 for q in stationary):
                        continue
                    stationary.append({"d": d, "energy": energy, "curve": k})
                    covered.update(m for m, f in enumerate(found) if abs(f.d_mesh - d) < 1e-6)
            covered.add(i)
            bar.update(len(covered), f"{len(curves)} curve(s)")
    stationary.sort(key=lambda q: q["d"])
    return EnergyProfile(scene=sc, model=md, params=dict(p), n=n, curves=curves,
                         stationary=stationary, equilibria=found,
                         seconds=time.perf_counter() - t0, versions=versions(),
                         options={"margin": float(margin), "max_points": max_points})
