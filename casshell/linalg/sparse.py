"""The general fallbacks every caller shares: a sparse LU (SuperLU) of any square
sparse matrix, for systems without a banded layout or where a banded factorisation
without pivoting meets a small pivot; and the eigenvalues of a small symmetric matrix
(a one-unknown system's Jacobian, the Schur complement of a handful of contact gaps),
for its inertia and its eigenvalue of smallest magnitude.  ``scipy.sparse.linalg`` is
imported on first use (start-up of the command line)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sps

__all__ = ["sparse_lu", "symmetric_eigenvalues", "symmetric_negative"]


def sparse_lu(A):
    """SuperLU of the square sparse (or dense) matrix A (``solve(b)``); RuntimeError
    where A is singular."""
    import scipy.sparse.linalg as spla

    return spla.splu(sps.csc_matrix(A))


def symmetric_eigenvalues(A) -> np.ndarray:
    """The eigenvalues, ascending, of the small symmetric matrix A (sparse or dense)."""
    return np.linalg.eigvalsh(A.toarray() if sps.issparse(A) else np.asarray(A, dtype=float))


def symmetric_negative(A) -> int:
    """The number of negative eigenvalues of the small symmetric matrix A."""
    return int(np.sum(symmetric_eigenvalues(A) < 0))
