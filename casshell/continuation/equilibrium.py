"""Any equilibrium casshell returns, as a :class:`~casshell.results.Solution`: so that the
analyses that start from an equilibrium (stability in m, the 3D check, a trace's start)
take every one the package returns.

:func:`as_solution` accepts a Solution; a :class:`~casshell.continuation.branch.Branch`
and the index of one of its points (with states; with contact too); the result of
:func:`casshell.equilibria` and the index of one of its equilibria, or one of those
equilibria itself (it knows the result it came from); and the path of a saved file of
any of these.  The Solution's arrays are those of the equilibrium's own mesh, its
headline values and error bars the equilibrium's.
"""
from __future__ import annotations

import math
from pathlib import Path

from ..discrete.mesh import make_mesh
from ..errors import InputError
from ..results import Solution, load
from .branch import Branch
from .contacttrace import contact_solution
from .deflation import Equilibria, FoundEquilibrium
from .solutions import state_solution

__all__ = ["as_solution"]

_TAKES = ("a casshell.Solution, a Branch (and index), the result of casshell.equilibria "
          "(and index) or one of its equilibria, or the path of a saved file of one")


def as_solution(obj, index: int = -1) -> Solution:
    """The equilibrium ``obj`` (point or equilibrium ``index`` of a Branch or of the
    result of :func:`casshell.equilibria`) as a Solution (module docstring); InputError
    for anything else, or where it has no shape (a branch or result saved without
    states)."""
    if isinstance(obj, Solution):
        return obj
    if isinstance(obj, (str, Path)):
        if not Path(obj).is_file():
            raise InputError(f"an equilibrium is {_TAKES}, not {str(obj)!r} (no such file)")
        return as_solution(load(obj), index)
    if isinstance(obj, FoundEquilibrium):
        home = getattr(obj, "_home", None)
        if home is None:
            raise InputError("this equilibrium does not know the result it came from: pass "
                             "the result of casshell.equilibria and its index")
        return as_solution(home[0], home[1])
    if isinstance(obj, Equilibria):
        try:
            e, state = obj.equilibria[index], obj.states[index]
        except (IndexError, TypeError):
            raise InputError(f"index {index!r} is not one of the {len(obj.equilibria)} "
                             f"equilibria, with states") from None
        sc, md, p = obj.scene, obj.model, dict(obj.params)
        nodes = make_mesh(sc, p, obj.n)
        return state_solution(sc, md, p, obj.n, nodes, state[0], e,
                           f"equilibrium {index % len(obj.equilibria) + 1} of "
                           f"{len(obj.equilibria)} found by deflation (start: {e.start})",
                           {"equilibria": dict(obj.options or {})})
    if isinstance(obj, Branch):
        if obj.contact is not None:
            return contact_solution(obj, index)
        if not obj.states:
            raise InputError("the branch has no states: trace it with shapes=True, or save "
                             "it with states=True")
        try:
            pt, (x, _) = obj.points[index], obj.states[index]
        except (IndexError, TypeError):
            raise InputError(f"index {index!r} is not one of the branch's "
                             f"{len(obj.points)} points") from None
        value = pt.value_mesh if math.isfinite(pt.value_mesh) else pt.value
        p = dict(obj.scene.path(obj.params, obj.param, obj.derived).values(value))
        return state_solution(obj.scene, obj.model, p, obj.n, obj.nodes, x, pt,
                           f"point {index % len(obj.points)} of a branch in {obj.param}",
                           {"trace": obj.param})
    raise InputError(f"an equilibrium is {_TAKES}, not {type(obj).__name__}")
