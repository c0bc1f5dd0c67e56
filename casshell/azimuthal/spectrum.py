"""The spectrum of one azimuthal mode: the smallest eigenvalues of the second variation
in the L2 metric on the complement of the mode's rigid motions.

The rigid motions R are known in closed form (:func:`casshell.azimuthal.system.rigid_motions`),
so they are removed exactly, by the bordered matrix [[H - sigma M, M R], [R^T M, 0]]
(:mod:`casshell.linalg.eigen`), rather than told apart from soft elastic modes by a
threshold: the number of negative eigenvalues is its inertia at sigma = 0 less the
number of rigid motions, and the smallest eigenvalues come from shift-invert Lanczos
with its sparse factorisation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from ..errors import SolverError
from ..linalg.eigen import smallest_eigenvalues
from ..results.jsonio import _int, _num
from .density import general_density, reference_node_function
from .system import ModeSystem, rigid_motions

__all__ = ["ModeSpectrum", "mode_spectrum"]


@dataclass
class ModeSpectrum:
    """The spectrum of one mode m in the L2 metric with its rigid motions removed
    exactly: ``eigenvalues``, the smallest eigenvalues on the complement (in the L2
    metric) of the rigid motions; ``n_negative``, the number of negative ones (the
    inertia of the bordered matrix, no threshold); ``rigid``, the rigid motions'
    Rayleigh quotients of the discrete energy (:meth:`ModeSystem.form`: zero where the
    discretisation is invariant) and ``rigid_assembled`` those of the assembled
    Hessian (zero to its rounding, eps |H|); ``smallest_elastic``, the smallest
    eigenvalue on the complement (negative where the mode is unstable)."""

    m: int
    eigenvalues: np.ndarray
    n_negative: int
    rigid: dict
    rigid_assembled: dict
    smallest_elastic: float

    def to_dict(self) -> dict:
        return {"m": self.m, "eigenvalues": [float(v) for v in self.eigenvalues],
                "n_negative": self.n_negative, "rigid": dict(self.rigid),
                "rigid_assembled": dict(self.rigid_assembled),
                "smallest_elastic": self.smallest_elastic}

    @classmethod
    def from_dict(cls, data: dict) -> "ModeSpectrum":
        """A spectrum written by :meth:`to_dict`, every field checked."""
        def bars(d):
            if not isinstance(d, dict):
                raise TypeError(f"rigid must be an object, not {type(d).__name__}")
            return {str(k): _num(v) for k, v in d.items()}
        return cls(m=_int(data["m"], "m", 0),
                   eigenvalues=np.asarray([_num(v) for v in data["eigenvalues"]], dtype=float),
                   n_negative=_int(data["n_negative"], "n_negative", -1),
                   rigid=bars(data["rigid"]), rigid_assembled=bars(data["rigid_assembled"]),
                   smallest_elastic=_num(data["smallest_elastic"]))


def _pencil(ms: ModeSystem, m: int):
    """(Hr, Mr, T, Hl, motions, B): mode m's pencil on the free amplitudes (the pole
    conditions eliminated; the mass diagonal), the reduction T, the weighted local
    Hessians, the rigid motions and the border M R (its columns of unit length; every
    rigid motion meets the pole conditions)."""
    Hr, mr, Hl = ms.pencil(m)
    T = ms.reduction(m)
    motions = rigid_motions(ms, m)
    if motions:
        TT = (T.T @ T).diagonal()
        R = np.stack([(T.T @ q) / TT for q in motions.values()], 1)
        B = mr[:, None] * R
        B /= np.linalg.norm(B, axis=0)
    else:
        B = np.zeros((Hr.shape[0], 0))
    return Hr, sps.diags(mr).tocsc(), T, Hl, motions, B


def mode_spectrum(ms: ModeSystem, m: int, k: int = 8) -> ModeSpectrum:
    """The k smallest eigenvalues of mode m on the L2 complement of its rigid motions
    R (module docstring): shift-invert Lanczos with solves of the bordered matrix
    [[H - sigma M, M R], [R^T M, 0]], its shift below the spectrum as the inertia
    decides (:func:`casshell.linalg.eigen.smallest_eigenvalues`).  ``n_negative`` is
    the inertia of [[H, M R], [R^T M, 0]] (sparse LDL^T) less the number of rigid
    motions: the negative eigenvalues on the complement, with no threshold."""
    Hr, Mr, T, Hl, motions, B = _pencil(ms, m)
    mass = ms.mass(m)
    rigid, rigid_assembled = {}, {}
    for name, q in motions.items():
        mq = float(q @ (mass * q))
        rigid[name] = ms.form(m, q) / mq
        dq = q[ms._idx]  # (N-2, 9): each stencil's amplitudes
        rigid_assembled[name] = float(np.einsum("na,nab,nb->", dq, Hl, dq)) / mq
    nf, nr = Hr.shape[0], B.shape[1]
    kk = min(max(k, 2), nf - nr - 2)
    try:
        lam, n_neg = smallest_eigenvalues(Hr, Mr.diagonal(), B, kk, banded=True, inertia=True)
    except (spla.ArpackError, ValueError) as exc:

        raise SolverError(f"mode m = {m}: its smallest eigenvalues were not found "
                          f"({' '.join(str(exc).split())[:200]})") from None
    return ModeSpectrum(m, lam[:k], int(n_neg), rigid, rigid_assembled, float(lam[0]))


_REFERENCES: dict = {}  # model -> its reference node function (tests only)


def _dense_reference(ms: ModeSystem, m: int, k: int = 8) -> tuple[np.ndarray, int]:
    """(eigenvalues, n_negative) of mode m by the direct route, for tests on small
    meshes: the Hessian sampled in phi (:func:`casshell.azimuthal.density.reference_node_function`,
    interpreted), a dense generalised eigensolver on an orthonormal basis of the
    complement, refined by shift-invert Lanczos just below its smallest value, and the
    inertia counted from the dense eigenvalues of the complement at zero."""
    import math

    import scipy.linalg as sla
    import scipy.sparse.linalg as spla


    key = (ms.model.name, id(ms.model))
    if key not in _REFERENCES:
        _REFERENCES[key] = (ms.model, reference_node_function(general_density(ms.model), "ref"))
    f = _REFERENCES[key][1].map(ms.N - 2)
    i = np.arange(1, ms.N - 1)
    base = np.stack([ms.r[i - 1], ms.z[i - 1], ms.r[i], ms.z[i], ms.r[i + 1], ms.z[i + 1]], 0)
    nphi = 2 * m + 4
    Hloc = np.zeros((81, ms.N - 2))
    for j in range(nphi):
        out = f(np.zeros((9, ms.N - 2)), base, ms.sk.T, ms.c2.T, ms.intr[i].T, ms.r0[i][None, :],
                ms.t, 2 * math.pi * j / nphi, m, 1.0 if m == 0 else 0.0)
        Hloc += np.asarray(out[2]).reshape(81, -1, order="F")
    Hloc *= 2 * math.pi / nphi * ms.quad[1:-1][None, :]
    idx = 3 * (i[:, None] - 1) + np.arange(9)[None, :]
    H = sps.csr_matrix((Hloc.T.ravel(), (np.repeat(idx, 9, axis=1).ravel(),
                                          np.tile(idx, (1, 9)).ravel())), shape=(3 * ms.N,) * 2)
    _, Mr, T, _, _, B = _pencil(ms, m)
    Hr = (T.T @ H @ T).toarray()
    Hr = 0.5 * (Hr + Hr.T)
    Md = Mr.toarray()
    Z = sla.null_space(B.T) if B.shape[1] else np.eye(Hr.shape[0])
    lam_all = sla.eigh(Z.T @ Hr @ Z, Z.T @ Md @ Z, eigvals_only=True)
    kk = min(max(k, 2), Hr.shape[0] - B.shape[1] - 2)
    span = float(np.max(np.abs(lam_all[:kk]))) or 1.0
    sigma = float(lam_all[0]) - 1e-2 * span
    K = sps.bmat([[sps.csc_matrix(Hr - sigma * Md), sps.csc_matrix(B)],
                  [sps.csc_matrix(B.T), None]], format="csc")
    lu = spla.splu(K)
    nf, nr = Hr.shape[0], B.shape[1]
    op = spla.LinearOperator((nf, nf), dtype=float, matvec=lambda x: lu.solve(
        np.concatenate([np.ravel(x), np.zeros(nr)]))[:nf])
    lam = np.sort(spla.eigsh(sps.csc_matrix(Hr), kk, sps.csc_matrix(Md), sigma=sigma, which="LM",
                             OPinv=op, return_eigenvectors=False))
    return lam[:k], int(np.sum(lam_all < 0))
