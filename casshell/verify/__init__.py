"""Independent checks of casshell's direct energy minimiser.

:mod:`casshell.verify.bvp` solves the Euler-Lagrange equations of the same energy
(the paper's own route, Appendix B) with :func:`scipy.integrate.solve_bvp`: at given
parameters (:func:`solve_el`, :func:`continue_el`) and at prescribed posterior
displacement d with k found (:func:`continue_el_in_d`), which goes round folds
(:func:`el_fold`) and finds coexisting equilibria (:func:`el_equilibria_at`).
"""
from __future__ import annotations

from .bvp import (ELEquilibrium, ELFold, ELResult, PoleAnalysis, continue_el, continue_el_in_d,
                  el_equilibria_at, el_fold, extrapolate_regular, pole_analysis, resultants,
                  shell_resultants, solve_el, stiffness_matrix)

__all__ = ["ELEquilibrium", "ELFold", "ELResult", "PoleAnalysis", "continue_el",
           "continue_el_in_d", "el_equilibria_at", "el_fold", "extrapolate_regular",
           "pole_analysis", "resultants", "shell_resultants", "solve_el", "stiffness_matrix"]
