"""The 3D check of the shell theories: :func:`solve3d` (one parameter point, with error
bars from meshes halved along and across the shell), :func:`trace3d` (a parameter
path on one mesh, with the onset of instability located) and :func:`compare_shells`
(the shell theories' d and E against the 3D ones).  docs/model.md, section 7f."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, SolverError

__all__ = ["solve3d", "Solid3D", "trace3d", "Trace3D", "compare_shells", "error_row",
           "shell_curves", "DEFAULT_NS", "DEFAULT_NZ", "mesh_memory", "MAX_MESH_GB",
           "MAX_TRACE_POINTS", "SOLID3D_VERSION"]

DEFAULT_NS = 256  # elements along the midline (the comparison's resolution)
DEFAULT_NZ = 8  # elements across the thickness


MAX_MESH_GB = 4.0  # the largest estimated memory of one mesh's system and solve
MAX_TRACE_POINTS = 2000  # the most parameter values of one trace3d


def mesh_memory(ns: int, nz: int) -> float:
    """The estimated peak memory (bytes) of one ns x nz mesh's system and Newton solve:
    about 60 kB per element (the element function's outputs, the assembly's index
    arrays, the KKT matrix) and the banded LDL^T, 8 N (16 nz + 3) bytes for N about
    11 ns nz unknowns (measured 133 MB at 256 x 8, 459 MB at 1024 x 8, 735 MB at
    256 x 32)."""
    ns, nz = float(ns), float(nz)
    N = 11 * ns * nz + 8 * ns
    return 60e3 * ns * nz + 8 * N * (16 * nz + 3)


def _check_mesh(ns, nz, levels: bool):
    """ns, nz: integers at least 16 and 2 (even, for the halved meshes of the error
    bar) or 4 and 1, whose estimated memory (:func:`mesh_memory`) is at most
    MAX_MESH_GB."""
    for name, v, low in (("ns", ns, 16 if levels else 4), ("nz", nz, 2 if levels else 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise InputError(f"{name} must be an integer >= {low}, not {v!r}")
        if levels and v % 2:
            raise InputError(f"{name} must be even (the error bar halves it), not {v}")
    gb = mesh_memory(ns, nz) / 1e9
    if gb > MAX_MESH_GB:
        raise InputError(f"the {ns} x {nz} mesh would need about {gb:.3g} GB of memory; the "
                         f"limit is {MAX_MESH_GB:g} GB (about 60 kB per element plus the "
                         f"banded factorisation: e.g. 256 x 8 needs 0.14 GB, 4096 x 8 about "
                         f"{mesh_memory(4096, 8) / 1e9:.1f} GB)")


def _check_options(faces, pressure):
    from .system import PRESSURES

    if faces not in ("intrinsic", "undeformed"):
        raise InputError(f"faces must be 'intrinsic' or 'undeformed', not {faces!r}")
    if pressure not in PRESSURES:
        raise InputError(f"pressure must be one of {', '.join(PRESSURES)}, not {pressure!r}")


def _scene_and_params(scene, params, kw: dict):
    from collections.abc import Mapping

    from ..problem.scene import Scene
    from ..problem.scenes import get_scene

    if params is not None and not isinstance(params, Mapping):
        raise InputError(f"params must be a mapping of parameter names to values, not "
                         f"{type(params).__name__}")
    if not isinstance(scene, (str, Scene)):
        raise InputError(f"scene must be a scene name or a Scene, not {type(scene).__name__}")
    sc = get_scene(scene) if isinstance(scene, str) else scene
    p = sc.resolve({**(params or {}), **kw})
    if not sc.closed:
        raise InputError("solve3d covers closed shells (poles at both ends)")
    sc.check_intrinsic(p)
    sc.check_constriction(p, model="3D")
    return sc, p


def _system(sc, p, ns, nz, faces, pressure):
    from ..discrete.mesh import MeshSpec, make_mesh
    from .system import SolidSystem

    nodes = make_mesh(sc, p, ns, MeshSpec(pole_grading=1))
    key = (id(sc), sc.name, tuple(np.round(nodes, 15)), nz, faces, pressure)
    cache = _SYSTEMS
    if key not in cache:
        if len(cache) > 8:
            cache.clear()
        cache[key] = SolidSystem(sc, nodes, nz, faces=faces, pressure=pressure)
    sy = cache[key]
    sy.set_params(p)
    return sy


_SYSTEMS: dict = {}


def _shell_guess(sc, p):
    """A shell equilibrium at p to start from: large-bending, else classical."""
    from ..solvers.cascade import solve

    last = None
    for model in ("large-bending", "classical"):
        try:
            sol = solve(sc, model, n=200, params=p, error_estimate=False, contact=False)
        except Exception as exc:  # (the other model may still work)
            last = exc
            continue
        if sol.converged:
            return sol
    raise SolverError(f"no shell equilibrium to start the 3D solve from ({last})")


def _start(sy, guess):
    from ..results import Solution
    from .solve import shell_start

    if isinstance(guess, Solid3D):
        return guess._positions_on(sy)
    if isinstance(guess, Solution):
        return shell_start(sy, np.asarray(guess.s), guess.rt, guess.zt, guess.psit)
    raise InputError(f"guess must be a casshell.Solution or a Solid3D, not "
                     f"{type(guess).__name__}")


@dataclass
class Solid3D:
    """A 3D equilibrium (:func:`solve3d`): ``d`` and ``energy`` are the finest mesh's
    values, ``error`` their error bars (estimates: the changes when the mesh is halved
    along and across the shell, added; ``error_parts`` each); ``n_negative`` the number
    of negative eigenvalues of the reduced Hessian on the finest mesh (the discrete
    inertia; ``stable``), ``levels`` every mesh's values (a halved mesh's
    ``n_negative`` is None where not computed: only where the finest mesh is not
    stable); ``midline`` the
    image (s, R, Z) of the undeformed midsurface, ``section`` the deformed node grid
    (R, Z), ``smallest_stretch`` the smallest principal stretch at a Gauss point."""

    scene: object
    params: dict
    ns: int
    nz: int
    faces: str
    pressure: str
    d: float
    energy: float
    error: dict
    error_parts: dict
    n_negative: int
    smallest_stretch: float
    levels: list
    midline: dict
    section: dict
    seconds: float
    versions: dict = field(default_factory=dict)

    @property
    def stable(self) -> bool | None:
        """Whether the discrete system is a strict local minimum (no negative
        eigenvalue of the reduced Hessian); None where the inertia is undetermined.
        Mixed elements have spurious mesh-scale negative modes at large compression
        (docs/model.md, section 7f): a False needs checking on other meshes."""
        return None if self.n_negative < 0 else self.n_negative == 0

    def _positions_on(self, sy) -> np.ndarray:
        """This solution's section interpolated onto another system's nodes."""
        from scipy.interpolate import RegularGridInterpolator

        s = np.asarray(self.section["s"])
        xi = np.asarray(self.section["xi"])
        x = np.empty(2 * sy.n_nodes)
        pts = np.stack(np.meshgrid(sy.s, sy.xi, indexing="ij"), -1).reshape(-1, 2)
        method = "cubic" if len(xi) >= 4 else "linear"  # (cubic needs 4 points across)
        for comp, key in ((0, "R"), (1, "Z")):
            f = RegularGridInterpolator((s, xi), np.asarray(self.section[key]), method=method)
            x[comp::2] = f(pts).reshape(sy.nI, sy.nJ).T.ravel()
        x[0::2].reshape(sy.nJ, sy.nI)[:, [0, -1]] = 0.0
        return x

    def to_dict(self) -> dict:
        return {"scene": self.scene.name, "params": dict(self.params), "ns": self.ns,
                "nz": self.nz, "faces": self.faces, "pressure": self.pressure,
                "d": self.d, "energy": self.energy, "error": dict(self.error),
                "error_parts": self.error_parts, "stable": self.stable,
                "n_negative": self.n_negative, "smallest_stretch": self.smallest_stretch,
                "levels": self.levels,
                "midline": {k: np.asarray(v).tolist() for k, v in self.midline.items()},
                "seconds": self.seconds, "versions": dict(self.versions)}

    def save(self, path) -> "Path":
        """Write the result with its section as strict JSON (format ``casshell.solid3d``,
        version SOLID3D_VERSION), atomically: a temporary file renamed into place, so
        a failed write leaves no truncated file."""
        from ..results import write_json

        data = {"format": "casshell.solid3d", "version": SOLID3D_VERSION, **self.to_dict()}
        data["section"] = {k: np.asarray(v).tolist() for k, v in self.section.items()}
        return write_json(path, data)

    @classmethod
    def load(cls, path, scene=None) -> "Solid3D":
        """Read a result written by :meth:`save` (``scene``: the Scene object of a custom
        scene).  Raises InputError for a file that is not one."""
        from ..results import _int, _num, _params, _scene_of, loading, read_json

        data = read_json(path, "solid3d")
        with loading(path, "solid3d result"):
            if data["version"] > SOLID3D_VERSION:
                raise InputError(f"unsupported solid3d file version {data['version']} (this "
                                 f"casshell reads versions up to {SOLID3D_VERSION})")
            sc = _scene_of(data["scene"], scene)
            arrays = {k: {q: np.asarray(v, dtype=float) for q, v in data[k].items()}
                      for k in ("midline", "section")}

            def pair(e):
                return {q: _num(e[q]) for q in ("d", "energy")}
            return cls(scene=sc, params=_params(data["params"], sc),
                       ns=_int(data["ns"], "ns", 1), nz=_int(data["nz"], "nz", 1),
                       faces=str(data["faces"]), pressure=str(data["pressure"]),
                       d=_num(data["d"]), energy=_num(data["energy"]),
                       error=pair(data["error"]),
                       error_parts={k: pair(v) for k, v in data["error_parts"].items()},
                       n_negative=_int(data["n_negative"], "n_negative", -1),
                       smallest_stretch=_num(data["smallest_stretch"]),
                       levels=[dict(lev) for lev in data["levels"]], **arrays,
                       seconds=_num(data["seconds"]), versions=dict(data.get("versions", {})))


SOLID3D_VERSION = 1  # of the files Solid3D.save writes


def solve3d(scene="volvox", params: dict | None = None, *, ns: int = DEFAULT_NS,
            nz: int = DEFAULT_NZ, faces: str = "intrinsic", pressure: str = "P1disc",
            guess=None, error_estimate: bool = True, **kw) -> Solid3D:
    """The axisymmetric 3D incompressible neo-Hookean equilibrium of ``scene`` at
    ``params`` (or keywords), on ``ns`` x ``nz`` Q2 elements (along x across), with the
    error bars of meshes halved in each direction (``error_estimate``).  ``faces``:
    ``"intrinsic"`` (zeta0 = +-h0/2, the paper's) or ``"undeformed"`` (zeta = +-t/2);
    ``pressure``: ``"P1disc"`` (Q2/P1, default) or ``"Q1"`` (Taylor-Hood).  ``guess``:
    a :class:`casshell.Solution` or :class:`Solid3D` to start from (default: the shell
    equilibrium at the same parameters).  The mesh halved across starts from
    ``guess``, the finest from its solution, the one halved along from the finest's
    (each from ``guess`` if that fails).  Raises SolverError if Newton does not
    converge on a mesh."""
    from ..results import versions
    from .solve import equilibrium

    t0 = time.perf_counter()
    _check_mesh(ns, nz, error_estimate)
    _check_options(faces, pressure)
    sc, p = _scene_and_params(scene, params, kw)
    if guess is None:
        guess = _shell_guess(sc, p)
    meshes = [(ns, nz)] + ([(ns // 2, nz), (ns, nz // 2)] if error_estimate else [])
    # solved coarse across first (from the guess), then the finest mesh from it, then
    # the mesh halved along from the finest; the inertia on the finest mesh, and on the
    # others only where the finest is not stable (a verdict to check on other meshes)
    order = [2, 0, 1] if error_estimate else [0]
    states, seconds, prev = [None] * len(meshes), [0.0] * len(meshes), None
    for i in order:
        t1 = time.perf_counter()
        sy = _system(sc, p, *meshes[i], faces, pressure)
        st = None
        if prev is not None:
            try:
                st = equilibrium(sy, *prev.transfer(sy), inertia=False)
            except SolverError:
                st = None
        if st is None:
            st = equilibrium(sy, _start(sy, guess), inertia=False)
        states[i], seconds[i], prev = st, time.perf_counter() - t1, st
    fine = states[0]
    t1 = time.perf_counter()
    fine.n_negative = fine.system.inertia(fine.K)
    seconds[0] += time.perf_counter() - t1
    for i in order[1:] if fine.n_negative != 0 else []:
        t1 = time.perf_counter()
        states[i].n_negative = states[i].system.inertia(states[i].K)
        seconds[i] += time.perf_counter() - t1
    levels = [{"ns": a, "nz": b, "d": st.d, "energy": st.energy,
               "n_negative": st.n_negative,
               "smallest_stretch": st.stretch, "iterations": st.iterations,
               "residual": st.residual, "seconds": sec}
              for (a, b), st, sec in zip(meshes, states, seconds)]
    fine = states[0]
    parts, err = {}, {"d": math.nan, "energy": math.nan}
    if error_estimate:
        for name, lev in (("along", levels[1]), ("across", levels[2])):
            parts[name] = {"d": abs(lev["d"] - fine.d), "energy": abs(lev["energy"] - fine.energy)}
        err = {q: parts["along"][q] + parts["across"][q] for q in ("d", "energy")}
    s, R, Z = fine.midline()
    Rg, Zg = fine.grid()
    return Solid3D(scene=sc, params=p, ns=ns, nz=nz, faces=faces, pressure=pressure,
                   d=fine.d, energy=fine.energy, error=err, error_parts=parts,
                   n_negative=fine.n_negative, smallest_stretch=fine.stretch, levels=levels,
                   midline={"s": s, "R": R, "Z": Z},
                   section={"s": fine.system.s, "xi": fine.system.xi, "R": Rg, "Z": Zg},
                   seconds=time.perf_counter() - t0, versions=versions())


def compare_shells(result: Solid3D, n: int = 400, models=("classical", "large-bending")) -> dict:
    """The shell theories against a 3D result at its parameters: per model d and E with
    their error bars, their differences from the 3D values (with the error bars added),
    and the largest distance between the midlines (the shell's midline against the
    image of zeta = 0)."""
    from scipy.interpolate import CubicSpline

    from ..solvers.cascade import solve

    out = {"d3": result.d, "d3_error": result.error["d"], "energy3": result.energy,
           "energy3_error": result.error["energy"]}
    s3, R3, Z3 = (np.asarray(result.midline[k]) for k in ("s", "R", "Z"))
    for model in models:
        sol = solve(result.scene, model, n=n, params=result.params, contact=False)
        rt = CubicSpline(np.asarray(sol.s), sol.rt)(s3)
        zt = CubicSpline(np.asarray(sol.s), sol.zt)(s3)
        out[model] = {"d": sol.d, "d_error": sol.error.d, "energy": sol.energy,
                      "energy_error": sol.error.energy,
                      "d_minus_3d": sol.d - result.d,
                      "d_bar": sol.error.d + result.error["d"],
                      "energy_minus_3d": sol.energy - result.energy,
                      "energy_bar": sol.error.energy + result.error["energy"],
                      "midline_distance": float(np.max(np.hypot(rt - R3, zt - Z3))),
                      "converged": bool(sol.converged)}
    return out


def error_row(result: Solid3D, n: int = 400, models=("classical", "large-bending")) -> dict:
    """One row of the comparison of docs/model.md 7f (the reproduce report, the
    benchmark): the 3D d and E with their error bars, the discrete inertia, max |eta|,
    and per model the d and E errors (E relative) with their bars
    (:func:`compare_shells`)."""
    c = compare_shells(result, n=n, models=models)
    sc = result.scene
    eta = sc.eta(np.linspace(0, sc.length, 2001), result.params)
    row = {"t": result.params["t"], "max_abs_eta": float(np.max(np.abs(eta))), "d3": result.d,
           "d3_error": result.error["d"], "energy3": result.energy,
           "energy3_error": result.error["energy"], "stable": result.stable,
           "n_negative": result.n_negative, "smallest_stretch": result.smallest_stretch,
           "seconds": result.seconds}
    for m in models:
        q = c[m]
        row[m] = {"d": q["d"], "d_error": q["d_minus_3d"], "d_bar": q["d_bar"],
                  "energy": q["energy"], "energy_error_rel": q["energy_minus_3d"] / result.energy,
                  "energy_bar_rel": q["energy_bar"] / result.energy,
                  "midline_distance": q["midline_distance"]}
    return row


def shell_curves(scene, params: dict, stop: float, n: int = 400,
                 models=("classical", "large-bending"), **trace_options) -> dict:
    """The shell theories' contact-free (k, d) curves from k = 0 to ``stop`` on one mesh,
    with their folds (the jumps), per model: to set beside :func:`trace3d`."""
    from ..continuation.trace import trace

    out = {}
    for m in models:
        br = trace(scene, m, "k", 0.0, stop, n=n, params=params, levels=1, contact=False,
                   **trace_options)
        out[m] = {"k": [p.value_mesh if math.isfinite(p.value_mesh) else p.value for p in br.points],
                  "d": [p.d_mesh for p in br.points], "folds": [f.value for f in br.folds]}
    return out


@dataclass
class Trace3D:
    """3D equilibria along a parameter on one mesh (:func:`trace3d`): ``points`` (value,
    d, energy, n_negative, smallest stretch at a Gauss point, smallest stretch along a
    face with where it is), ``onset`` the parameter value where the reduced Hessian
    first has a negative eigenvalue (bisected to ``tol``; None if it stays stable) with
    the eigenvector's peak there, ``crease`` where the smallest face stretch reaches
    the creasing threshold :data:`CREASE_STRETCH`, ``stopped`` why it ended."""

    scene: object
    params: dict
    param: str
    ns: int
    nz: int
    faces: str
    pressure: str
    points: list
    onset: dict | None
    crease: dict | None
    stopped: str
    seconds: float

    def to_dict(self) -> dict:
        return {"scene": self.scene.name, "params": dict(self.params), "param": self.param,
                "ns": self.ns, "nz": self.nz, "faces": self.faces, "pressure": self.pressure,
                "points": self.points, "onset": self.onset, "crease": self.crease,
                "stopped": self.stopped,
                "seconds": self.seconds}


def _mode_peak(st) -> dict:
    """Where the most negative eigenvector of the reduced Hessian at ``st`` peaks."""
    from .solve import lowest_modes

    lam, V = lowest_modes(st, k=1, sigma=-1e6)
    sy = st.system
    amp = np.hypot(V[0::2, 0], V[1::2, 0]).reshape(sy.nJ, sy.nI).T
    i, j = np.unravel_index(int(np.argmax(amp)), amp.shape)
    return {"eigenvalue": float(lam[0]), "s": float(sy.s[i]), "xi": float(sy.xi[j])}


def trace3d(scene="volvox", params: dict | None = None, param: str = "k", start: float = 0.0,
            stop: float = 1.0, step: float = 0.25, *, ns: int = DEFAULT_NS, nz: int = DEFAULT_NZ,
            faces: str = "intrinsic", pressure: str = "P1disc", tol: float = 1e-3,
            stop_at_onset: bool = False, progress: bool | None = False, **kw) -> Trace3D:
    """3D equilibria at ``param`` = start, start + step, ... up to stop on one mesh,
    each from the previous ones (secant predictor), with the inertia at each point; the
    first change from stable to unstable is located by bisection to ``tol``.  Ends at
    ``stop``, at the onset if ``stop_at_onset``, or where Newton fails (``stopped``)."""
    from .solve import equilibrium

    t0 = time.perf_counter()
    _check_mesh(ns, nz, False)
    _check_options(faces, pressure)
    for name, v in (("start", start), ("stop", stop), ("step", step), ("tol", tol)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not math.isfinite(v):
            raise InputError(f"{name} must be a finite number, not {v!r}")
    if not (step > 0 and tol > 0) or not (stop > start):
        raise InputError("trace3d needs stop > start, a positive step and a positive tol")
    if (stop - start) / step > MAX_TRACE_POINTS:
        raise InputError(f"(stop - start) / step = {(stop - start) / step:.3g}: trace3d takes at "
                         f"most {MAX_TRACE_POINTS} steps (each a 3D solve of the mesh's size)")
    given = [*(params or {})] + [*kw]
    sc, p = _scene_and_params(scene, params, {**kw, param: start})
    if param not in sc.names:
        raise InputError(f"{param!r} is not a parameter of the scene {sc.name!r}")
    path = sc.path(p, param, sc.derived([*given, param]))
    sy = _system(sc, p, ns, nz, faces, pressure)
    guess = _shell_guess(sc, p)
    st = equilibrium(sy, _start(sy, guess))
    n = int(math.floor((stop - start) / step + 1e-9))
    values = [start + step * i for i in range(n + 1)]
    if stop - values[-1] > 1e-9 * max(1.0, abs(stop)):
        values.append(stop)
    points, prev, onset, stopped, last = [], None, None, "stop value", None
    from ..app.progress import Progress

    with Progress(f"3D {sc.name} {param}", start, values[-1], progress or None) as bar:
        for i, v in enumerate(values):
            if i > 0:
                pv = path.values(v)
                try:
                    sc.check(pv) if sc.check is not None else None
                    sc.check_intrinsic(pv)
                    sc.check_constriction(pv, model="3D")
                except InputError as exc:
                    stopped = f"{param} = {v:.6g} is outside the scene's range: {exc}"
                    break
                sy.set_params(pv)
                w0 = st.w if prev is None else st.w + (st.w - prev.w) * (
                    (v - values[i - 1]) / (values[i - 1] - values[i - 2]))
                try:
                    new = equilibrium(sy, sy.positions(w0, st.xfix), w0[sy.n_free:])
                except SolverError:
                    stopped = f"Newton did not converge at {param} = {v:.6g}"
                    break
                prev, st = st, new
            face = _face_minimum(st)
            points.append({"value": float(v), "d": st.d, "energy": st.energy,
                           "n_negative": st.n_negative, "smallest_stretch": st.stretch,
                           **face})
            bar.update(v, f"{len(points)} points" + ("" if onset is None else ", unstable"))
            if onset is None and st.n_negative > 0 and last is not None and last[1].n_negative == 0:
                onset = _bisect(sy, path, last, (v, st), tol)
                sy.set_params(path.values(v))
                if stop_at_onset:
                    stopped = "onset"
                    break
            last = (v, st)
    return Trace3D(scene=sc, params=p, param=param, ns=ns, nz=nz, faces=faces,
                   pressure=pressure, points=points, onset=onset, crease=_crease(points),
                   stopped=stopped, seconds=time.perf_counter() - t0)


CREASE_STRETCH = 0.646  # the neo-Hookean creasing threshold in plane strain: the surface's
#                         compressive stretch at which a crease of any size lowers the
#                         energy (Hohlfeld & Mahadevan, Phys. Rev. Lett. 106, 105702, 2011)
BIOT_STRETCH = 0.544  # Biot's linear surface instability in plane strain (for comparison)


def _face_minimum(st) -> dict:
    """The smallest stretch along either face (:func:`casshell.solid.solve.face_stretches`),
    where it is, and the hoop stretch there (near 1: plane strain)."""
    from .solve import face_stretches

    fs = face_stretches(st)
    best = None
    for name in ("inner", "outer"):
        a = fs[name]["along"]
        i = int(np.nanargmin(a))
        if best is None or a[i] < best["face_stretch"]:
            best = {"face_stretch": float(a[i]), "face": name, "face_s": float(fs["s"][i]),
                    "face_hoop": float(fs[name]["hoop"][i])}
    return best


def _crease(points: list) -> dict | None:
    """Where the smallest face stretch first falls below :data:`CREASE_STRETCH`
    (interpolated linearly in the parameter between the points either side;
    ``at_start`` if it is below at the first point)."""
    if points and points[0]["face_stretch"] < CREASE_STRETCH:
        p = points[0]
        return {"value": p["value"], "d": p["d"], "face": p["face"], "face_s": p["face_s"],
                "threshold": CREASE_STRETCH, "at_start": True}
    for a, b in zip(points, points[1:]):
        if a["face_stretch"] >= CREASE_STRETCH > b["face_stretch"]:
            u = (a["face_stretch"] - CREASE_STRETCH) / (a["face_stretch"] - b["face_stretch"])
            return {"value": a["value"] + u * (b["value"] - a["value"]),
                    "d": a["d"] + u * (b["d"] - a["d"]), "face": b["face"], "face_s": b["face_s"],
                    "threshold": CREASE_STRETCH}
    return None


def _bisect(sy, path, lo, hi, tol) -> dict:
    """Bisection on the parameter between a stable (lo) and an unstable (hi) state;
    ``located`` is False where a solve failed or an inertia was undetermined before the
    bracket reached ``tol``."""
    from .solve import equilibrium

    (a, sa), (b, sb) = lo, hi
    located = True
    while b - a > tol:
        m = 0.5 * (a + b)
        if not a < m < b:
            break
        sy.set_params(path.values(m))
        wm = sa.w + (sb.w - sa.w) * (m - a) / (b - a)
        try:
            st = equilibrium(sy, sy.positions(wm, sa.xfix), wm[sy.n_free:])
        except SolverError:
            located = False
            break
        if st.n_negative < 0:
            located = False
            break
        if st.n_negative > 0:
            b, sb = m, st
        else:
            a, sa = m, st
    sy.set_params(path.values(b))
    try:
        peak = _mode_peak(sb)
    except Exception as exc:  # (ARPACK may not converge at a tiny eigenvalue)
        peak = {"eigenvalue": None, "s": None, "xi": None, "why": str(exc)[:200]}
    return {"value": float(0.5 * (a + b)), "bracket": [float(a), float(b)],
            "d": 0.5 * (sa.d + sb.d), "smallest_stretch": sb.stretch, "located": located,
            "mode": peak}
