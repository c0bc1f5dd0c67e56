"""The arguments of :func:`casshell.solve3d` in the shape of every analysis,
``solve3d(scene, model, *, n=, params=, options=, ...)``: ``model`` the shell model
whose equilibrium starts the 3D solve (the 3D body is incompressible neo-Hookean
whatever it is), ``n`` the elements along the midline (``ns=`` before)."""
from __future__ import annotations

import warnings
from typing import Mapping

from ..errors import InputError
from ..problem.arguments import DEFAULT_MODEL, merged_options, split_keywords, with_params
from ..problem.models import EnergyModel, get_model
from ..problem.scene import Scene
from ..problem.scenes import get_scene
from .setup import DEFAULT_NS, DEFAULT_NZ, _scene_and_params

__all__ = ["solve3d_input", "SOLVE3D_OPTIONS", "guess_models", "trace3d_input", "TRACE3D_OPTIONS"]

#: the option keywords of :func:`casshell.solve3d` and their defaults
SOLVE3D_OPTIONS = {"nz": DEFAULT_NZ, "faces": "intrinsic", "pressure": "P1disc",
                   "error_estimate": True}


def guess_models(md) -> tuple[str, ...]:
    """The shell models tried, in order, for the default start: ``md``, then the other
    built-in one (where ``md`` has no equilibrium there)."""
    return (md.name,) + tuple(m for m in ("large-bending", "classical") if m != md.name)


def _shell_start(what: str, scene, model, n, params, kw: dict, second: str):
    """(scene, model, n, params) of a 3D call in the shape of every analysis: ``model``
    the shell model of the start; the old second positional argument (the parameters,
    a mapping: ``second`` names that old call) and ``ns=`` taken with a
    DeprecationWarning (at the analysis' caller), scene parameters as keywords too."""
    if isinstance(model, Mapping):
        if params is not None:
            raise InputError(f"{what}: params given twice (second argument and params=)")
        warnings.warn(f"{second}: the second argument is the model; pass params={{...}}",
                      DeprecationWarning, stacklevel=4)
        model, params = DEFAULT_MODEL, model
    if not isinstance(model, (str, EnergyModel)):
        raise InputError(f"{what}: model must be a model's name or an EnergyModel (the scene "
                         f"parameters go in params={{...}}, a mapping), not "
                         f"{type(model).__name__}")
    md = get_model(model)
    if not isinstance(scene, (str, Scene)):
        raise InputError(f"scene must be a scene name or a Scene, not {type(scene).__name__}")
    sc = get_scene(scene) if isinstance(scene, str) else scene
    scene_kw, old = split_keywords(what, sc, kw, ("ns",), stacklevel=5)
    if "ns" in old:
        warnings.warn(f"{what}(ns=...) is deprecated: the elements along are n=",
                      DeprecationWarning, stacklevel=4)
        if n is not None and n != old["ns"]:
            raise InputError(f"{what}: n={n!r} and ns={old['ns']!r}")
        n = old["ns"]
    return sc, md, n, with_params(what, params, scene_kw)


def solve3d_input(scene, model, n, params, options, named: dict, kw: dict):
    """(scene, params, model, ns, nz, faces, pressure, error_estimate) of a call of
    :func:`casshell.solve3d`; the old second positional argument (the parameters) and
    ``ns=`` are taken with a DeprecationWarning, scene parameters as keywords too."""
    sc, md, n, params = _shell_start("solve3d", scene, model, n, params, kw,
                                     "solve3d(scene, params)")
    o = merged_options("solve3d", options, named, SOLVE3D_OPTIONS)
    sc, p = _scene_and_params(sc, params, {})
    return (sc, p, md, DEFAULT_NS if n is None else n, o["nz"], o["faces"], o["pressure"],
            o["error_estimate"])


#: the option keywords of :func:`casshell.trace3d` and their defaults
TRACE3D_OPTIONS = {"nz": None, "faces": "intrinsic", "pressure": "P1disc", "tol": 1e-3,
                   "stop_at_onset": False, "max_angle": 20.0, "max_folds": None,
                   "past_fold": None}


def trace3d_input(scene, model, n, params, options, named: dict, kw: dict):
    """(model, n, params, options) of a call of :func:`casshell.trace3d` in the shape
    of every analysis (:func:`_shell_start`; a model of None is the default one)."""
    _, md, n, params = _shell_start("trace3d", scene, DEFAULT_MODEL if model is None
                                    else model, n, params, kw, "trace3d(scene, params, ...)")
    return md, n, params, merged_options("trace3d", options, named, TRACE3D_OPTIONS)
