"""casshell: equilibrium shapes of thin axisymmetric morphoelastic shells.

The classical and the large-bending shell theories of Haas & Goldstein (Phys. Rev. E
103, 022411, 2021) are solved by direct minimisation of the integrated 2D energy over a
discretised midline (a CasADi NLP solved by IPOPT).
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import CasshellError, ConstrictionError, InputError, SolverError
from .mesh import MeshSpec
from .models import MODELS, EnergyModel, get_model
from .scene import FREE, POLE, Param, Scene
from .scenes import SCENES, get_scene
from .solution import Solution
from .solving import DEFAULT_N, solve

__all__ = [
    "__version__", "solve", "Solution", "Scene", "Param", "POLE", "FREE", "SCENES",
    "get_scene", "MODELS", "EnergyModel", "get_model", "MeshSpec", "DEFAULT_N",
    "CasshellError", "InputError", "ConstrictionError", "SolverError",
]
