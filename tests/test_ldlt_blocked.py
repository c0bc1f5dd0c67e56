"""The blocked banded LDL^T (casshell/linalg/ldlt.c, panels of pivots) against a plain
dense L D L^T without pivoting (a Python loop over the pivots) on seeded random
symmetric indefinite banded matrices: sizes below, at and not a multiple of the panel
(8 pivots), bandwidths 0, 1, below, at and above the panel and up to the whole matrix;
a pivot that vanishes stops both at the same place."""
import numpy as np
import pytest
import scipy.sparse as sps

from casshell.linalg import ldlt

pytestmark = pytest.mark.skipif(not ldlt.available(), reason="needs a C compiler")


def banded(rng, n, kl):
    """A random symmetric matrix of half-bandwidth exactly kl (nonzero kl-th diagonal),
    its diagonal entries of random sign and modulus above the row's other entries
    (indefinite, every leading block well conditioned)."""
    A = np.zeros((n, n))
    for k in range(1, kl + 1):
        v = rng.uniform(0.5, 1.0, n - k) * rng.choice([-1.0, 1.0], n - k)
        A += np.diag(v, -k) + np.diag(v, k)
    A += np.diag(rng.choice([-1.0, 1.0], n) * (2.0 * kl + rng.uniform(1.0, 2.0, n)))
    return A


def reference(A, tol):
    """L D L^T without pivoting, one pivot at a time: (L, D, negatives), or (k, None,
    None) where pivot k is within tol of zero relative to its row's largest entry."""
    n = len(A)
    rowmax = np.max(np.abs(A), axis=1)
    W = A.copy()
    L, D = np.eye(n), np.zeros(n)
    for k in range(n):
        d = W[k, k]
        if not abs(d) > tol * rowmax[k] or not np.isfinite(d):
            return k, None, None
        D[k] = d
        L[k + 1:, k] = W[k + 1:, k] / d
        W[k + 1:, k + 1:] -= np.outer(W[k + 1:, k], L[k + 1:, k])
    return L, D, int(np.sum(D < 0))


def layout(A, rng):
    """The SymmetricBand of A stored in a scrambled order (banded in its keys)."""
    n = len(A)
    perm = rng.permutation(n)
    S = sps.csc_matrix(A[np.ix_(perm, perm)])
    S.sort_indices()
    return ldlt.SymmetricBand(S.indices, S.indptr, perm.astype(float), n), S.data


CASES = [(n, kl) for n in (1, 2, 3, 5, 7, 8, 9, 13, 16, 17, 31, 64, 101)
         for kl in (0, 1, 2, 3, 7, 8, 9, 17, 40, n - 1) if 0 <= kl < n]


@pytest.mark.parametrize("n,kl", sorted(set(CASES)))
def test_the_blocked_factor_is_the_plain_one(n, kl):
    rng = np.random.default_rng(1000 * n + kl)
    A = banded(rng, n, kl)
    band, data = layout(A, rng)
    assert band.kl == kl
    f = band.factor(data)
    L, D, neg = reference(A, ldlt.PIVOT_TOL)
    want = np.zeros((n, kl + 1))
    for i in range(n):
        for j in range(max(0, i - kl), i):
            want[i, j - i + kl] = L[i, j]
        want[i, kl] = D[i]
    assert np.max(np.abs(f.ab - want)) <= 1e-12 * np.max(np.abs(want))
    assert f.negative == neg == int(np.sum(np.linalg.eigvalsh(A) < 0))
    b = rng.standard_normal((n, 2))
    x = np.linalg.solve(A, b)
    assert np.allclose(f.solve(b[band.pos]), x[band.pos], rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("n,kl,k", [(23, 6, 0), (23, 6, 4), (23, 6, 7), (23, 6, 8),
                                    (23, 6, 11), (23, 6, 22), (9, 2, 7), (40, 13, 17),
                                    (40, 13, 31), (6, 0, 3), (20, 10, 16)])
def test_a_vanishing_pivot_stops_the_blocked_factor_where_it_stops_the_plain_one(n, kl, k):
    """A = L D L^T with D[k] = 0 (L unit lower of half-bandwidth kl): pivot k vanishes
    (up to rounding), the first and only one that does."""
    rng = np.random.default_rng(7 * n + k)
    Lf = np.eye(n)
    for j in range(1, kl + 1):
        Lf += np.diag(rng.uniform(-1.0, 1.0, n - j), -j)
    D = rng.choice([-1.0, 1.0], n) * rng.uniform(1.0, 2.0, n)
    D[k] = 0.0
    A = Lf @ np.diag(D) @ Lf.T
    A[np.abs(np.subtract.outer(np.arange(n), np.arange(n))) > kl] = 0.0  # (rounding)
    got, _, _ = reference(A, ldlt.PIVOT_TOL)
    assert got == k
    band, data = layout(A, rng)
    with pytest.raises(ldlt.SmallPivot, match=f"^pivot {k} of {n} "):
        band.factor(data)
    assert band.negative(data) == -1
