"""Independent checks of casshell's direct energy minimiser.

:mod:`casshell.verify.bvp` solves the Euler-Lagrange equations of the same energy
(the paper's own route, Appendix B) with :func:`scipy.integrate.solve_bvp`.
"""
from __future__ import annotations

from .bvp import (ELResult, PoleAnalysis, continue_el, extrapolate_regular, pole_analysis,
                  resultants, shell_resultants, solve_el, stiffness_matrix)

__all__ = ["ELResult", "PoleAnalysis", "continue_el", "extrapolate_regular", "pole_analysis",
           "resultants", "shell_resultants", "solve_el", "stiffness_matrix"]
