"""The energy-model interface: a 2D energy density of the shell's strains.

An energy model is one class implementing :class:`EnergyModel`: the density
``e2d(es, ephi, Ks, Kphi; t, moduli)`` split into stretching, coupling and bending parts
(:meth:`EnergyModel.parts`), and, if the moduli depend on the intrinsic geometry, the
names of those moduli and their expressions in ``eta`` (eq:eta).  The moduli are
evaluated once per solve, outside the NLP's iterations (they become NLP parameters), so
an expensive modulus costs nothing per Newton step.  A new model is one new file with a
subclass and one :func:`casshell.problem.models.register` call (or an instance passed as
``model=``); nothing else in casshell names a model.

Everything is written with CasADi operations, so one definition serves the NLP
(symbols), the Newton kernels (compiled C) and the numeric post-processing.
"""
from __future__ import annotations

from functools import cached_property
from typing import Mapping

import casadi as ca
import numpy as np

from ...errors import InputError

__all__ = ["EnergyModel", "quadratic_parts"]


def quadratic_parts(c: Mapping, es, ephi, Ks, Kphi, t, coupled: bool = True) -> tuple:
    """(stretch, couple, bend) of the quadratic form of eq:edensk with moduli ``c``
    (keys :data:`casshell.problem.coefficients.ENERGY_COEFFS`); ``coupled=False``: no
    stretch-bend coupling (the coupling part is zero, as in eq:edens2)."""
    stretch = 0.5 * t * (c["abar_ss"] * es**2 + 2 * c["abar_sphi"] * es * ephi
                         + c["a_phiphi"] * ephi**2)
    bend = 0.5 * t**3 * (c["g_ss"] * Ks**2 + 2 * c["g_sphi"] * Ks * Kphi
                         + c["g_phiphi"] * Kphi**2)
    if coupled:
        couple = t**2 * (c["bbar_ss"] * es * Ks + c["bbar_sphi"] * es * Kphi
                         + c["b_phis"] * ephi * Ks + c["b_phiphi"] * ephi * Kphi)
    else:
        couple = 0 * es
    return stretch, couple, bend


class EnergyModel:
    """A 2D energy density of the strains (C = 1, lengths scaled by R).

    Subclasses set ``name`` and ``equation`` and implement :meth:`parts`; a model whose
    moduli depend on ``eta`` also sets ``moduli`` (their names) and implements
    :meth:`moduli_of`; a model defined only for ``|eta| < eta_limit`` sets
    ``eta_limit`` (input beyond it is refused, traces stop short of it).

    Attributes
    ----------
    name : str
        Registry name (``"classical"``, ``"large-bending"``).
    equation : str
        Label of the paper's equation the density implements.
    moduli : tuple of str
        Names of the per-interval moduli, functions of ``eta`` (empty: constant moduli).
    eta_limit : float or None
        The model needs ``|eta| < eta_limit`` everywhere; None: no limit.
    """

    name: str = ""
    equation: str = ""
    moduli: tuple[str, ...] = ()
    eta_limit: float | None = None

    def __init__(self):
        if not self.name:
            raise InputError(f"{type(self).__name__} has no name")

    def __repr__(self) -> str:
        return f"<energy model {self.name!r} ({self.equation or 'no equation label'})>"

    # ------------------------------------------------------------ the density
    def moduli_of(self, eta) -> dict:
        """The moduli named in ``moduli`` as functions of ``eta`` (CasADi expressions or
        numbers); the default has none."""
        return {}

    def parts(self, es, ephi, Ks, Kphi, t, moduli: Mapping) -> tuple:
        """(stretch, couple, bend) energy densities per unit undeformed area, given the
        strains (eq:EsEphi, eq:KsKphi), the thickness ``t`` and the ``moduli``."""
        raise NotImplementedError

    def stiffness(self, moduli: Mapping[str, np.ndarray]) -> float:
        """The largest stretching modulus over the mesh relative to the classical one: it
        divides the discrete objective so that its gradients stay O(1) however stiff the
        material gets (default 1)."""
        return 1.0

    def general_density(self, a, b, f0s, f0phi, k0s, k0phi, r, t):
        """The energy density per unit undeformed area of a general (non-axisymmetric)
        deformation, for the stability against azimuthal modes
        (:func:`casshell.stability`): CasADi expressions of the deformed metric ``a``
        and second fundamental form ``b`` (2 x 2, coordinates (s, phi) of the undeformed
        surface, ``r`` its radius), the intrinsic geometry and the thickness, which for
        axisymmetric shapes must reduce to :meth:`density` (the strains of
        :func:`casshell.problem.models.tensorial.frame_strains` do).  The default has
        none: such a model's equilibria are not examined for stability."""
        raise InputError(f"model {self.name!r} defines no non-axisymmetric density "
                         f"(EnergyModel.general_density): its stability against azimuthal "
                         f"modes cannot be examined")

    @property
    def has_general_density(self) -> bool:
        """Whether the model defines :meth:`general_density`."""
        return type(self).general_density is not EnergyModel.general_density

    def density(self, es, ephi, Ks, Kphi, t, eta=None):
        """Total 2D energy density e2d."""
        return sum(self.parts(es, ephi, Ks, Kphi, t, self.moduli_of(0 * es if eta is None else eta)))

    # ------------------------------------------------------------ validity
    def check(self, scene, p: Mapping[str, float]) -> None:
        """Refuse a scene outside the model's domain (``|eta| >= eta_limit``)."""
        if self.eta_limit is not None:
            scene.check_constriction(p, self.eta_limit, model=self.name)

    # ------------------------------------------------------------ numerics
    @cached_property
    def _moduli_function(self) -> ca.Function:
        eta = ca.SX.sym("eta")
        m = self.moduli_of(eta)
        return ca.Function("moduli", [eta], [ca.densify(ca.vertcat(*[m[k] for k in self.moduli]))]
                           if self.moduli else [ca.DM.zeros(0, 1)])

    def numeric_moduli(self, eta) -> dict[str, np.ndarray]:
        """The moduli at numeric ``eta`` (arrays of eta's shape)."""
        eta = np.asarray(eta, dtype=float)
        if not self.moduli:
            return {}
        self._check_eta(eta)
        vals = np.asarray(self._moduli_function.map(max(eta.size, 1))(eta.reshape(1, -1)))
        return {k: vals[i].reshape(eta.shape) for i, k in enumerate(self.moduli)}

    def _check_eta(self, eta: np.ndarray) -> None:
        if self.eta_limit is not None and np.any(~(np.abs(eta) < self.eta_limit)):
            raise InputError(f"the {self.name} energy needs |eta| < {self.eta_limit:g} everywhere")

    @cached_property
    def _numeric(self) -> ca.Function:
        x = ca.SX.sym("x", 5)
        es, ephi, Ks, Kphi, t = ca.vertsplit(x)
        mod = ca.SX.sym("moduli", len(self.moduli))
        parts = self.parts(es, ephi, Ks, Kphi, t, dict(zip(self.moduli, ca.vertsplit(mod))))
        strains = ca.vertcat(es, ephi, Ks, Kphi)
        grad = ca.gradient(sum(parts), strains)
        hess = ca.hessian(sum(parts), strains)[0]
        return ca.Function("e2d_" + "".join(ch if ch.isalnum() else "_" for ch in self.name),
                           [x, mod], [ca.vertcat(*parts), grad, ca.vec(ca.densify(hess))])

    def _call(self, es, ephi, Ks, Kphi, t, eta):
        es, ephi, Ks, Kphi = (np.asarray(a, dtype=float) for a in (es, ephi, Ks, Kphi))
        shape = np.broadcast(es, ephi, Ks, Kphi, np.asarray(t, float),
                             np.asarray(0.0 if eta is None else eta, float)).shape
        eta = np.broadcast_to(np.asarray(0.0 if eta is None else eta, float), shape)
        mod = self.numeric_moduli(eta)
        cols = np.broadcast_arrays(es, ephi, Ks, Kphi, np.asarray(t, float))
        X = np.vstack([np.broadcast_to(c, shape).ravel() for c in cols])
        M = (np.vstack([mod[k].ravel() for k in self.moduli]) if self.moduli
             else np.zeros((0, X.shape[1])))
        size = max(X.shape[1], 1)
        parts, grad, hess = (np.asarray(a) for a in self._numeric.map(size)(X, M))
        return shape, parts, grad, hess

    def evaluate(self, es, ephi, Ks, Kphi, t, eta=None) -> dict[str, np.ndarray]:
        """Numeric densities ``stretch, couple, bend, total`` and the resultants
        ``n_s, n_phi, m_s, m_phi`` (derivatives of e2d with respect to es, ephi, Ks, Kphi)."""
        shape, parts, grad, _ = self._call(es, ephi, Ks, Kphi, t, eta)
        out = {k: parts[i].reshape(shape) for i, k in enumerate(("stretch", "couple", "bend"))}
        out["total"] = out["stretch"] + out["couple"] + out["bend"]
        for i, k in enumerate(("n_s", "n_phi", "m_s", "m_phi")):
            out[k] = grad[i].reshape(shape)
        return out

    def stiffness_matrix(self, t, eta) -> np.ndarray:
        """Hessian ``C`` of e2d in ``X = (es, ephi, Ks, Kphi)``, shape ``(4, 4) + shape``
        (for a quadratic model, ``e2d = X.C.X / 2``)."""
        eta = np.asarray(eta, dtype=float)
        shape, _, _, hess = self._call(0 * eta, 0 * eta, 0 * eta, 0 * eta, t, eta)
        return hess.reshape(4, 4, *shape).transpose(1, 0, *range(2, 2 + len(shape)))
