"""Results: typed, self-describing, saved as strict versioned JSON.

Every result derives from :class:`ResultBase` (:mod:`casshell.results.base`: its
provenance, ``save``/``load``, the registry of kinds behind :func:`load`, equality);
estimated numbers carry an :class:`ErrorEstimate` (:mod:`casshell.results.records`);
files are strict JSON (:mod:`casshell.results.jsonio`).  One equilibrium is a
:class:`Solution` (:mod:`casshell.results.solution`): the headline ``energy`` and ``d``
are casshell's best estimates (the three-level extrapolation from nested meshes where
it exists), with their error bars in ``error``; the plain second-order values on the
mesh are ``energy_mesh`` and ``d_mesh``.

Files are JSON with ``format`` and ``version`` keys, no NaN or infinity tokens (written
as null), and loading ignores keys it does not know; a file that is not a casshell file,
claims a newer version or whose arrays do not fit its mesh is refused with an
:class:`~casshell.errors.InputError` naming the file and the problem.
"""
from __future__ import annotations

from .base import (KINDS, PROVENANCE, ResultBase, define_source, equal, kind_class, load,
                   model_of, model_source, read_provenance, scene_of, scene_source)
from .jsonio import (FORMAT_VERSION, _clean, _flag, _int, _ipopt_version, _num, _params,
                     _versions, check_version, loading, read_json, strict_loads, to_json,
                     versions, write_json)
from .records import ErrorEstimate, Reason, Result, Solver, Status
from .solution import _MIDPOINT, _NODAL, Solution, _mesh_dict, _nodal_or_none, _other

# the names of the single module this package was
_scene_of, _model_of = scene_of, model_of

__all__ = ["Result", "ResultBase", "Solution", "ErrorEstimate", "Status", "Solver", "Reason",
           "versions", "FORMAT_VERSION", "to_json", "write_json", "read_json", "load", "equal",
           "KINDS", "PROVENANCE", "define_source", "scene_source", "model_source"]
