"""All the equilibria at fixed parameters that deflation reaches from the undeformed shape.

Deflation (Farrell, Birkisson and Funke, SIAM J. Sci. Comput. 37, A2026, 2015): once a
solution ``r`` of the KKT equations F(z) = 0 is known, Newton's method is run on the
deflated equations

    G(z) = M(z) F(z),     M(z) = prod_r ( ||x - x_r||_W^-p + sigma ),

which have the same solutions except the known ones (where M is infinite), so that it
converges to another one or fails.  ``x`` is the shape part of ``z`` (the multipliers
left out) and ``||.||_W`` the metric of the traces' arclength, the root mean square of
the shape unknowns (rt, psit, fs); p = 1 and sigma = 1 (:data:`~casshell.continuation.deflsearch.POWER`, :data:`~casshell.continuation.deflsearch.SHIFT`).  A deflated Newton step is the
plain one scaled (Sherman-Morrison on J_G = M J + F grad(M)^T):

    dz_G = dz / (1 - grad(log M) . dz),     dz = -J^-1 F,

so each iteration costs one banded factorisation of the plain KKT matrix, as in every
other Newton iteration of casshell; the step is damped by backtracking on ||G||_2.

The search runs on the coarsest of the nested meshes (n/4 with three levels: cheaper,
and its basins are those of the continuum's solutions), and each solution it finds is
solved on n by Newton from its interpolation.  The starts: the undeformed shape first, again and again while it leads to new
solutions; then, for every solution found, the points a fraction :data:`BETWEEN` of
the way to each solution found before it (where a saddle between two minima lies), and
the solution moved by ``eps (z0 - r)`` towards (eps > 0) or away from the undeformed
shape ``z0`` for each eps of :data:`PERTURBATIONS`; and, first, an unstable solution
moved either way along the unstable mode of an index-1 saddle (by :data:`MODE_STEPS`
in the metric: down both sides of it, towards the minima it separates, which also
breaks a symmetry that every other start shares: Newton's method keeps a symmetric
start symmetric, and the mirror-image pair of a broken symmetry is reached only from
the symmetric saddle's antisymmetric unstable mode).  Every
converged deflated iterate is polished by plain Newton (casshell's acceptance rule),
kept if it is not a solution already found, solved on n from its interpolation and
again on the nested meshes n/2 and n/4 from the restriction of that, extrapolated like :func:`casshell.solve` with error bars,
and classified by the inertia of the reduced Hessian (``n_negative``).  Deflation finds
solutions that continuation from the undeformed shape can miss (branches not connected
to it), but it is a search: a solution it does not find is not proved absent.
Contact is not imposed: every shape carries the geometric check.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..display import params_text, pm
from ..errors import CasshellWarning, InputError, SolverError
from ..linalg.inertia import negative_modes
from ..problem.arguments import DEFAULT_MODEL, merged_options, split_keywords, with_params
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import (ErrorEstimate, ResultBase, _flag, _int, _num, loading, read_provenance,
                       versions, write_json)
from ..results.base import checked_header
from ..solvers.cascade import DEFAULT_N, check_n
from ..solvers.extrapolation import estimate
from .analysis import Equilibrium, barriers_between
from .branch import _state
from .levels import nested_systems
from .deflsearch import (PERTURBATIONS, POWER, SAME_SOLUTION, SHIFT, _Deflated, _distance2,
                         deflated_search)
from .system import ShellSystem

__all__ = ["equilibria", "Equilibria", "FoundEquilibrium", "POWER", "SHIFT", "PERTURBATIONS"]



@dataclass
class FoundEquilibrium(Equilibrium):
    """One equilibrium found by deflation (an :class:`~casshell.Equilibrium` of no
    branch: ``value``, ``branch`` and ``segment`` unset): ``d`` and ``energy`` the best
    estimates (extrapolated over the nested meshes) with error bars in ``error``, the
    values on the n mesh in ``d_mesh``, ``energy_mesh``; ``n_negative`` the number of
    negative eigenvalues of the reduced Hessian (0: stable); the shape check of the n
    mesh; which start reached it and in how many deflated Newton iterations."""

    start: str = ""
    iterations: int = 0

    def to_dict(self) -> dict:
        return {"d": self.d, "energy": self.energy, "error": self.error.to_dict(),
                "d_mesh": self.d_mesh, "energy_mesh": self.energy_mesh,
                "n_negative": self.n_negative, "stable": self.stable, "lowest": self.lowest,
                "self_intersects": self.self_intersects,
                "interpenetrates": self.interpenetrates, "min_gap": self.min_gap,
                "start": self.start, "iterations": self.iterations, "value": self.value,
                "branch": self.branch, "segment": self.segment,
                "energy_split_mesh": None if self.energy_split_mesh is None
                else dict(self.energy_split_mesh)}

    @classmethod
    def from_dict(cls, data: dict) -> "FoundEquilibrium":
        split = data.get("energy_split_mesh")
        return cls(value=_num(data.get("value")), branch=_int(data.get("branch", -1), "branch", -1),
                   segment=_int(data.get("segment", -1), "segment", -1), d=_num(data["d"]),
                   energy=_num(data["energy"]),
                   n_negative=_int(data["n_negative"], "n_negative", -1),
                   lowest=_flag(data.get("lowest", False), "lowest"),
                   error=ErrorEstimate.from_dict(data.get("error")),
                   d_mesh=_num(data.get("d_mesh")), energy_mesh=_num(data.get("energy_mesh")),
                   energy_split_mesh=None if split is None else {
                       str(k): _num(v) for k, v in split.items()},
                   self_intersects=_flag(data.get("self_intersects", False), "self_intersects"),
                   interpenetrates=_flag(data.get("interpenetrates", False), "interpenetrates"),
                   min_gap=_num(data.get("min_gap")), start=str(data.get("start", "")),
                   iterations=_int(data.get("iterations", 0), "iterations", 0))


@dataclass(eq=False)
class Equilibria(ResultBase):
    """The equilibria deflation found at one set of parameters, in order of d, with the
    search's cost: ``starts`` (initial guesses tried), ``solves`` (deflated Newton
    runs), ``iterations`` (their Newton iterations in all) and ``seconds``; ``states``
    their (x, lam) on n (saved in its file too)."""

    kind = "equilibria"
    version = 1

    scene: object
    model: object
    params: dict
    n: int
    equilibria: list
    starts: int
    solves: int
    iterations: int
    seconds: float
    levels: int = 1
    versions: dict = field(default_factory=dict)
    states: list = field(default_factory=list, repr=False)  # (x, lam) on n, in order
    unexplored: int = 0  # starts left when the budget ran out (0: the search is complete)
    options: dict = field(default_factory=dict)  # max_iter, max_solves, levels asked

    def __post_init__(self):
        for i, e in enumerate(self.equilibria):  # (each knows where its state is)
            e.__dict__["_home"] = (self, i)

    def __len__(self) -> int:
        return len(self.equilibria)

    def _describe(self, e) -> str:
        how = ("stable" if e.n_negative == 0 else "stability not computed" if e.n_negative < 0
               else f"{e.n_negative} negative")
        return (f"d = {pm(e.d, e.error.d)}, E = {pm(e.energy, e.error.energy, 10)} "
                f"({how}{', lowest' if e.lowest else ''})")

    def __repr__(self) -> str:
        params = params_text(self.scene, self.params, "=")
        found = "; ".join(self._describe(e) for e in self.equilibria[:4])
        more = f"; +{len(self.equilibria) - 4} more" if len(self.equilibria) > 4 else ""
        return (f"Equilibria({self.scene.name}, {self.model.name}, {params}, n={self.n}, "
                f"{len(self.equilibria)} found: {found}{more}; {self.starts} starts, "
                f"{self.seconds:.2f} s)")

    def _display_rows(self) -> list[tuple[str, str]]:
        rows = [("scene, model", f"{self.scene.name}, {self.model.name}"),
                ("parameters", params_text(self.scene, self.params)),
                ("search", f"{self.starts} starts, {self.solves} deflated solves, n = {self.n}"
                           + (f", {self.unexplored} starts left" if self.unexplored else ""))]
        rows += [(f"equilibrium {i + 1}", self._describe(e))
                 for i, e in enumerate(self.equilibria)]
        return rows

    def __iter__(self):
        return iter(self.equilibria)

    def barriers(self) -> list[dict]:
        """The energy barriers between the found equilibria
        (:func:`casshell.continuation.analysis.barriers_between`): from each stable
        neighbour in d to each index-1 saddle, with error bars."""
        return barriers_between(self.equilibria)

    def to_dict(self, states: bool = False) -> dict:
        """JSON-ready content (``barriers`` derived, not read back); with ``states`` also
        the equilibria's unknowns (as :meth:`save` writes them)."""
        return {**self.header(), **self.provenance(), "levels": self.levels,
                "equilibria": [e.to_dict() for e in self.equilibria],
                "barriers": self.barriers(),
                "starts": self.starts, "solves": self.solves, "iterations": self.iterations,
                "unexplored": self.unexplored,
                **({"states": [[np.asarray(x), np.asarray(lam)] for x, lam in self.states]}
                   if states else {})}

    def save(self, path, states: bool = True):
        """Write the equilibria as strict JSON, atomically (with their states unless
        ``states`` is False: then :func:`casshell.energy_profile` cannot start from
        the loaded result)."""
        return write_json(path, self.to_dict(states))

    @classmethod
    def from_dict(cls, data: dict, scene=None, model=None, source: str = "data") -> "Equilibria":
        with loading(source, cls.kind):
            checked_header(cls, data, source)
            prov = read_provenance(data, scene, model, source)
            found = [FoundEquilibrium.from_dict(e) for e in data["equilibria"]]
            states = [_state(st, prov["n"]) for st in data.get("states", [])]
            if states and len(states) != len(found):
                raise ValueError(f"{len(states)} states for {len(found)} equilibria")
            return cls(**prov, equilibria=found, states=states,
                       levels=_int(data.get("levels", 1), "levels", 1),
                       **{k: _int(data[k], k, 0) for k in ("starts", "solves", "iterations")},
                       unexplored=_int(data.get("unexplored", 0), "unexplored", 0))


def equilibria(scene="volvox", model=DEFAULT_MODEL, *, n: int = DEFAULT_N, params=None,
               options=None, levels: int = 3, max_iter: int = 200, max_solves: int = 60,
               progress: bool | None = None, **kw) -> Equilibria:
    """Every equilibrium at the given parameters that deflation reaches from the
    undeformed shape (module docstring), contact-free (no ``contact`` choice: deflation
    has no contact conditions), with error bars.

    Parameters
    ----------
    scene, model, n, params
        As for :func:`casshell.solve` (default model ``"large-bending"``); scene
        parameters as keywords still work but are deprecated.
    options : mapping, optional
        The option keywords below as one mapping (``{"levels": 2}``).
    levels : int
        Nested meshes n, n/2, n/4 solved and extrapolated (3, the default), or fewer.
    max_iter : int
        Newton iterations of one deflated run.
    max_solves : int
        Most deflated runs in all.
    progress : bool or callable, optional
        A bar over the deflated runs (None: in a terminal or notebook; False: none; a
        callable ``(runs, note)``: called instead).

    Returns
    -------
    Equilibria
        The equilibria in order of d (the lowest-energy one flagged ``lowest``) and the
        number of starts, runs and iterations the search needed.
    """
    t0 = time.perf_counter()
    sc, md = get_scene(scene), get_model(model)
    scene_kw, _ = split_keywords("equilibria", sc, kw)
    params = with_params("equilibria", params, scene_kw)
    levels, max_iter, max_solves = merged_options(
        "equilibria", options, {"levels": levels, "max_iter": max_iter,
                                "max_solves": max_solves},
        {"levels": 3, "max_iter": 200, "max_solves": 60}).values()
    n = check_n(n)
    p = sc.resolve(params)
    sc.check_intrinsic(p)
    md.check(sc, p)
    for name, v in (("levels", levels), ("max_iter", max_iter), ("max_solves", max_solves)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise InputError(f"{name} must be a positive integer, not {v!r}")
    if levels > 3:
        raise InputError("levels must be 1, 2 or 3 (nested meshes n, n/2, n/4)")
    fine = ShellSystem(sc, md, "t", p, n)
    systems = nested_systems(fine, levels)
    mu = float(p["t"])
    search = systems[-1]  # the search runs on the coarsest mesh, its finds go up to n
    srch = search.system
    defl = _Deflated(srch, mu)
    z0 = srch.kkt.z_from(srch.disc.initial_guess(srch.nodes), np.zeros(srch.m))
    found: list[FoundEquilibrium] = []
    known_fine: list[np.ndarray] = []
    Wn = np.asarray(fine.W[:-1], dtype=float)  # the metric on n, to tell solutions apart

    def polish(z):
        st = search.at_value(np.append(z, mu), mu)  # plain Newton, the acceptance rule
        return None if st is None else st.w[:-1]

    with Progress(f"equilibria ({md.name})", 0, max_solves, progress) as bar:
        def on_run(runs, found_now):
            bar.update(runs, f"{runs} deflated runs, {found_now} found")
        hits, starts, solves, iterations, unexplored = deflated_search(
            defl, [("undeformed", z0)], polish, z0, max_iter=max_iter, max_solves=max_solves,
            modes=lambda z: _unstable_modes(srch, z, mu), on_run=on_run)
        homotopy_state = None
        if not hits:  # Newton from the undeformed shape diverges (large k): the minimum that
            # solve() reaches, by its homotopy from the undeformed shape, starts the search
            try:
                top = systems[0]
                st_h = top.system.start(top.cont, mu)
                zh = (st_h.w[:-1] if search is top else
                      search.restrict(top.system.x_of(st_h), top.system.kkt.z.multipliers(st_h.w[:-1]))[:-1])
            except SolverError as exc:
                warnings.warn(f"equilibria: neither deflated Newton nor the homotopy from the "
                              f"undeformed shape converged ({exc}): nothing found",
                              CasshellWarning, stacklevel=2)
            else:
                more = deflated_search(defl, [("homotopy", zh)], polish, z0, max_iter=max_iter,
                                       max_solves=max(max_solves - solves, 1),
                                       modes=lambda z: _unstable_modes(srch, z, mu),
                                       on_run=lambda r, f: on_run(solves + r, f))
                hits = more[0]
                starts, solves, iterations, unexplored = (starts + more[1], solves + more[2],
                                                          iterations + more[3], more[4])
                if not hits:  # no counterpart on the search's mesh: the solution on n itself
                    homotopy_state = st_h
    for tag, its, zs in hits:
        st = srch.state_at(srch.x_of_w(np.append(zs, mu)), srch.kkt.z.multipliers(zs), mu)
        st_n = st if search is systems[0] else _prolonged(search, systems[0], st, mu)
        if st_n is None:  # no solution on n from it (a solution of the coarse mesh only)
            continue
        zn = st_n.w[:-1]
        if any(_distance2(Wn, zn, r) <= SAME_SOLUTION**2 for r in known_fine):
            continue
        known_fine.append(zn)
        found.append(_classified(systems, st_n, mu, tag, its))
        found[-1]._state = (fine.x_of(st_n), fine.kkt.z.multipliers(zn).copy())
    if homotopy_state is not None:
        zn = homotopy_state.w[:-1]
        found.append(_classified(systems, homotopy_state, mu, "homotopy", 0))
        found[-1]._state = (fine.x_of(homotopy_state), fine.kkt.z.multipliers(zn).copy())
    found.sort(key=lambda e: e.d)
    if found:
        min(found, key=lambda e: e.energy).lowest = True
    states = [e.__dict__.pop("_state") for e in found]
    crossing = [e for e in found if e.self_intersects or e.interpenetrates]
    if crossing:
        warnings.warn(f"equilibria: {len(crossing)} of the {len(found)} equilibria pass "
                      f"through the sheet itself or the axis (d = "
                      f"{', '.join(f'{e.d:.4f}' for e in crossing)}; smallest gap "
                      f"{min(e.min_gap for e in crossing):.3g}): deflation is contact-free, "
                      f"as the paper's equilibria; solve or trace with contact=True keeps the "
                      f"sheet off itself", CasshellWarning, stacklevel=2)
    if unexplored:
        warnings.warn(f"equilibria: the budget of {max_solves} deflated runs ran out with "
                      f"{unexplored} starts left: the search is not complete (max_solves)",
                      CasshellWarning, stacklevel=2)
    return Equilibria(scene=sc, model=md, params=dict(p), n=n, equilibria=found,
                      starts=starts, solves=solves, iterations=iterations,
                      seconds=time.perf_counter() - t0, levels=len(systems),
                      versions=versions(), states=states, unexplored=unexplored,
                      options={"levels": levels, "max_iter": max_iter,
                               "max_solves": max_solves})


def _unstable_modes(system: ShellSystem, z: np.ndarray, mu: float) -> list[np.ndarray]:
    """The unstable mode of the solution z if it is an index-1 saddle (the eigenvector of
    the negative eigenvalue of its reduced Hessian,
    :func:`casshell.linalg.inertia.negative_modes`), as a direction in z (multipliers
    unchanged) of unit W-norm, the metric of the search; none otherwise."""
    P = system.evaluate(np.append(z, mu), derivative=False)
    if system.kkt.negative_curvature(P) != 1:  # (the sparse inertia first: cheap)
        return []
    out = []
    modes = negative_modes(P.J, system.nf, system.mass())
    for v in modes if len(modes) == 1 else ():  # an index-1 saddle's
        dz = np.zeros_like(z)
        dz[:system.nf] = v
        norm = math.sqrt(float(dz @ (system.W[:-1] * dz)))
        if norm > 0:
            out.append(dz / norm)
    return out


def _prolonged(search, finest, st, mu: float):
    """The solution on the finest mesh (its LevelSystem ``finest``) by Newton from a
    search-mesh solution st, interpolated (None if Newton fails)."""
    s, fine = search.system, finest.system
    x, lam = s.x_of(st), s.kkt.z.multipliers(st.w[:-1])
    xf = s.disc.layout.resample(x, s.nodes, fine.disc.layout, fine.nodes)
    lf = s.disc.layout.resample_multipliers(lam, s.nodes, fine.nodes)
    return finest.at_value(np.append(fine.kkt.z_from(xf, lf), mu), mu)


def _classified(systems, st, mu: float, start: str, its: int) -> FoundEquilibrium:
    """The found equilibrium on the finest mesh, solved again on the coarser ones from
    its restriction, extrapolated, with its stability and shape check."""
    fine = systems[0]
    pt, (x, lam) = fine.system.point(st, None, eigenvalues=False)
    levels = [fine.level(st)]
    for lv in systems[1:]:
        sc = lv.at_value(lv.restrict(x, lam), mu)
        if sc is None:
            break
        levels.append(lv.level(sc))
    energy, d, err, _ = estimate(*(levels + [None, None])[:3])
    return FoundEquilibrium(value=math.nan, branch=-1, segment=-1, d=d, energy=energy,
                            n_negative=pt.n_negative, error=err,
                            d_mesh=pt.d, energy_mesh=pt.energy,
                            self_intersects=bool(pt.self_intersects),
                            interpenetrates=bool(pt.interpenetrates),
                            min_gap=float(pt.min_gap), start=start, iterations=its)
