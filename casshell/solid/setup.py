"""What a 3D solve and a 3D trace share: the mesh's default size and bounds, the checks
of the options and of the scene, the systems (built once per mesh and kept), and the
start from a shell equilibrium or an earlier 3D state."""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..continuation.equilibrium import as_solution
from ..discrete.mesh import MeshSpec, make_mesh
from ..errors import InputError, SolverError
from ..problem.scene import Scene
from ..problem.scenes import get_scene
from ..solvers.cascade import solve
from .solve import shell_start
from .system import PRESSURES, SolidSystem

__all__ = ["DEFAULT_NS", "DEFAULT_NZ", "MAX_MESH_GB", "MAX_TRACE_POINTS", "mesh_memory"]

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
    if faces not in ("intrinsic", "undeformed"):
        raise InputError(f"faces must be 'intrinsic' or 'undeformed', not {faces!r}")
    if pressure not in PRESSURES:
        raise InputError(f"pressure must be one of {', '.join(PRESSURES)}, not {pressure!r}")


def _scene_and_params(scene, params, kw: dict):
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


def _shell_guess(sc, p, models=("large-bending", "classical")):
    """A shell equilibrium at p to start from: of the first of ``models`` that has one."""
    last = None
    for model in models:
        try:
            sol = solve(sc, model, n=200, params=p, error_estimate=False, contact=False)
        except Exception as exc:  # (the other model may still work)
            last = exc
            continue
        if sol.converged:
            return sol
    raise SolverError(f"no shell equilibrium to start the 3D solve from ({last})")


def _start(sy, guess):
    if hasattr(guess, "_positions_on"):  # a Solid3D
        return guess._positions_on(sy)
    try:  # (any equilibrium the package returns)
        sol = as_solution(guess)
    except InputError as exc:
        raise InputError(f"guess: {exc}") from None
    return shell_start(sy, np.asarray(sol.s), sol.rt, sol.zt, sol.psit)
