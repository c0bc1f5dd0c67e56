"""The public entry points that join the layers: :func:`casshell.solve` and
:func:`casshell.trace`.

The solvers' :func:`casshell.solvers.cascade.solve` finds equilibria without contact; a
solve *with* contact is a continuation (a trace with contact from the undeformed shape,
:mod:`casshell.continuation`), a layer above it.  The continuation's
:func:`casshell.continuation.trace.trace` follows branches; the non-axisymmetric modes
along one (``modes=``) are an analysis (:mod:`casshell.azimuthal`), a layer above that.
Each lower layer takes the higher one's part as a callable (``_with_contact``:
:func:`casshell.continuation.solvecontact.solve_with_contact`; ``_examine``:
:func:`examine_modes`), which the functions here supply, so that no module imports a
layer above its own; ``casshell.solve`` and ``casshell.trace`` are these functions,
with the lower functions' signatures and documentation.
"""
from __future__ import annotations

import functools
import inspect
import warnings

from .azimuthal.modes import stability_along
from .continuation import trace as _tracing
from .continuation.branch import Branch
from .continuation.options import TraceOptions
from .continuation.solvecontact import solve_with_contact
from .errors import CasshellError, CasshellWarning
from .solvers import cascade

__all__ = ["solve", "trace", "examine_modes"]


def _public(core, **parts):
    """``core`` with the higher layers' ``parts`` bound, under the name, documentation
    and signature of ``core`` less its private (underscore) parameters.  A partial, not
    a wrapper function: no frame between the caller and ``core``, so that the warnings
    of ``core`` point at the caller's line."""
    entry = functools.partial(core, **parts)
    functools.update_wrapper(entry, core)
    sig = inspect.signature(core)
    entry.__signature__ = sig.replace(parameters=[
        q for q in sig.parameters.values() if not q.name.startswith("_")])
    return entry


#: :func:`casshell.solvers.cascade.solve`, with the solve with contact
solve = _public(cascade.solve, _with_contact=solve_with_contact)


def examine_modes(br: Branch, options: TraceOptions) -> None:
    """``branch.azimuthal``: the non-axisymmetric modes at every point (option ``modes``),
    or why they were not examined."""
    if br.contact is not None or not br.scene.closed or not br.states:
        why = ("the branch was traced with contact" if br.contact is not None else
               "the shell is not closed" if not br.scene.closed else "the branch has no states")
        warnings.warn(f"modes not examined: {why}", CasshellWarning, stacklevel=3)
        br.azimuthal = {"examined": False, "why": why}
        return
    try:
        res = stability_along(br, options.modes, progress=options.progress)
    except CasshellError as exc:  # the branch itself is kept
        warnings.warn(f"modes not examined: {exc}", CasshellWarning, stacklevel=3)
        br.azimuthal = {"examined": False, "why": str(exc)}
        return
    br.azimuthal = {"examined": True, **res.to_dict()}
    br.seconds += res.seconds


#: :func:`casshell.continuation.trace.trace`, with the examination of the modes
trace = _public(_tracing.trace, _examine=examine_modes)
