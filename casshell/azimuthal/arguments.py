"""The arguments of :func:`casshell.stability` in the shape of every analysis,
``stability(scene, model, *, n=, params=, options=, modes=, ...)``: the equilibrium to
examine is either given (``scene`` a Solution, a Branch or any equilibrium the package
returns, as before) or solved here from a scene, a model and its parameters."""
from __future__ import annotations

import warnings
from pathlib import Path

from ..errors import InputError
from ..problem.arguments import DEFAULT_MODEL, merged_options, modes_list
from ..problem.models import EnergyModel, get_model
from ..problem.scene import Scene
from ..solvers.cascade import DEFAULT_N, solve

__all__ = ["stability_input", "STABILITY_OPTIONS"]

#: the option keywords of :func:`casshell.stability` and their defaults
STABILITY_OPTIONS = {"modes": 3, "index": -1, "eigenvalues": 8}


def _is_scene(obj) -> bool:
    """A scene (a Scene or a built-in scene's name) rather than an equilibrium (a saved
    file's path is an equilibrium: a string naming an existing file)."""
    if isinstance(obj, Scene):
        return True
    return isinstance(obj, str) and not Path(obj).suffix and not Path(obj).exists()


def _is_model(obj) -> bool:
    return isinstance(obj, (str, EnergyModel))


def stability_input(scene, model, n, params, options, modes, index, eigenvalues):
    """(equilibrium, modes, index, n, eigenvalues) of a call of :func:`casshell.stability`
    (its docstring); the old second positional argument, the modes, is taken with a
    DeprecationWarning."""
    if model is not None and not _is_model(model):  # stability(equilibrium, modes)
        if modes != STABILITY_OPTIONS["modes"]:
            raise InputError("stability: modes given twice (second argument and modes=)")
        warnings.warn("stability(equilibrium, modes): the second argument is the model; "
                      "pass modes=M (the largest m)", DeprecationWarning, stacklevel=3)
        modes, model = model, None
    o = merged_options("stability", options, {"modes": modes, "index": index,
                                              "eigenvalues": eigenvalues}, STABILITY_OPTIONS)
    modes, index, eigenvalues = o["modes"], o["index"], o["eigenvalues"]
    modes = modes_list(modes)
    if _is_scene(scene):  # the equilibrium at params, contact-free, on n
        sol = solve(scene, model or DEFAULT_MODEL,
                    n=DEFAULT_N if n is None else n, params=params, contact=False)
        return sol, modes, index, n, eigenvalues
    if params is not None:
        raise InputError("stability: params are the equilibrium's own when an equilibrium "
                         "is given (give a scene to solve at params)")
    if model is not None:  # (the equilibrium's own model is used; another one is refused)
        own = getattr(scene, "model", None)
        if own is not None and get_model(model).name != own.name:
            raise InputError(f"stability: model {get_model(model).name!r}, but the equilibrium "
                             f"is of the {own.name!r} model")
    return scene, modes, index, n, eigenvalues
