"""Shared test problems and helpers."""
from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import casshell
from casshell.continuation.core import SmallSystem

#: the Volvox points of the acceptance criteria: (model, kb, w)
VOLVOX_POINTS = [
    ("classical", -2.0, 0.2),
    ("large-bending", -2.0, 0.2),
    ("classical", -8.5, 0.5),
    ("large-bending", -8.0, 0.5),
]


def benchmark(name: str):
    """A script of the source checkout's benchmarks/ folder, imported as a module (once;
    registered under its own name, as its dataclasses need)."""
    if name in sys.modules:
        return sys.modules[name]
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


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


class ToySCurve(SmallSystem):
    """Two unknowns (a, b), one constraint a - b = 0, energy
    E = (a^4 + b^4)/8 - (a^2 + b^2)/4 - mu (a + b)/2 - c (a - b)^2.

    On the constraint a = b = x the equilibria solve x^3 - x - mu = 0: an S-curve with
    folds at x = -+1/sqrt(3), mu = +-2/(3 sqrt 3); the reduced Hessian (orthonormal
    basis (1, 1)/sqrt 2) is (3x^2 - 1)/2, while the full Hessian has the extra
    eigenvalue (3x^2 - 1)/2 - 4c across the constraint (negative for large c), which
    the reduction must ignore.  Unknowns w = (a, b, lam, mu).  A point is accepted
    at max|F| <= tol (SmallSystem's check)."""

    nf, m = 2, 1
    W = (0.5, 0.5, 0.0, 1.0)
    tol = 1e-13

    def __init__(self, c: float = 2.0):
        self.c = c

    def evaluate(self, w, derivative=True):
        import numpy as np
        import scipy.sparse as sps

        from casshell.discrete.kkt import KKTPoint

        a, b, lam, mu = w
        c = self.c
        Ea = a**3 / 2 - a / 2 - mu / 2 - 2 * c * (a - b)
        Eb = b**3 / 2 - b / 2 - mu / 2 + 2 * c * (a - b)
        F = np.array([Ea + lam, Eb - lam, a - b])
        J = np.array([[1.5 * a**2 - 0.5 - 2 * c, 2 * c, 1.0],
                      [2 * c, 1.5 * b**2 - 0.5 - 2 * c, -1.0],
                      [1.0, -1.0, 0.0]])
        Fmu = np.array([-0.5, -0.5, 0.0]) if derivative else None
        return KKTPoint(F, sps.csc_matrix(J), Fmu)


def stable_gap(br, value, h=1e-3):
    """At parameter ``value`` of a branch with two stable equilibria: (their energy
    difference, its error bar, the difference of their slopes dE/dvalue)."""
    from casshell import equilibria_at

    def pair(v):
        eq = sorted((e for e in equilibria_at(br, v) if e.stable), key=lambda e: e.d)
        assert len(eq) == 2
        return eq

    a, b = pair(value)
    am, bm = pair(value - h)
    ap, bp = pair(value + h)
    slope = ((ap.energy - bp.energy) - (am.energy - bm.energy)) / (2 * h)
    return a.energy - b.energy, a.error.energy + b.error.energy, slope
