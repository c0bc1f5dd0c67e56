"""casshell: equilibrium shapes of thin axisymmetric morphoelastic shells.

The classical and the large-bending shell theories of Haas & Goldstein (Phys. Rev. E
103, 022411, 2021) are solved by direct minimisation of the integrated 2D energy over a
discretised midline: Newton's method on the KKT equations of a CasADi NLP (IPOPT where
Newton does not converge), on nested meshes, with extrapolated results and error bars.
The model and its conventions: docs/model.md.
"""
from __future__ import annotations

import importlib as _importlib

from . import display as _display
from ._version import __version__
from .errors import CasshellError, CasshellWarning, ConstrictionError, InputError, SolverError

# The rest of the public API is imported on first use (PEP 562): ``import casshell`` and
# the command line's start do not load CasADi, SciPy and NumPy before they are needed
# (and an interrupt while they load is the command line's to report, not a traceback).
_LAZY = {
    ".continuation.analysis": ("Equilibrium", "equilibria_at", "lowest_path", "maxwell_points",
                               "barriers_along"),
    ".continuation.profile": ("EnergyProfile", "energy_profile"),
    ".continuation.branch": ("Branch", "BranchPoint", "Fold", "Bifurcation", "Maxwell"),
    ".continuation.critical": ("CriticalWidth", "critical_width"),
    ".continuation.deflation": ("Equilibria", "FoundEquilibrium", "equilibria"),
    ".continuation.defcon": ("DeflatedBranches", "deflated_continuation"),
    ".continuation.foldcurve": ("FoldCurve", "FoldCurvePoint", "Cusp", "CuspCurve", "fold_curve",
                                "cusp_curve"),
    ".continuation.maxwell": ("MaxwellCurve", "MaxwellCurvePoint", "maxwell_curve"),
    ".continuation.trace": ("TraceOptions",),
    ".api": ("solve", "trace"),
    ".azimuthal.modes": ("Stability", "BranchStability", "ModeSpectrum", "stability",
                         "stability_along"),
    ".continuation.switching": ("switch_branch",),
    ".solid.api": ("Solid3D", "Trace3D", "compare_shells", "solve3d", "trace3d"),
    ".discrete.mesh": ("MeshSpec",),
    ".problem.contact": ("ContactSpec",),
    ".problem.models": ("MODELS", "EnergyModel", "get_model", "register"),
    ".problem.scene": ("FREE", "POLE", "Param", "Scene"),
    ".problem.scenes": ("SCENES", "get_scene"),
    ".results": ("ErrorEstimate", "Reason", "Result", "ResultBase", "Solution", "Solver",
                 "Status", "load", "equal", "define_source"),
    ".solvers.cascade": ("DEFAULT_N",),
    ".sweeps.runner": ("Sweep", "load_sweep", "sweep"),
    ".fitting.api": ("fit", "fit_theories"),
    ".fitting.result": ("FitResult", "FitOptimum", "FitComparison"),
    ".fitting.target": ("read_target",),
    ".viz.animate": ("animate",),
}
# The figures of the results' rich display (a notebook's ``_repr_png_``) are casshell.viz's,
# registered with casshell.display when it is imported: on the first figure asked for.
_display.add_loader(lambda: _importlib.import_module(".viz", __name__))
_WHERE = {name: module for module, names in _LAZY.items() for name in names}

__all__ = [
    "__version__",
    # computing
    "solve", "trace", "equilibria", "equilibria_at", "energy_profile", "barriers_along",
    "deflated_continuation", "switch_branch", "stability", "stability_along",
    "solve3d", "trace3d", "compare_shells",
    "lowest_path", "maxwell_points", "critical_width",
    "sweep", "load_sweep", "Sweep", "fold_curve", "maxwell_curve", "cusp_curve",
    "fit", "fit_theories", "read_target",
    # figures
    "animate",
    # files
    "load", "equal", "define_source",
    # problems
    "Scene", "Param", "POLE", "FREE", "SCENES", "get_scene",
    "EnergyModel", "MODELS", "get_model", "register",
    # options and results
    "MeshSpec", "TraceOptions", "ContactSpec", "DEFAULT_N", "Result", "ResultBase", "Solution",
    "ErrorEstimate",
    "Status", "Solver", "Reason", "Branch", "BranchPoint", "Fold", "Bifurcation", "Maxwell",
    "Equilibrium",
    "CriticalWidth", "Equilibria", "FoundEquilibrium", "EnergyProfile",
    "DeflatedBranches", "Stability", "BranchStability", "ModeSpectrum", "Solid3D", "Trace3D",
    "FoldCurve", "FoldCurvePoint", "Cusp", "CuspCurve", "MaxwellCurve",
    "MaxwellCurvePoint", "FitResult", "FitOptimum", "FitComparison",
    # errors
    "CasshellError", "CasshellWarning", "InputError", "ConstrictionError", "SolverError",
]


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is not None:
        value = getattr(_importlib.import_module(module, __name__), name)
        globals()[name] = value
        return value
    try:  # a subpackage (casshell.viz, casshell.verify, ...)
        return _importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
