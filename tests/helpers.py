"""Shared test problems and helpers."""
from __future__ import annotations

import math

import casshell

#: the Volvox points of the acceptance criteria: (model, kb, w)
VOLVOX_POINTS = [
    ("classical", -2.0, 0.2),
    ("large-bending", -2.0, 0.2),
    ("classical", -8.5, 0.5),
    ("large-bending", -8.0, 0.5),
]


def richardson(fine: float, coarse: float, order: int = 2) -> float:
    """Extrapolated value from results on nested meshes h and 2h."""
    return fine + (fine - coarse) / (2**order - 1)


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def sphere_radius(sol: casshell.Solution) -> float:
    """Equatorial radius of a sphere-scene solution (node at s = pi/2)."""
    i = len(sol.s) // 2
    assert math.isclose(sol.s[i], math.pi / 2, rel_tol=1e-12)
    return float(sol.rt[i])
