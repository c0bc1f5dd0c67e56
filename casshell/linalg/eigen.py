"""The smallest eigenvalues of a sparse symmetric pencil on the complement of a few
directions, without a dense eigensolver.

For a symmetric ``H``, a symmetric positive definite ``M`` (n x n) and ``B`` (n x p, full
column rank), the problem is H v = lambda M v restricted to the vectors with B^T v = 0:
Z^T H Z y = lambda Z^T M Z y for a basis Z of the null space of B^T.  With B = M R this
is the M-orthogonal complement of the columns of R (the rigid motions of a shell, say).
Nothing is projected explicitly: everything goes through the bordered matrix

    K(sigma) = [[H - sigma M, B], [B^T, 0]],

which is as sparse as H when p is small.

* Inertia (Sylvester's law with Gould's theorem): the number of eigenvalues of the
  restricted pencil below sigma is neig(K(sigma)) - p, from one sparse LDL^T
  factorisation (:class:`casshell.linalg.inertia.Inertia`); at sigma = 0 it counts the
  negative eigenvalues with no threshold.
* Eigenvalues: shift-invert Lanczos (ARPACK through ``scipy.sparse.linalg.eigsh``) with
  the operator x -> the first n entries of K(sigma)^-1 [x; 0] = Z (Z^T (H - sigma M) Z)^-1
  Z^T x, whose eigenvalues are 1 / (lambda - sigma) on the complement and 0 on the
  directions left out.  The k eigenvalues nearest the shift are the k smallest when no
  eigenvalue lies below it, which the inertia decides.
* Banded pencils (``banded=True``, a shell's meridional ordering): the constraint
  eliminates p pivot unknowns, and one banded factorisation of the rest serves both the
  solves (the Woodbury formula for the rank-2p remainder) and the inertia (Haynsworth's
  formula), instead of a sparse factorisation of the bordered matrix
  (:class:`_BandedBordered`).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .banded import BandLayout, band_solve
from .inertia import Inertia

__all__ = ["bordered_matrix", "bordered_inertia", "smallest_eigenvalues"]


def _dense_border(B, n: int) -> np.ndarray:
    if B is None:
        return np.zeros((n, 0))
    return B.toarray() if sps.issparse(B) else np.asarray(B, float).reshape(n, -1)


def _border(B, n: int) -> sps.csc_matrix:
    if B is None:
        return sps.csc_matrix((n, 0))
    if sps.issparse(B):
        return sps.csc_matrix(B)
    return sps.csc_matrix(np.asarray(B, float).reshape(n, -1))


def bordered_matrix(H, B=None, sigma: float = 0.0, M=None) -> sps.csc_matrix:
    """The bordered matrix [[H - sigma M, B], [B^T, 0]] (CSC, indices sorted).

    Parameters
    ----------
    H : sparse matrix (n, n)
        Symmetric.
    B : array or sparse matrix (n, p), optional
        The border (None: no border, the matrix is H - sigma M).
    sigma : float
        The shift.
    M : sparse matrix or 1-D array (n,), optional
        The metric (a diagonal as an array); None: the identity.

    Returns
    -------
    scipy.sparse.csc_matrix (n + p, n + p)
    """
    H = sps.csc_matrix(H)
    n = H.shape[0]
    A = H
    if sigma != 0.0:
        Mm = sps.identity(n, format="csc") if M is None else (
            sps.diags(np.asarray(M, float)) if not sps.issparse(M) else sps.csc_matrix(M))
        A = (H - sigma * Mm).tocsc()
    Bs = _border(B, n)
    if Bs.shape[1] == 0:
        K = A.tocsc()
    else:
        K = sps.bmat([[A, Bs], [Bs.T, None]], format="csc")
    K.sort_indices()
    return K


def bordered_inertia(H, B=None, sigma: float = 0.0, M=None, banded: bool = False) -> int:
    """The number of eigenvalues below ``sigma`` of H v = lambda M v on the null space of
    B^T: the number of negative eigenvalues of the bordered matrix
    (:func:`bordered_matrix`) less the number p of columns of B (B of full column rank).

    Parameters
    ----------
    H, B, sigma, M
        As for :func:`bordered_matrix`.
    banded : bool
        H and M are banded in their given order: the count comes from a banded LDL^T
        and the Haynsworth formula (:class:`_BandedBordered`) where its pivots decide,
        else from the sparse LDL^T of the bordered matrix.

    Returns
    -------
    int
        The count; -1 if the factorisation fails (a zero pivot: sigma is an eigenvalue
        to rounding, or B is rank deficient).
    """
    if banded:
        fac = _banded(H, B, sigma, M)
        neg = -1 if fac is None else fac.negative()
        if neg >= 0:
            return neg
    K = bordered_matrix(H, B, sigma, M)
    p = K.shape[0] - sps.csc_matrix(H).shape[0]
    inertia = _inertia(K)
    return -1 if inertia is None else inertia.negative(K.data, p)


_PATTERNS: dict = {}  # (shape, pattern digest) -> Inertia: the symbolic factorisation


def _inertia(K: sps.csc_matrix) -> Inertia | None:
    """The LDL^T of K's pattern, its symbolic factorisation done once per pattern (the
    few most recent kept); None if it fails."""
    import hashlib

    key = (K.shape, hashlib.sha1(K.indptr.tobytes() + K.indices.tobytes()).hexdigest())
    if key not in _PATTERNS:
        try:
            inertia = Inertia(K.indices, K.indptr, K.shape)
        except RuntimeError:
            return None
        if len(_PATTERNS) >= 32:
            _PATTERNS.pop(next(iter(_PATTERNS)))
        _PATTERNS[key] = inertia
    return _PATTERNS[key]


def _solver(H, B, sigma: float, M):
    """x -> (K(sigma)^-1 [x; 0])[:n] with K(sigma) factorised once (SuperLU); None if
    K(sigma) is singular."""
    n = H.shape[0]
    K = bordered_matrix(H, B, sigma, M)
    p = K.shape[0] - n
    try:
        lu = spla.splu(K)
    except RuntimeError:
        return None
    pad = np.zeros(p)
    return lambda x: lu.solve(np.concatenate([np.ravel(x), pad]))[:n]


class _BandedBordered:
    """K(sigma) for an H (and M) banded in their given order, without factorising the
    bordered matrix: the constraint B^T x = 0 eliminates p pivot unknowns P (QR with
    column pivoting of B^T), x_P = -G x_F with G = B_P^-T B_F^T, so that
    Z = [I; -G] spans the null space of B^T and, with A = H - sigma M,
    Z^T A Z = A_FF + U C U^T, U = [G^T, A_FP], C = [[A_PP, -I], [-I, 0]]: a rank-2p change
    of the banded A_FF (nonsingular where the pivots fix the directions left out).

    * ``solve``: (K^-1 [b; 0])[:n] = Z (Z^T A Z)^-1 Z^T b by one banded factorisation
      of A_FF (LAPACK's Cholesky where it is positive definite, else the LU of
      :class:`casshell.linalg.banded.BandLayout`) and the Woodbury formula.
    * ``negative``: the inertia of Z^T A Z by Haynsworth's formula on
      [[A_FF, U], [U^T, -C^-1]]: neig(A_FF) + neig(-S) - p with S = C^-1 + U^T A_FF^-1 U
      (2p x 2p; -C^-1 = [[0, I], [I, A_PP]] has p negative eigenvalues), neig(A_FF) zero
      where the Cholesky factorisation exists, else from the banded LDL^T without
      pivoting (-1 if a pivot is too small to decide).

    Raises LinAlgError if A_FF is singular."""

    def __init__(self, H, B, sigma: float, M):
        import scipy.linalg as sla

        A = bordered_matrix(H, None, sigma, M)
        n = A.shape[0]
        Bd = _dense_border(B, n)
        p = Bd.shape[1]
        if p:
            P = np.sort(sla.qr(Bd.T, mode="r", pivoting=True)[1][:p])
            keep = np.ones(n, bool)
            keep[P] = False
            F = np.flatnonzero(keep)
            where = np.full(n, -1)  # position among F (or, as -2 - j, as the j-th pivot)
            where[F], where[P] = np.arange(len(F)), -2 - np.arange(p)
            Ac = A.tocoo()
            r, c = where[Ac.row], where[Ac.col]
            ff = (r >= 0) & (c >= 0)
            AFF = sps.csc_matrix((Ac.data[ff], (r[ff], c[ff])), shape=(len(F),) * 2)
            AFF.sort_indices()
            AFP, APP = np.zeros((len(F), p)), np.zeros((p, p))
            fp, pp = (r >= 0) & (c < 0), (r < 0) & (c < 0)
            np.add.at(AFP, (r[fp], -2 - c[fp]), Ac.data[fp])
            np.add.at(APP, (-2 - r[pp], -2 - c[pp]), Ac.data[pp])
        else:
            P, F, AFF = np.zeros(0, int), np.arange(n), A
        self.layout, self.upper = _layout(AFF)
        self.AFF, self.chol, self.lu = AFF, self._cholesky(AFF), None
        if self.chol is None:  # indefinite: LU with partial pivoting
            self.lu = self.layout.factor(AFF.data)
        self.n, self.p, self.F, self.P = n, p, F, P
        ends = np.concatenate([[-1], P, [n]])  # F as runs between the pivots
        self.segments = [(int(a) + 1, int(b)) for a, b in zip(ends[:-1], ends[1:]) if b > a + 1]
        if p:
            self.G = np.linalg.solve(Bd[P].T, Bd[F].T)  # (p, nF)
            self.U = np.hstack([self.G.T, AFP])  # (nF, 2p)
            W = self._band_solve(self.U)
            Cinv = np.block([[np.zeros((p, p)), -np.eye(p)],
                             [-np.eye(p), -APP]])
            self.S = Cinv + self.U.T @ W
            self.Wt = W @ np.linalg.inv(self.S)  # (nF, 2p)
            if not np.all(np.isfinite(self.Wt)):
                raise np.linalg.LinAlgError("singular reduced matrix")

    def _cholesky(self, A: sps.csc_matrix):
        """LAPACK's banded Cholesky factor of A (upper band storage), None unless A is
        positive definite."""
        from scipy.linalg import lapack

        kd, where = self.layout.kl, self.upper
        ab = np.zeros((kd + 1, A.shape[0]))
        ab.ravel()[where[1]] = A.data[where[0]]
        c, info = lapack.dpbtrf(ab, lower=0)
        return c if info == 0 and np.all(np.isfinite(c)) else None

    def _band_solve(self, b: np.ndarray) -> np.ndarray:
        from scipy.linalg import lapack


        if self.chol is not None:
            return lapack.dpbtrs(self.chol, b, lower=0)[0]
        L = self.layout  # (in the given order: no permutation)
        return band_solve(self.lu.lu, self.lu.piv, L.N, L.kl, L.ku, b)

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.ravel(b)
        if not self.p:
            return self._band_solve(b)
        bP = b[self.P]
        c = np.concatenate([b[lo:hi] for lo, hi in self.segments])  # b[F]
        c -= self.G.T @ bP
        y = self._band_solve(c)
        y -= self.Wt @ (self.U.T @ y)
        x = np.empty(self.n)
        at = 0
        for lo, hi in self.segments:  # x[F] = y
            x[lo:hi] = y[at:at + hi - lo]
            at += hi - lo
        x[self.P] = -self.G @ y
        return x

    def negative(self) -> int:
        neg = 0 if self.chol is not None else self.layout.negative_pivots(self.AFF.data)
        if neg < 0 or not self.p:
            return neg
        S = 0.5 * (self.S + self.S.T)
        return neg + int(np.sum(np.linalg.eigvalsh(-S) < 0)) - self.p


_LAYOUTS: dict = {}  # (shape, pattern digest) -> _layout's (the few most recent)


def _layout(A: sps.csc_matrix):
    """(layout, upper): the band layout of A's pattern in its given order and where its
    upper triangle goes in LAPACK's upper band storage (kl + 1, n), made once per
    pattern."""
    import hashlib


    key = (A.shape, hashlib.sha1(A.indptr.tobytes() + A.indices.tobytes()).hexdigest())
    if key not in _LAYOUTS:
        if len(_LAYOUTS) >= 32:
            _LAYOUTS.pop(next(iter(_LAYOUTS)))
        layout = BandLayout(A.indices, A.indptr, np.arange(A.shape[0]), A.shape[0])
        n, kd = A.shape[0], layout.kl
        cols = np.repeat(np.arange(n), np.diff(A.indptr))
        up = A.indices <= cols
        _LAYOUTS[key] = (layout, (up, (kd + A.indices[up] - cols[up]) * n + cols[up]))
    return _LAYOUTS[key]


def _banded(H, B, sigma: float, M) -> _BandedBordered | None:
    try:
        return _BandedBordered(H, B, sigma, M)
    except np.linalg.LinAlgError:
        return None


def _diagonal(M) -> np.ndarray | None:
    """M's diagonal if M is diagonal (an array, or a sparse matrix without off-diagonal
    entries), else None."""
    if not sps.issparse(M):
        return np.asarray(M, float)
    C = sps.coo_matrix(M)
    if np.any((C.row != C.col) & (C.data != 0)):
        return None
    return np.asarray(C.diagonal(), float)


TOL = 1e-10  # ARPACK's bound on the Ritz vectors' residuals relative to their Ritz values:
#             the Ritz values of a symmetric operator are exact to its square (over the gap)


def _nearest(H, M, solve, k: int, sigma: float, ncv: int | None) -> np.ndarray:
    """The k eigenvalues nearest sigma by Lanczos on the shift-inverted operator: for a
    diagonal M in the standard form D^1/2 K(sigma)^-1 D^1/2 (its eigenvalues
    1 / (lambda - sigma)), else in ARPACK's generalised shift-invert mode; from a fixed
    starting vector (reproducible results)."""
    n = H.shape[0]
    v0 = np.random.default_rng(0).standard_normal(n)
    d = _diagonal(M)  # (M: a sparse matrix or a diagonal as an array)
    if d is not None:
        sq = np.sqrt(d)
        op = spla.LinearOperator((n, n), matvec=lambda y: sq * solve(sq * np.ravel(y)),
                                 dtype=float)
        theta = spla.eigsh(op, k, which="LM", ncv=ncv, tol=TOL, v0=v0,
                           return_eigenvectors=False)
        return np.sort(sigma + 1.0 / theta)
    op = spla.LinearOperator((n, n), matvec=solve, dtype=float)
    return np.sort(spla.eigsh(H, k, sps.csc_matrix(M), sigma=sigma, which="LM", OPinv=op,
                              ncv=ncv, tol=TOL, v0=v0, return_eigenvectors=False))


def smallest_eigenvalues(H, M=None, B=None, k: int = 6, *, negative: int | None = None,
                         sigma: float = 0.0, banded: bool = False, inertia: bool = False):
    """The ``k`` smallest eigenvalues of H v = lambda M v on the null space of B^T, by
    shift-invert Lanczos on the bordered matrix (module docstring), ascending.

    The first shift is ``sigma`` (default 0).  If the eigenvalues found there include
    every eigenvalue below it (their number is the inertia of the bordered matrix at
    ``sigma``, :func:`bordered_inertia`), they are the k smallest; otherwise the shift
    moves below the whole spectrum, by doubling its distance until the inertia counts
    no eigenvalue below it, and the Lanczos iteration runs once more there.

    Parameters
    ----------
    H : sparse matrix (n, n)
        Symmetric.
    M : sparse matrix or 1-D array (n,), optional
        Symmetric positive definite (an array: a diagonal); None: the identity.
    B : array or sparse matrix (n, p), optional
        Full column rank; None: no constraint.
    k : int
        How many eigenvalues, 1 <= k < n - p.
    negative : int, optional
        The inertia at ``sigma`` if already known (:func:`bordered_inertia`).
    sigma : float
        The first shift.
    banded : bool
        H and M are banded in their given order: then the solves are banded ones
        (:class:`_BandedBordered`) instead of SuperLU's of the bordered matrix.
    inertia : bool
        Also return the inertia at ``sigma`` (:func:`bordered_inertia`), from the same
        factorisation where it decides.

    Returns
    -------
    numpy.ndarray (k,)
        The eigenvalues; with ``inertia``, the tuple (eigenvalues, count).

    Raises
    ------
    ValueError
        For k out of range, or if no shift gives a nonsingular bordered matrix.
    scipy.sparse.linalg.ArpackError
        If the Lanczos iteration does not converge (also with a larger subspace).
    """
    H = sps.csc_matrix(H)
    n = H.shape[0]
    p = _dense_border(B, n).shape[1] if not sps.issparse(B) else B.shape[1]
    if not 1 <= k < n - p:
        raise ValueError(f"k = {k} eigenvalues of a pencil of size {n} with {p} constraints")
    Mm = np.ones(n) if M is None else (M if sps.issparse(M) else np.asarray(M, float))

    def run(shift, fac=None):
        fac = (_banded(H, B, shift, Mm) if banded else None) if fac is None else fac
        solve = _solver(H, B, shift, Mm) if fac is None else fac.solve
        if solve is None:
            return None
        try:
            return _nearest(H, Mm, solve, k, shift, None)
        except spla.ArpackNoConvergence:
            return _nearest(H, Mm, solve, k, shift, min(n, max(4 * k + 20, 40)))

    first = _banded(H, B, sigma, Mm) if banded else None
    below = -1 if negative is None else int(negative)
    if negative is None and first is not None:
        below = first.negative()
    if negative is None and below < 0:
        below = bordered_inertia(H, B, sigma, Mm)
    lam = run(sigma, first)
    if lam is not None and below >= 0 and int(np.sum(lam < sigma)) == below:
        return (lam, below) if inertia else lam
    # some eigenvalue below sigma was not found (or sigma is one): go below the spectrum
    found = lam if lam is not None else np.zeros(0)
    scale = max(float(np.max(np.abs(found - sigma))) if found.size else 0.0,
                1e-8 * float(abs(H).sum()) / max(float(abs(Mm).sum()), 1e-300), 1e-300)
    #         (a relative floor: H's entries over M's)
    dist = 2.0 * scale
    for _ in range(200):
        shift = sigma - dist
        count = bordered_inertia(H, B, shift, Mm, banded)
        if count == 0:
            lam = run(shift)
            if lam is not None:
                return (lam, below) if inertia else lam
        dist *= 4.0
    raise ValueError("no shift below the spectrum gives a nonsingular bordered matrix")
