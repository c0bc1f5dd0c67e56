"""casshell's layers, declared once: a module imports its own layer and those below it,
never one above (tests/test_layers.py checks it on the import graph, imports inside
functions included, and that no two modules import each other, directly or around a
cycle).

Bottom to top:

``foundation``
    Errors, files, the compiled-kernel cache and kernels, the gap geometry, small
    numerical helpers, the progress protocol (:mod:`casshell.progress`: the computing
    layers report progress to a callable or a bar, never to the command line), the
    rich display's registry (:mod:`casshell.display`: the results' notebook figures,
    which :mod:`casshell.viz` registers), the
    version, and the package root (its public names are loaded on first use, PEP 562,
    not imported by it).
``linalg``
    Banded LU and inertia of KKT matrices (no knowledge of shells).
``problem``
    Scenes, energy models, coefficients, contact specifications.
``discrete``
    Meshes, the box scheme, KKT systems, NLPs.
``results``
    Solutions, error estimates, JSON files of results.
``solvers``
    Newton, the homotopy, extrapolation, the contact-free solve (:mod:`casshell.solvers.cascade`).
``continuation``
    Branches, traces, folds, deflation, Maxwell points, critical widths, contact traces.
``analyses``
    What is computed on top of solves and traces: modes (azimuthal), the 3D body
    (solid), sweeps, fits to measured shapes (fitting), the independent verifications.
``api``
    :mod:`casshell.api`: ``casshell.solve`` and ``casshell.trace``, which give the lower
    layers' functions the higher layers' parts as callables (the solve with contact, a
    continuation; the modes of a trace, an analysis).
``viz``
    Figures (matplotlib).
``app``
    The command line, the reproduction of the paper's results and its report.

A module is in the layer of the longest prefix in :data:`LAYERS` that names it (the
root, ``casshell``, names itself alone).  Imports inside functions are allowed only of
the standard library, of :data:`DEFERRED` third-party modules (optional dependencies, or
heavy ones a command's start does not need) and, in the ``app`` layer, of casshell
modules (the command line imports what a command uses when it runs it).
"""
from __future__ import annotations

__all__ = ["LAYERS", "DEFERRED", "layer_of", "rank_of"]

#: (layer, module prefixes), bottom to top
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("casshell", "casshell._layers", "casshell._version", "casshell.errors",
                    "casshell.files", "casshell.jit", "casshell.jitcache", "casshell.kernels",
                    "casshell.geometry", "casshell.numerics", "casshell.progress",
                    "casshell.display")),
    ("linalg", ("casshell.linalg",)),
    ("problem", ("casshell.problem",)),
    ("discrete", ("casshell.discrete",)),
    ("results", ("casshell.results",)),
    ("solvers", ("casshell.solvers",)),
    ("continuation", ("casshell.continuation",)),
    ("analyses", ("casshell.azimuthal", "casshell.solid", "casshell.sweeps",
                  "casshell.verify", "casshell.fitting")),
    ("api", ("casshell.api",)),
    ("viz", ("casshell.viz",)),
    ("app", ("casshell.app", "casshell.__main__")),
)

#: third-party modules imported where they are used (inside functions), and why
DEFERRED: dict[str, str] = {
    "matplotlib": "optional: figures only (casshell.viz, --plot)",
    "tqdm": "optional: a progress bar only when one is shown",
    "dask": "optional (casshell[sweep]): sweeps only",
    "distributed": "optional (casshell[sweep]): sweeps only",
    "xarray": "optional (casshell[sweep]): sweep files only",
    "netCDF4": "optional (casshell[sweep]): sweep files only",
    "h5netcdf": "optional (casshell[sweep]): sweep files only",
    "mpmath": "optional: the independent verifications only",
    "scipy": "heavy to import (0.3 s): a solve does not need it; loaded where a sparse "
             "matrix, SuperLU, an interpolant or a root finder is used",
}


def layer_of(module: str) -> str:
    """The layer of a casshell module (the longest matching prefix of :data:`LAYERS`)."""
    best, length = None, -1
    for layer, prefixes in LAYERS:
        for prefix in prefixes:
            inside = module == prefix or (prefix != "casshell" and module.startswith(prefix + "."))
            if inside and len(prefix) > length:
                best, length = layer, len(prefix)
    if best is None:
        raise KeyError(f"{module} is in no layer of casshell._layers.LAYERS")
    return best


def rank_of(module: str) -> int:
    """The position of a module's layer, 0 at the bottom."""
    layer = layer_of(module)
    return next(i for i, (name, _) in enumerate(LAYERS) if name == layer)
