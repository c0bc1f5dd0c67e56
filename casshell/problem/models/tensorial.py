"""Strains of a general (non-axisymmetric) deformation of the shell in tensorial form,
for the energy models' general densities (:meth:`EnergyModel.general_density`).

The strains reduce exactly to casshell's axisymmetric strains (eq:EsEphi, eq:KsKphi): in
the frame orthonormal for the intrinsic metric abar = diag(f0s^2, f0phi^2 r^2),
C = abar^-1/2 a abar^-1/2 (a the deformed metric), U = C^1/2, E = U - I, and
K = (U^-1/2 B U^-1/2 - B0) / (f0s f0phi) with B = abar^-1/2 b abar^-1/2 (b the deformed
second fundamental form) and B0 = diag(k0s, k0phi) (docs/model.md, section 7e).
"""
from __future__ import annotations

import casadi as ca

__all__ = ["frame_strains"]


def _sqrtm2(C):
    """The square root of a symmetric positive definite 2 x 2 matrix (closed form,
    smooth also where its eigenvalues coincide)."""
    sd = ca.sqrt(C[0, 0] * C[1, 1] - C[0, 1] * C[1, 0])
    return (C + sd * ca.SX.eye(2)) / ca.sqrt(C[0, 0] + C[1, 1] + 2 * sd)


def _inv2(A):
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det


def frame_strains(a, b, f0s, f0p, k0s, k0p, r):
    """E = U - I and K = (U^-1/2 B U^-1/2 - B0) / (f0s f0phi) in the frame orthonormal
    for the intrinsic metric (module docstring); a, b 2 x 2 in the coordinates (s, phi)
    of the undeformed surface, r its radius."""
    D = ca.diag(ca.vertcat(1 / f0s, 1 / (f0p * r)))
    C = D @ a @ D
    B = D @ b @ D
    U = _sqrtm2(C)
    E = U - ca.SX.eye(2)
    Vi = _inv2(_sqrtm2(U))
    K = (Vi @ B @ Vi - ca.diag(ca.vertcat(k0s, k0p))) / (f0s * f0p)
    return E, K
