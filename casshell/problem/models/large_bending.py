"""The large-bending shell energy (eq:edensk) with moduli that depend on eta (eq:eta).

The ten moduli (eq:coeffs, eq:coeffs2, :mod:`casshell.problem.coefficients`) are
functions of ``eta = k0s t / (2 f0s f0phi)``, the ratio of the half thickness to the
intrinsic radius of curvature; they diverge as ``|eta| -> 1`` (cell constriction), so
the model is defined only for ``|eta| < 1``.  The largest stretching modulus scales the
discrete objective (``abar_ss = 4 / (1 - eta^2)^2``).
"""
from __future__ import annotations

import numpy as np

from .. import coefficients as co
from .base import EnergyModel, quadratic_parts

__all__ = ["LargeBending"]


class LargeBending(EnergyModel):
    """eq:edensk: moduli of eta, stretch-bend coupling, |eta| < 1."""

    name = "large-bending"
    equation = "eq:edensk"
    moduli = co.ENERGY_COEFFS
    eta_limit = 1.0

    def moduli_of(self, eta):
        return co.coefficients_sx(eta)

    def numeric_moduli(self, eta):
        eta = np.asarray(eta, dtype=float)
        self._check_eta(eta)
        return co.coefficients(eta)

    def parts(self, es, ephi, Ks, Kphi, t, moduli):
        return quadratic_parts(moduli, es, ephi, Ks, Kphi, t, coupled=True)

    def stiffness(self, moduli):
        return float(np.max(moduli["abar_ss"]) / 4.0)
