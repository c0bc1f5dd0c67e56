"""casshell: equilibrium shapes of thin axisymmetric morphoelastic shells.

The classical and the large-bending shell theories of Haas & Goldstein (Phys. Rev. E
103, 022411, 2021) are solved by direct minimisation of the integrated 2D energy over a
discretised midline: Newton's method on the KKT equations of a CasADi NLP (IPOPT where
Newton does not converge), on nested meshes, with extrapolated results and error bars.
The model and its conventions: docs/model.md.
"""
from __future__ import annotations

__version__ = "0.2.0"

from .continuation.analysis import Equilibrium, equilibria_at, lowest_path, maxwell_points
from .continuation.branch import Branch, BranchPoint, Fold, Maxwell
from .continuation.critical import CriticalWidth, critical_width
from .continuation.trace import TraceOptions, trace
from .discrete.mesh import MeshSpec
from .errors import CasshellError, CasshellWarning, ConstrictionError, InputError, SolverError
from .problem.models import MODELS, EnergyModel, get_model, register
from .problem.scene import FREE, POLE, Param, Scene
from .problem.scenes import SCENES, get_scene
from .results import ErrorEstimate, Reason, Result, Solution, Solver, Status
from .solvers.cascade import DEFAULT_N, solve

__all__ = [
    "__version__",
    # computing
    "solve", "trace", "equilibria_at", "lowest_path", "maxwell_points", "critical_width",
    # problems
    "Scene", "Param", "POLE", "FREE", "SCENES", "get_scene",
    "EnergyModel", "MODELS", "get_model", "register",
    # options and results
    "MeshSpec", "TraceOptions", "DEFAULT_N", "Result", "Solution", "ErrorEstimate",
    "Status", "Solver", "Reason", "Branch", "BranchPoint", "Fold", "Maxwell", "Equilibrium",
    "CriticalWidth",
    # errors
    "CasshellError", "CasshellWarning", "InputError", "ConstrictionError", "SolverError",
]
