"""The 3D check of the shell theories: the axisymmetric incompressible neo-Hookean body
(docs/model.md, section 7f)."""
from .api import Solid3D, Trace3D, compare_shells, solve3d, trace3d
from .compare import ShellComparison, ShellRow
from .solve import sphere_reference
from .system import SolidSystem

__all__ = ["solve3d", "trace3d", "compare_shells", "Solid3D", "Trace3D", "ShellComparison",
           "ShellRow", "sphere_reference", "SolidSystem"]
