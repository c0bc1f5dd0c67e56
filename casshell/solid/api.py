"""The 3D check of the shell theories: :func:`solve3d` (one parameter point, with error
bars from meshes halved along and across the shell), :func:`trace3d` (a parameter
path on one mesh, with the onset of instability located) and :func:`compare_shells`
(the shell theories' d and E against the 3D ones).  docs/model.md, section 7f."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..continuation.equilibrium import as_solution
from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL
from ..progress import Progress
from ..results import ErrorEstimate, ResultBase, _num, load
from ..results.fields import arrays, estimates, integer
from .arguments import guess_models, solve3d_input
from .compare import ShellComparison, ShellRow
from .setup import (DEFAULT_NS, DEFAULT_NZ, MAX_MESH_GB, MAX_TRACE_POINTS, _check_mesh,
                    _check_options, _shell_guess, _start, _system,
                    mesh_memory)

__all__ = ["solve3d", "Solid3D", "trace3d", "Trace3D", "compare_shells", "error_row",
           "shell_curves", "DEFAULT_NS", "DEFAULT_NZ", "mesh_memory", "MAX_MESH_GB",
           "MAX_TRACE_POINTS", "SOLID3D_VERSION", "CREASE_STRETCH", "BIOT_STRETCH"]

SOLID3D_VERSION = 2  # of the files Solid3D.save writes (1: before the result base)

@dataclass(kw_only=True, eq=False)
class Solid3D(ResultBase):
    """A 3D equilibrium (:func:`solve3d`): ``d`` and ``energy`` are the finest mesh's
    values, ``error`` their error bars (an :class:`~casshell.results.ErrorEstimate` of
    method ``"halving"``: the changes when the mesh is halved along and across the
    shell, added; ``error_parts`` each; ``"none"`` without the estimate);
    ``n_negative`` the number of negative eigenvalues of the reduced Hessian on the
    finest mesh (the discrete inertia; ``stable``), ``levels`` every mesh's values (a
    halved mesh's ``n_negative`` is None where not computed: only where the finest
    mesh is not stable); ``midline`` the image (s, R, Z) of the undeformed midsurface,
    ``section`` the deformed node grid (R, Z), ``smallest_stretch`` the smallest
    principal stretch at a Gauss point.  Its provenance: ``n`` is ``ns`` and ``model``
    None (the body is incompressible neo-Hookean, no shell model); ``options``: the
    call's (error_estimate)."""

    kind = "solid3d"
    version = SOLID3D_VERSION
    codecs = {"ns": integer(1), "nz": integer(1), "n_negative": integer(-1),
              "error_parts": estimates(), "midline": arrays(), "section": arrays()}
    derived = ("stable",)
    model = None  # (the provenance's model: none)

    scene: object
    params: dict
    ns: int
    nz: int
    faces: str
    pressure: str
    d: float
    energy: float
    error: ErrorEstimate
    error_parts: dict
    n_negative: int
    smallest_stretch: float
    levels: list
    midline: dict
    section: dict
    seconds: float
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.ns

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

    @classmethod
    def upgrade(cls, data: dict, version: int) -> dict:
        """A version 1 file (before the result base): no model, n or options, its error
        bars plain pairs of d and energy."""
        def bars(e):
            e = {q: _num(e[q]) for q in ("d", "energy")}
            return {"method": "halving" if math.isfinite(e["d"]) else "none", **e}
        return {**data, "model": None, "n": data["ns"], "error": bars(data["error"]),
                "error_parts": {k: bars(v) for k, v in data["error_parts"].items()}}


def solve3d(scene="volvox", model=DEFAULT_MODEL, *, n: int | None = None,
            params: dict | None = None, options=None, nz: int = DEFAULT_NZ,
            faces: str = "intrinsic", pressure: str = "P1disc", guess=None,
            error_estimate: bool = True, progress: bool | None = None, **kw) -> Solid3D:
    """The axisymmetric 3D incompressible neo-Hookean equilibrium of ``scene`` at
    ``params``, on ``n`` x ``nz`` Q2 elements (along x across; n default DEFAULT_NS), with
    the error bars of meshes halved in each direction (``error_estimate``).  ``model``:
    the shell model (default ``"large-bending"``, as every analysis) whose equilibrium
    at the same parameters is the default start (the other built-in model's where it
    has none); the 3D body is the same whatever it is.  ``options``: ``nz``, ``faces``,
    ``pressure``, ``error_estimate`` as one mapping.  (``ns=`` for ``n``, the parameters
    as the second argument or as keywords: deprecated.)  ``faces``:
    ``"intrinsic"`` (zeta0 = +-h0/2, the paper's) or ``"undeformed"`` (zeta = +-t/2);
    ``pressure``: ``"P1disc"`` (Q2/P1, default) or ``"Q1"`` (Taylor-Hood).  ``guess``:
    a :class:`Solid3D` or any shell equilibrium the package returns (a Solution, a
    branch point, an equilibrium of :func:`casshell.equilibria`, a saved file:
    :func:`casshell.continuation.equilibrium.as_solution`) to start from (default: the
    shell equilibrium at the same parameters).  The mesh halved across starts from
    ``guess``, the finest from its solution, the one halved along from the finest's
    (each from ``guess`` if that fails).  ``progress``: a bar over the meshes (None: in
    a terminal or notebook; False: none; a callable).  Raises SolverError if Newton
    does not converge on a mesh."""

    sc, p, md, ns, nz, faces, pressure, error_estimate = solve3d_input(
        scene, model, n, params, options, dict(nz=nz, faces=faces, pressure=pressure,
                                               error_estimate=error_estimate), kw)
    t0 = time.perf_counter()
    _check_mesh(ns, nz, error_estimate)
    _check_options(faces, pressure)
    if guess is None:
        guess = _shell_guess(sc, p, guess_models(md))
    meshes = [(ns, nz)] + ([(ns // 2, nz), (ns, nz // 2)] if error_estimate else [])
    # solved coarse across first (from the guess), then the finest mesh from it, then
    # the mesh halved along from the finest; the inertia on the finest mesh, and on the
    # others only where the finest is not stable (a verdict to check on other meshes)
    order = [2, 0, 1] if error_estimate else [0]
    states, seconds, prev = [None] * len(meshes), [0.0] * len(meshes), None
    with Progress(f"3D body ({sc.name}, {ns} x {nz})", 0, len(order), progress) as bar:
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
            bar.update(order.index(i) + 1, f"mesh {meshes[i][0]} x {meshes[i][1]}")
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
    parts, err = {}, ErrorEstimate()
    if error_estimate:
        for name, lev in (("along", levels[1]), ("across", levels[2])):
            parts[name] = ErrorEstimate(method="halving", d=abs(lev["d"] - fine.d),
                                        energy=abs(lev["energy"] - fine.energy))
        err = ErrorEstimate(method="halving", d=parts["along"].d + parts["across"].d,
                            energy=parts["along"].energy + parts["across"].energy)
    s, R, Z = fine.midline()
    Rg, Zg = fine.grid()
    return Solid3D(scene=sc, params=p, ns=ns, nz=nz, faces=faces, pressure=pressure,
                   d=fine.d, energy=fine.energy, error=err, error_parts=parts,
                   n_negative=fine.n_negative, smallest_stretch=fine.stretch, levels=levels,
                   midline={"s": s, "R": R, "Z": Z},
                   section={"s": fine.system.s, "xi": fine.system.xi, "R": Rg, "Z": Zg},
                   seconds=time.perf_counter() - t0, versions=versions(),
                   options={"error_estimate": bool(error_estimate)})


def compare_shells(result, n: int = 400, models=("classical", "large-bending"),
                   solid: dict | None = None) -> ShellComparison:
    """The shell theories against a 3D result at its parameters: a
    :class:`~casshell.solid.compare.ShellComparison`, per model d and E with their error
    bars, their differences from the 3D values (with the error bars added), and the
    largest distance between the midlines (the shell's midline against the image of
    zeta = 0).  ``result``: a :class:`Solid3D` (or its saved file), or any shell
    equilibrium the package returns (a Solution, a branch point, an equilibrium of
    :func:`casshell.equilibria`, a saved file: ``as_solution``), whose 3D counterpart
    is solved first by :func:`solve3d` at its parameters, started from it (``solid``:
    a mapping of solve3d's keywords, such as ``{"n": 64, "nz": 2}`` for its mesh); ``n``:
    the shells' mesh; ``models``: the shell models compared."""
    from scipy.interpolate import CubicSpline

    t0 = time.perf_counter()
    if isinstance(result, (str, Path)) and Path(result).is_file():
        result = load(result)  # (read once: as_solution takes what it holds)
    if not isinstance(result, Solid3D):
        sol = as_solution(result)
        result = solve3d(sol.scene, sol.model, params=sol.params, guess=sol, **(solid or {}))
    elif solid:
        raise InputError(f"compare_shells: {', '.join(sorted(solid))} apply to the 3D solve "
                         f"of a shell equilibrium, not to a given 3D result")
    s3, R3, Z3 = (np.asarray(result.midline[k]) for k in ("s", "R", "Z"))
    rows = {}
    for model in models:
        sol = solve(result.scene, model, n=n, params=result.params, contact=False)
        rt = CubicSpline(np.asarray(sol.s), sol.rt)(s3)
        zt = CubicSpline(np.asarray(sol.s), sol.zt)(s3)
        name = model if isinstance(model, str) else sol.model.name
        rows[name] = ShellRow(
            model=name, d=sol.d, energy=sol.energy, error=sol.error,
            d_minus_3d=sol.d - result.d, energy_minus_3d=sol.energy - result.energy,
            difference=ErrorEstimate(method="sum", d=sol.error.d + result.error.d,
                                     energy=sol.error.energy + result.error.energy),
            midline_distance=float(np.max(np.hypot(rt - R3, zt - Z3))),
            converged=bool(sol.converged))
    return ShellComparison(scene=result.scene, params=dict(result.params), n=n,
                           d3=result.d, energy3=result.energy, error3=result.error,
                           mesh3={"ns": result.ns, "nz": result.nz, "faces": result.faces,
                                  "pressure": result.pressure},
                           shells=rows, seconds=time.perf_counter() - t0,
                           options={"models": list(rows)}, versions=versions())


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
    out = {}
    for m in models:
        br = trace(scene, m, "k", 0.0, stop, n=n, params=params, levels=1, contact=False,
                   **trace_options)
        out[m] = {"k": [p.value_mesh if math.isfinite(p.value_mesh) else p.value for p in br.points],
                  "d": [p.d_mesh for p in br.points], "folds": [f.value for f in br.folds]}
    return out


from .trace import BIOT_STRETCH, CREASE_STRETCH, Trace3D, trace3d  # noqa: E402
from ..continuation.trace import trace
from ..results import versions
from ..solvers.cascade import solve
from .solve import equilibrium
