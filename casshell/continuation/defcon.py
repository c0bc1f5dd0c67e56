"""Deflated continuation: branches in one parameter, including those not connected to
the start (Farrell, Beentjes and Birkisson, arXiv:1603.00809; the idea of defcon).

At each value mu_i of a grid, every branch known at mu_{i-1} is continued by deflated
Newton from its last solution, the solutions already found at mu_i deflated (so two
branches never land on one solution); then deflated Newton runs again from every
solution of mu_{i-1}, with all the solutions of mu_i deflated: whatever it converges
to is a new branch (an isola that appears, or a branch through a bifurcation).  The
deflation is :class:`casshell.continuation.deflsearch._Deflated` (the deflation
operator, its damped Newton iteration) on any system with the continuation core's
protocol; every solution is polished by plain Newton and the acceptance rule.  A
branch ends where its continuation fails (a fold: the grid is one-way in mu).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..problem.arguments import DEFAULT_MODEL, merged_options, split_keywords, with_params
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import ResultBase, _flag, _int, _num, loading, read_provenance, versions
from ..results.base import checked_header
from ..solvers.cascade import DEFAULT_N, check_n
from .core import Continuer
from .deflsearch import SAME_SOLUTION, _Deflated, deflated_search
from .system import ShellSystem

__all__ = ["deflated_continuation", "deflated_branches", "DeflatedBranches"]


def deflated_branches(system, values, starts, *, max_iter: int = 100, max_solves: int = 60,
                      continuer: Continuer | None = None,
                      on_value=None) -> list[list[tuple[float, np.ndarray]]]:
    """The branches of ``system`` (the continuation core's protocol, parameter last in
    w) over the increasing or decreasing grid ``values``, from the unknown vectors
    ``starts`` at ``values[0]`` (there the full search of :func:`casshell.equilibria`,
    at most ``max_solves`` deflated runs; module docstring): [[(mu, z), ...], ...], one
    list per branch in order of discovery; ``on_value(i, branches)`` is called after each
    value (progress)."""
    values = [float(v) for v in values]
    cont = continuer or Continuer(system)

    def polish(z, mu):
        st = cont.solve_at(np.append(z, mu))
        return None if st is None else st.w[:-1]

    rng = np.random.default_rng(0)

    def search(defl, z0):
        z0 = np.asarray(z0, dtype=float).copy()
        if any(defl.distance2(z0, r) <= SAME_SOLUTION**2 for r in defl.known):
            # a start on a deflated solution goes nowhere (its Newton step is zero): off it
            z0 = z0 + 1e-2 * (1 + np.abs(z0)) * rng.standard_normal(z0.shape) * (defl.Wx > 0)
        z, _ = defl.newton(z0, max_iter)
        if z is None:
            return None
        zp = polish(z, defl.mu)
        if zp is None or any(defl.distance2(zp, r) <= SAME_SOLUTION**2 for r in defl.known):
            defl.known.append(z)  # (do not come back here)
            return None
        defl.known.append(zp)
        return zp

    defl = _Deflated(system, values[0])  # at the first value, the full search
    hits = deflated_search(defl, [("start", z) for z in starts],
                           lambda z: polish(z, values[0]), np.asarray(starts[0], dtype=float),
                           max_iter=max_iter, max_solves=max_solves)[0]
    branches: list[list] = [[(values[0], z)] for _, _, z in hits]
    alive = list(range(len(branches)))
    for i in range(1, len(values)):
        mu = values[i]
        defl = _Deflated(system, mu)
        previous = [branches[b][-1][1] for b in alive]  # every solution of the last value
        still = []
        for b in alive:  # continue the known branches
            z = search(defl, branches[b][-1][1])
            if z is not None:
                branches[b].append((mu, z))
                still.append(b)
        for z0 in previous:  # discover new ones from every solution of the last value
            while True:
                z = search(defl, z0)
                if z is None:
                    break
                branches.append([(mu, z)])
                still.append(len(branches) - 1)
        alive = still
        if on_value is not None:
            on_value(i, len(alive))
    return branches


@dataclass(eq=False)
class DeflatedBranches(ResultBase):
    """The branches that deflated continuation found: one dict per branch with arrays
    ``value``, ``d``, ``energy``, ``n_negative`` and ``crossing`` (the shape passes
    through itself; one mesh, n: mesh values), and where it was found (``found_at``:
    the first value, the start's or later); ``options``: the call's (values,
    max_iter)."""

    kind = "deflatedbranches"
    version = 1

    scene: object
    model: object
    param: str
    params: dict
    n: int
    branches: list
    seconds: float
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {**self.header(), **self.provenance(), "param": self.param,
                "branches": [{k: np.asarray(v).tolist() if isinstance(v, np.ndarray) else v
                              for k, v in b.items()} for b in self.branches]}

    @classmethod
    def from_dict(cls, data: dict, scene=None, model=None,
                  source: str = "data") -> "DeflatedBranches":
        with loading(source, cls.kind):
            checked_header(cls, data, source)
            prov = read_provenance(data, scene, model, source)
            param = data["param"]
            if param not in prov["scene"].names:
                raise ValueError(f"param {param!r} is not a parameter of the scene")
            return cls(**prov, param=param, branches=[_branch(b) for b in data["branches"]])


_COLUMNS = {"value": float, "d": float, "energy": float, "n_negative": int, "crossing": bool}


def _branch(b: dict) -> dict:
    """One saved branch of deflated continuation, its columns checked."""
    if set(b) != {*_COLUMNS, "found_at"}:
        raise ValueError(f"a branch holds {', '.join(_COLUMNS)} and found_at")
    out = {}
    for k, kind in _COLUMNS.items():
        if kind is float:
            out[k] = np.asarray([_num(v) for v in b[k]], dtype=float)
        elif kind is int:
            out[k] = np.asarray([_int(v, k, -1) for v in b[k]], dtype=int)
        else:
            out[k] = np.asarray([_flag(v, k) for v in b[k]], dtype=bool)
    if len({a.shape for a in out.values()}) != 1:
        raise ValueError("a branch's columns differ in length")
    out["found_at"] = _num(b["found_at"])
    return out


def deflated_continuation(scene="volvox", model=DEFAULT_MODEL, param: str = "k",
                          values=None, *, n: int = DEFAULT_N, params=None, options=None,
                          max_iter: int = 100, progress: bool | None = None,
                          **kw) -> DeflatedBranches:
    """Deflated continuation of a scene in ``param`` over the grid ``values`` (module
    docstring), from the undeformed shape at ``values[0]``; contact-free, one mesh.
    Each branch's points carry d, E and the number of negative eigenvalues.  ``model``
    defaults to ``"large-bending"`` (as every analysis); ``n``: the mesh's intervals;
    ``params``: the other scene parameters (as keywords: deprecated); ``options``:
    ``max_iter`` (the deflated Newton iterations of one solve, at most) as a mapping;
    ``progress``: a bar over the values (None: in a terminal or notebook; False: none;
    a callable)."""
    t0 = time.perf_counter()
    sc, md = get_scene(scene), get_model(model)
    scene_kw, _ = split_keywords("deflated_continuation", sc, kw)
    params = with_params("deflated_continuation", params, scene_kw)
    kw = {}
    (max_iter,) = merged_options("deflated_continuation", options, {"max_iter": max_iter},
                                 {"max_iter": 100}).values()
    n = check_n(n)
    if values is None or len(values) < 2:
        raise InputError("values must be a grid of at least two values of the parameter")
    values = [float(v) for v in values]
    if not all(math.isfinite(v) for v in values) or not (
            all(b > a for a, b in zip(values, values[1:])) or all(b < a for a, b in zip(values, values[1:]))):
        raise InputError("values must be finite and strictly monotone")
    if param not in sc.names:
        raise InputError(f"cannot continue in {param!r}: not a parameter of scene {sc.name!r}")
    p0 = sc.resolve(params, **{**kw, param: values[0]})
    sc.resolve(params, **{**kw, param: values[-1]})
    md.check(sc, p0)
    md.check(sc, sc.resolve(params, **{**kw, param: values[-1]}))
    system = ShellSystem(sc, md, param, p0, n)
    z0 = system.kkt.z_from(system.disc.initial_guess(system.nodes), np.zeros(system.m))
    with Progress(f"deflated continuation ({md.name}, {param})", 0, len(values) - 1,
                  progress) as bar:
        raw = deflated_branches(system, values, [z0], max_iter=max_iter,
                                on_value=lambda i, k: bar.update(i, f"{param} = {values[i]:g}: "
                                                                    f"{k} branch(es)"))
    cont = Continuer(system)
    out = []
    for br in raw:
        pts = []
        for mu, z in br:
            st = cont.solve_at(np.append(z, mu))
            if st is None:
                continue
            pt, _ = system.point(cont.full(st), None, eigenvalues=False)
            pts.append((mu, pt.d, pt.energy, pt.n_negative,
                        float(pt.self_intersects or pt.interpenetrates)))
        if pts:
            a = np.array(pts)
            out.append({"value": a[:, 0], "d": a[:, 1], "energy": a[:, 2],
                        "n_negative": a[:, 3].astype(int), "crossing": a[:, 4].astype(bool),
                        "found_at": float(a[0, 0])})
    return DeflatedBranches(scene=sc, model=md, param=param, params=dict(p0), n=n,
                            branches=out, seconds=time.perf_counter() - t0,
                            versions=versions(),
                            options={"values": values, "max_iter": max_iter})
