"""Inertia of KKT matrices and the smallest eigenvalue of the reduced Hessian.

For a KKT matrix ``J = [[H, A^T], [A, 0]]`` with ``m`` independent constraints, the
number of negative eigenvalues of the Hessian reduced to the null space of ``A`` is
``neig(J) - m`` (Gould's inertia theorem): 0 at a stable equilibrium (a minimum), 1 at
an index-1 saddle.  The inertia comes from a sparse LDL^T factorisation (CasADi's).
scipy is loaded by the functions that take a scipy matrix, not by :class:`Inertia`
(a solve does not load it).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:  # annotations only: a solve does not load scipy
    import scipy.sparse

__all__ = ["Inertia", "reduced_inertia", "smallest_reduced_eigenvalue", "negative_modes"]


class Inertia:
    """CasADi's sparse LDL^T on a fixed CSC pattern (symbolic factorisation done once)."""

    def __init__(self, indices: np.ndarray, indptr: np.ndarray, shape: tuple[int, int]):
        self.sp = ca.Sparsity(shape[0], shape[1], np.asarray(indptr).tolist(),
                              np.asarray(indices).tolist())
        self.ldl = ca.Linsol("kkt_ldl", "ldl", self.sp)
        self.ldl.sfact(ca.DM(self.sp, 1.0))

    def negative(self, data: np.ndarray, m: int) -> int:
        """neig(J) - m for J with nonzeros ``data`` (CSC order); -1 if undetermined."""
        try:
            A = ca.DM(self.sp, data)
            self.ldl.nfact(A)
            return int(self.ldl.neig(A)) - m
        except RuntimeError:
            return -1


def reduced_inertia(J: scipy.sparse.spmatrix, m: int) -> int:
    """Number of negative eigenvalues of the reduced Hessian of the KKT matrix J
    (m constraints): neig(J) - m; -1 if undetermined."""
    import scipy.sparse as sps  # deferred (casshell._layers.DEFERRED)

    Jc = sps.csc_matrix(J)
    Jc.sort_indices()
    try:
        inertia = Inertia(Jc.indices, Jc.indptr, Jc.shape)
    except RuntimeError:
        return -1
    return inertia.negative(Jc.data, m)


def smallest_reduced_eigenvalue(J: scipy.sparse.spmatrix, nf: int, lu=None, iterations: int = 50,
                                rtol: float = 1e-10, mass: np.ndarray | None = None) -> float:
    """Eigenvalue of smallest magnitude of the reduced Hessian in the metric ``mass``
    (a positive diagonal over the first nf unknowns of J = [[H, A^T], [A, 0]]; None: the
    Euclidean metric): the smallest |lambda| of Z^T H Z v = lambda Z^T M Z v, by inverse
    iteration with KKT solves (solving J [v; y] = [M u; 0] gives
    v = Z (Z^T H Z)^-1 Z^T M u for a null-space basis Z of A) and the Rayleigh quotient
    v.H v / v.M v.  With M the discrete L2 mass of the unknowns the eigenvalue converges
    as the mesh is refined and goes to zero at a fold.  ``lu``: a factorisation of J
    with ``solve``, else SuperLU's.  Returns 0 if J is singular."""
    import scipy.sparse as sps  # deferred (casshell._layers.DEFERRED)

    if lu is None:
        import scipy.sparse.linalg as spla

        try:
            lu = spla.splu(sps.csc_matrix(J))
        except RuntimeError:
            return 0.0
    M = np.ones(nf) if mass is None else np.asarray(mass, dtype=float)
    H = sps.csr_matrix(J)[:nf, :nf]
    v = np.random.default_rng(0).standard_normal(nf)
    lam_old, lam = np.inf, 0.0
    rhs = np.zeros(J.shape[0])
    for _ in range(iterations):
        rhs[:nf] = M * v / np.sqrt(v @ (M * v))
        v = lu.solve(rhs)[:nf]
        if not np.all(np.isfinite(v)) or not np.any(v):
            return 0.0
        v /= np.sqrt(v @ (M * v))
        lam = float(v @ (H @ v))
        if abs(lam - lam_old) <= rtol * abs(lam):
            break
        lam_old = lam
    return lam


def negative_modes(J: scipy.sparse.spmatrix, nf: int, mass: np.ndarray | None = None) -> list[np.ndarray]:
    """The eigenvectors of the negative eigenvalues of the reduced Hessian of the KKT
    matrix J = [[H, A^T], [A, 0]] (first nf unknowns) in the metric ``mass``, as
    vectors of the nf unknowns, most negative first, of unit mass norm: dense, with an
    orthonormal null-space basis Z of A from its SVD (for the moderate sizes of a
    deflated search's mesh)."""
    import scipy.linalg as sla  # deferred (casshell._layers.DEFERRED)
    import scipy.sparse as sps

    Jd = sps.csr_matrix(J)
    H = Jd[:nf, :nf].toarray()
    A = Jd[nf:, :nf].toarray()
    M = np.ones(nf) if mass is None else np.asarray(mass, dtype=float)
    Z = sla.null_space(A) if A.shape[0] else np.eye(nf)
    if Z.shape[1] == 0:
        return []
    Hr = Z.T @ H @ Z
    Mr = Z.T @ (M[:, None] * Z)
    lam, Y = sla.eigh(0.5 * (Hr + Hr.T), Mr)
    out = []
    for i in np.nonzero(lam < 0)[0]:
        v = Z @ Y[:, i]
        out.append(v / np.sqrt(v @ (M * v)))
    return out
