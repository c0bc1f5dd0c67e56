"""Energy models: the 2D energy density of the shell as a function of its strains.

Two models (C = 1, MODEL.md section 3):

* ``classical``: eq:edens2, ``e2d = 2 (t (es^2 + es ephi + ephi^2)
  + t^3/12 (Ks^2 + Ks Kphi + Kphi^2))``, no coupling;
* ``large-bending``: eq:edensk, with the coefficient functions of eta
  (eq:coeffs, eq:coeffs2) from :mod:`casshell.coefficients`.

Both are written once as CasADi expressions (used inside the NLP) and evaluated
numerically through the same expressions, split into stretching, coupling and bending
parts.  The classical model never evaluates the large-bending coefficients.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from .coefficients import ENERGY_COEFFS
from .errors import InputError

__all__ = ["EnergyModel", "MODELS", "MODULI", "get_model"]

#: names of the moduli of eq:edensk, in the order the NLP carries them
MODULI = ENERGY_COEFFS


@dataclass(frozen=True, eq=False)
class EnergyModel:
    """A 2D energy density ``e2d(es, ephi, Ks, Kphi; t, eta)`` split in three parts."""

    name: str
    uses_eta: bool
    equation: str

    def coefficients(self, eta):
        """Moduli of the quadratic form (CasADi expressions or numbers)."""
        from . import coefficients as co

        if self.uses_eta:
            return co.coefficients_sx(eta)
        return co.classical_coefficients()

    def parts(self, es, ephi, Ks, Kphi, t, eta=None, moduli=None):
        """(stretch, couple, bend) energy densities per unit undeformed area.

        The moduli are those of eta (eq:coeffs, eq:coeffs2) unless given precomputed.
        """
        c = moduli if moduli is not None else self.coefficients(eta)
        stretch = 0.5 * t * (c["abar_ss"] * es**2 + 2 * c["abar_sphi"] * es * ephi
                             + c["a_phiphi"] * ephi**2)
        bend = 0.5 * t**3 * (c["g_ss"] * Ks**2 + 2 * c["g_sphi"] * Ks * Kphi
                             + c["g_phiphi"] * Kphi**2)
        if self.uses_eta:
            couple = t**2 * (c["bbar_ss"] * es * Ks + c["bbar_sphi"] * es * Kphi
                             + c["b_phis"] * ephi * Ks + c["b_phiphi"] * ephi * Kphi)
        else:
            couple = 0 * es
        return stretch, couple, bend

    def density(self, es, ephi, Ks, Kphi, t, eta=None):
        """Total 2D energy density e2d (eq:edens2 or eq:edensk)."""
        return sum(self.parts(es, ephi, Ks, Kphi, t, eta))

    @cached_property
    def _numeric(self) -> ca.Function:
        x = ca.SX.sym("x", 6)
        es, ephi, Ks, Kphi, t, eta = ca.vertsplit(x)
        parts = self.parts(es, ephi, Ks, Kphi, t, eta)
        grad = ca.gradient(sum(parts), ca.vertcat(es, ephi, Ks, Kphi))
        return ca.Function("e2d_" + self.name.replace("-", "_"), [x],
                           [ca.vertcat(*parts), grad])

    def evaluate(self, es, ephi, Ks, Kphi, t, eta=None) -> dict[str, np.ndarray]:
        """Numeric densities ``stretch, couple, bend, total`` and the resultants
        ``n_s, n_phi, m_s, m_phi`` (derivatives of e2d with respect to es, ephi, Ks, Kphi)."""
        es, ephi, Ks, Kphi = (np.asarray(a, dtype=float) for a in (es, ephi, Ks, Kphi))
        shape = np.broadcast(es, ephi, Ks, Kphi).shape
        eta = np.zeros(shape) if eta is None or not self.uses_eta else np.asarray(eta, float)
        if self.uses_eta and np.any(~(np.abs(eta) < 1)):
            raise InputError("large-bending energy needs |eta| < 1 everywhere")
        cols = np.broadcast_arrays(es, ephi, Ks, Kphi, np.asarray(t, float), eta)
        X = np.vstack([c.ravel() for c in cols])
        n = X.shape[1]
        parts, grad = self._numeric.map(n)(X)
        parts, grad = np.asarray(parts), np.asarray(grad)
        out = {k: parts[i].reshape(shape) for i, k in enumerate(("stretch", "couple", "bend"))}
        out["total"] = out["stretch"] + out["couple"] + out["bend"]
        for i, k in enumerate(("n_s", "n_phi", "m_s", "m_phi")):
            out[k] = grad[i].reshape(shape)
        return out


MODELS: dict[str, EnergyModel] = {
    m.name: m for m in (
        EnergyModel("classical", uses_eta=False, equation="eq:edens2"),
        EnergyModel("large-bending", uses_eta=True, equation="eq:edensk"),
    )
}


def get_model(model: str | EnergyModel) -> EnergyModel:
    """The energy model for a name (``"classical"`` or ``"large-bending"``)."""
    if isinstance(model, EnergyModel):
        return model
    try:
        return MODELS[model]
    except KeyError:
        raise InputError(f"unknown model {model!r}; choose one of: {', '.join(MODELS)}") from None
