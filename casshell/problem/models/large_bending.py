"""The large-bending shell energy (eq:edensk) with moduli that depend on eta (eq:eta).

The ten moduli (eq:coeffs, eq:coeffs2, :mod:`casshell.problem.coefficients`) are
functions of ``eta = k0s t / (2 f0s f0phi)``, the ratio of the half thickness to the
intrinsic radius of curvature; they diverge as ``|eta| -> 1`` (cell constriction), so
the model is defined only for ``|eta| < 1``.  The largest stretching modulus scales the
discrete objective (``abar_ss = 4 / (1 - eta^2)^2``).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .. import coefficients as co
from .base import EnergyModel, quadratic_parts
from .tensorial import frame_strains

GAUSS_POINTS = 16  # Gauss-Legendre points across the thickness (large-bending model):
#                     with the logarithmic map, 4.5e-13 relative to eq:edensk up to |eta| = 0.9995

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

    def general_density(self, a, b, f0s, f0phi, k0s, k0phi, r, t, points: int = GAUSS_POINTS):
        """The large-bending energy density per unit undeformed area (eq:eA, eq:I1A2,
        eq:eZ0A with C = 1): the integral over the intrinsic thickness coordinate z in
        [-t/2, t/2] of (tr Ehat)^2 + tr Ehat^2 with the measure 1 + 2 H z + K z^2, Ehat the
        effective strain of eq:eA, by Gauss-Legendre quadrature, with eq:eA's curvature
        strain tensor K + <E, Lambda> (the anticommutator; K as in the classical density,
        eq:KsKphi's for axisymmetric shapes).  The intrinsic curvature
        tensor is Lambda = diag(k0s / (f0s f0phi), 0): as in the axisymmetric theory
        (eq:curvscalings) only the meridional intrinsic curvature is large, so the density
        reduces exactly to the axisymmetric one (eq:edensk) for axisymmetric shapes; its
        mean and Gaussian curvatures are H = Lambda_s / 2, K = 0, and t is the intrinsic
        thickness in z (eq:H0 with K = 0)."""
        f0p, k0p = f0phi, k0phi
        E, Kx = frame_strains(a, b, f0s, f0p, k0s, k0p, r)
        I2 = ca.SX.eye(2)
        lam_s = k0s / (f0s * f0p)
        L = ca.diag(ca.vertcat(lam_s, 0))
        adjL = ca.diag(ca.vertcat(0, lam_s))
        Hm, Kg = lam_s / 2, 0

        def anti(A, Bm):
            return 0.5 * (A @ Bm + Bm @ A)

        # eq:eA's curvature strain (eq:curvtens) is not the one of eq:KsKphi: K = K' + <E,
        # Lambda> (eq:Kmat with eq:Ls; for axisymmetric shapes K^s_s = K_s + E_s lambda_s)
        Kc = Kx + anti(E, L)
        tr = lambda A: A[0, 0] + A[1, 1]  # noqa: E731
        trE, trK = tr(E), tr(Kc)
        trEL, trKL = tr(anti(E, L)), tr(anti(Kc, L))
        EL, KadjL = anti(E, L), anti(Kc, adjL)
        x, wts = np.polynomial.legendre.leggauss(points)
        eta = lam_s * t / 2
        # the integrand is rational in y = 1 - lambda_s z, with poles at y = 0, which the
        # faces approach as |eta| -> 1 (y = 1 -+ eta): there the nodes go in u = log y, where
        # it is smooth (exponentials); for |eta| < 0.3 in z itself
        logmap = ca.fabs(eta) >= 0.3
        lam_safe = ca.if_else(logmap, lam_s, 1.0)
        eta_safe = ca.if_else(logmap, eta, 0.5)
        u_lo, u_hi = ca.log(1 - eta_safe), ca.log(1 + eta_safe)
        total = 0
        for xi, wi in zip(x, wts):
            u = 0.5 * (u_lo + u_hi) + 0.5 * (u_hi - u_lo) * xi
            z_log = (1 - ca.exp(u)) / lam_safe
            jac_log = ca.exp(u) / lam_safe * 0.5 * (u_hi - u_lo)  # |dz/du| du/dxi
            z = ca.if_else(logmap, z_log, 0.5 * t * xi)
            jac = ca.if_else(logmap, jac_log, 0.5 * t)
            den = 1 - 2 * Hm * z + Kg * z * z
            first = ((1 - 2 * Hm * z - Kg * z * z) * E - z * Kc + 2 * z * EL + z * z * KadjL) / den
            Sc = (z * (1 - Hm * z - Kg * z * z / 3) * trE - 0.5 * z * z * (1 - 4 * Hm * z / 3) * trK
                  + z * z * trEL - z**3 * trKL / 3)
            Eh = first + Sc / den**2 * (L - Kg * z * I2)
            total = total + jac * wi * (tr(Eh) ** 2 + tr(Eh @ Eh)) * (1 - 2 * Hm * z + Kg * z * z)
        return total


