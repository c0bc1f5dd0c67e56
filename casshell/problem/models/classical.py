"""The classical shell energy (eq:edens2): small-strain stretching and bending, no coupling.

``e2d = 2 (t (es^2 + es ephi + ephi^2) + t^3/12 (Ks^2 + Ks Kphi + Kphi^2))``: the quadratic
form of eq:edensk with the eta = 0 moduli (stretching modulus 4C with nu = 1/2, bending
modulus C/3) and no stretch-bend coupling.  It never evaluates the large-bending moduli.
"""
from __future__ import annotations

from ..coefficients import classical_coefficients
from .base import EnergyModel, quadratic_parts
from .tensorial import frame_strains

__all__ = ["Classical"]


class Classical(EnergyModel):
    """eq:edens2: constant moduli, no coupling, valid for any eta."""

    name = "classical"
    equation = "eq:edens2"

    def parts(self, es, ephi, Ks, Kphi, t, moduli):
        return quadratic_parts(classical_coefficients(), es, ephi, Ks, Kphi, t, coupled=False)

    def general_density(self, a, b, f0s, f0phi, k0s, k0phi, r, t):
        """eq:edens2 in tensorial form, t [tr E^2 + (tr E)^2] + t^3/12 [tr K^2 + (tr K)^2]
        per unit undeformed area, with the strains of :func:`frame_strains`."""
        f0p, k0p = f0phi, k0phi
        E, K = frame_strains(a, b, f0s, f0p, k0s, k0p, r)
        tr = lambda A: A[0, 0] + A[1, 1]  # noqa: E731
        return t * (tr(E @ E) + tr(E) ** 2) + t**3 / 12 * (tr(K @ K) + tr(K) ** 2)


