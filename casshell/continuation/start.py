"""Where a trace starts: the undeformed shape, or a given equilibrium (a saved or
in-memory solution or branch point), and the empty branch it fills."""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from ..discrete.layout import Layout
from ..errors import CasshellWarning, InputError
from ..results import Solution, read_json, versions
from .branch import Branch
from ..solvers.extrapolation import SAME_BRANCH_TOL
from .core import Continuer
from .levels import LevelSystem
from .system import ShellSystem

__all__ = ["_given_of", "_new_branch", "_origin", "_start_state"]


def _given_of(sc, p: Mapping[str, float], param: str) -> dict:
    """The parameters of a resolved set ``p`` to give a trace in ``param``: all but
    ``param`` and the derived defaults that have their derived values (those follow
    the traced parameter)."""
    derivable = set(sc.derived(()))
    base = {k: v for k, v in p.items() if k != param and k not in derivable}
    again = sc.resolve({**base, param: p[param]})
    return {**base, **{k: p[k] for k in derivable if k != param and again[k] != p[k]}}


@dataclass
class _Origin:
    """The equilibrium a trace starts from: its problem, mesh and unknowns."""

    scene: object
    model: object
    params: dict
    n: int
    nodes: np.ndarray
    x: np.ndarray
    lam: np.ndarray | None


def _origin(obj, index: int, scene, model) -> _Origin:
    """A starting equilibrium from a Solution, a Branch (point ``index``) or a file."""
    if isinstance(obj, (str, Path)):
        data = read_json(obj, ("branch", "solution"))
        scene_obj = scene if scene is not None and not isinstance(scene, str) else None
        obj = (Branch.from_data(data, scene_obj, model, str(obj)) if data["format"] == "casshell.branch"
               else Solution.from_dict(data, scene_obj, model, str(obj)))
    if isinstance(obj, Solution):
        x = Layout(obj.n).join(obj.rt, obj.psit, obj.fs)
        return _Origin(obj.scene, obj.model, dict(obj.params), obj.n, np.asarray(obj.s), x, None)
    if isinstance(obj, Branch):
        if not obj.states:
            raise InputError("the branch has no states to start from: trace it with shapes=True "
                             "or save it with states=True")
        try:
            pt, (x, lam) = obj.points[index], obj.states[index]
        except IndexError:
            raise InputError(f"index {index} is outside the branch's {len(obj.points)} points") from None
        params = {**obj.params, obj.param: float(pt.value_mesh if math.isfinite(pt.value_mesh)
                                                 else pt.value)}
        return _Origin(obj.scene, obj.model, params, obj.n, np.asarray(obj.nodes), x, lam)
    raise InputError(f"start_from takes a Solution, a Branch or a file, not {type(obj).__name__}")


def _new_branch(sc, md, param, p0, n, options, system) -> Branch:
    return Branch(scene=sc, model=md, param=param, params=dict(p0), n=n,
                  method=options.method, nodes=system.nodes, versions=versions(),
                  options=options, derived=system.path.derived)


def _start_state(system: ShellSystem, cont: Continuer, origin: _Origin | None, start: float):
    """The first state of a trace: from the undeformed shape, or from the origin
    (interpolated to the trace's mesh if it has another, polished by Newton)."""
    if origin is None:
        return system.start(cont, start)
    lay = system.disc.layout
    same = len(origin.nodes) == len(system.nodes) and np.array_equal(origin.nodes, system.nodes)
    if same:
        x, lam = origin.x, origin.lam
    else:
        src = Layout(len(origin.nodes) - 1)
        x = src.resample(origin.x, origin.nodes, lay, system.nodes)
        lam = (None if origin.lam is None
               else src.resample_multipliers(origin.lam, origin.nodes, system.nodes))
    w0 = np.append(system.kkt.z_from(x, np.zeros(lay.m) if lam is None else lam), start)
    st = cont.solve_at(w0)
    if st is not None:
        st = cont.fixed(st, start)  # with dF/dmu, for the tangent
    if st is None:
        st = system.start(cont, start, x0=x)
    if same or _angle_gap(system, st, x) <= SAME_BRANCH_TOL:
        return st
    # the origin's equilibrium has no counterpart at the same value on this mesh (beside
    # a fold, the meshes' folds differ by O(h^2)): the one at the origin's d, if near
    d0 = system.disc.d(system.nodes, x)
    near = LevelSystem(system).at_d(w0, start, d0)
    if near is not None:
        near = cont.fixed(near, float(near.w[-1]))
    if near is None or _angle_gap(system, near, x) > SAME_BRANCH_TOL:
        raise InputError(
            f"the starting equilibrium (n = {len(origin.nodes) - 1}) has no counterpart on "
            f"the n = {len(system.nodes) - 1} mesh near it (Newton from it reached another "
            f"equilibrium, whose tangent angles differ by {_angle_gap(system, st, x):.2g} "
            f"rad): start on the origin's mesh, or from a point away from a fold")
    warnings.warn(f"the starting equilibrium has no counterpart at {system.param} = "
                  f"{start:.8g} on the n = {len(system.nodes) - 1} mesh (beside a fold the "
                  f"meshes' folds differ): the trace starts from the equilibrium of the same "
                  f"d = {d0:.6g}, at {system.param} = {float(near.w[-1]):.8g}",
                  CasshellWarning, stacklevel=4)
    return near


def _angle_gap(system: ShellSystem, st, x: np.ndarray) -> float:
    """The largest tangent-angle difference between a state and unknowns x on the same
    mesh (above SAME_BRANCH_TOL: two equilibria, as for nested solves)."""
    lay = system.disc.layout
    return float(np.max(np.abs(lay.split(system.x_of(st)).psit - lay.split(x).psit)))
