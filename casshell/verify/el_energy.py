"""The energy density of the Euler-Lagrange route (:mod:`casshell.verify.bvp`) as a
quadratic form: its Hessian in the strains (:func:`stiffness_matrix`), the masks of its
stretch, couple and bend parts, and the resultants (the derivatives of the density, and the
paper's resultants eq:NMB)."""
from __future__ import annotations

import numpy as np

from ..problem.models import get_model

__all__ = ["stiffness_matrix", "resultants", "shell_resultants"]


# ---------------------------------------------------------------------------- energy
def stiffness_matrix(model, t, eta) -> np.ndarray:
    """Hessian ``C`` of e2d in ``X = (es, ephi, Ks, Kphi)``: ``e2d = X.C.X / 2`` for the
    quadratic energy models (:meth:`EnergyModel.stiffness_matrix`, shape
    ``(4, 4) + shape(eta)``)."""
    return get_model(model).stiffness_matrix(t, eta)


def _part_masks():
    st = np.zeros((4, 4)); st[:2, :2] = 1
    be = np.zeros((4, 4)); be[2:, 2:] = 1
    co = 1 - st - be
    return {"stretch": st, "couple": co, "bend": be}


_MASKS = _part_masks()


def resultants(model, es, ephi, Ks, Kphi, t, eta=0.0) -> dict[str, np.ndarray]:
    """``n_s, n_phi, m_s, m_phi`` = derivatives of e2d w.r.t. ``es, ephi, Ks, Kphi``
    (eq:NsB-eq:MphiB in casshell's scaled variables: ``n = C X``), and the densities
    ``stretch, couple, bend, total``."""
    X = np.array(np.broadcast_arrays(*(np.asarray(v, float) for v in (es, ephi, Ks, Kphi))))
    C = stiffness_matrix(model, t, np.broadcast_to(np.asarray(eta, float), X.shape[1:]))
    n = np.einsum("ij...,j...->i...", C, X)
    out = dict(zip(("n_s", "n_phi", "m_s", "m_phi"), n))
    for k, m in _MASKS.items():
        out[k] = 0.5 * np.einsum("i...,ij...,j...->...", X, C * m.reshape(4, 4, *[1] * (X.ndim - 1)), X)
    out["total"] = out["stretch"] + out["couple"] + out["bend"]
    return out


def shell_resultants(model, *, es, ephi, Ks, Kphi, t, eta, f0s, f0phi, psit) -> dict:
    """The paper's resultants eq:NMB (``N_s, N_phi, M_s, M_phi``) and the transverse shear
    tension ``T = -N_s tan psit``, from the strains, in casshell's scaled variables."""
    n = resultants(model, es, ephi, Ks, Kphi, t, eta)
    fs = f0s * (1 + np.asarray(es, float))
    fphi = f0phi * (1 + np.asarray(ephi, float))
    Ns = n["n_s"] / (fphi * f0s)
    return {"N_s": Ns, "N_phi": n["n_phi"] / (fs * f0phi),
            "M_s": n["m_s"] / (fphi * f0s**2 * f0phi),
            "M_phi": n["m_phi"] / (fs * f0s * f0phi**2), "T": -Ns * np.tan(psit)}
