"""The classical shell energy (eq:edens2): small-strain stretching and bending, no coupling.

``e2d = 2 (t (es^2 + es ephi + ephi^2) + t^3/12 (Ks^2 + Ks Kphi + Kphi^2))``: the quadratic
form of eq:edensk with the eta = 0 moduli (stretching modulus 4C with nu = 1/2, bending
modulus C/3) and no stretch-bend coupling.  It never evaluates the large-bending moduli.
"""
from __future__ import annotations

from ..coefficients import classical_coefficients
from .base import EnergyModel, quadratic_parts

__all__ = ["Classical"]


class Classical(EnergyModel):
    """eq:edens2: constant moduli, no coupling, valid for any eta."""

    name = "classical"
    equation = "eq:edens2"

    def parts(self, es, ephi, Ks, Kphi, t, moduli):
        return quadratic_parts(classical_coefficients(), es, ephi, Ks, Kphi, t, coupled=False)
