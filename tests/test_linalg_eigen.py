"""casshell.linalg.eigen against dense eigenvalues on small random bordered pencils."""
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sps

from casshell.linalg.eigen import bordered_inertia, bordered_matrix, smallest_eigenvalues


def _banded(rng, n, bw, shift=0.0):
    """A random symmetric banded matrix (half bandwidth bw) plus shift I."""
    A = np.zeros((n, n))
    for d in range(bw + 1):
        v = rng.standard_normal(n - d)
        A += np.diag(v, d) + (np.diag(v, -d) if d else 0)
    return A + shift * np.eye(n)


def _complement(H, M, B):
    """The dense eigenvalues of H v = lambda M v on the null space of B^T."""
    Z = sla.null_space(B.T) if B is not None and B.shape[1] else np.eye(H.shape[0])
    return sla.eigh(Z.T @ H @ Z, Z.T @ M @ Z, eigvals_only=True)


def _case(seed, n=60, p=2, rigid=False, shift=0.0, low=-0.5):
    """(H, M diagonal, B): a random banded H; with ``rigid`` H = D^T K D with D the
    second difference and K a random diagonal of either sign (banded, indefinite, its
    null space exactly R = (1, x) for integer x), and B = M R, as for a shell's rigid
    motions."""
    rng = np.random.default_rng(seed)
    mass = rng.uniform(0.5, 2.0, n)
    if rigid:
        D = np.diff(np.eye(n), 2, axis=0)
        H = D.T @ np.diag(rng.uniform(low, 2.0, n - 2) + shift) @ D
        R = np.stack([np.ones(n), np.arange(n, dtype=float)][:p], 1)
        return H, mass, mass[:, None] * R
    H = _banded(rng, n, 4, shift)
    B = rng.standard_normal((n, p)) if p else None
    return H, mass, B


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("p", [0, 1, 2])
@pytest.mark.parametrize("banded", [False, True])
def test_the_inertia_counts_the_complements_eigenvalues_below_the_shift(seed, p, banded):
    H, mass, B = _case(seed, p=p)
    lam = _complement(H, np.diag(mass), B)
    Hs = sps.csc_matrix(H)
    j = len(lam) // 2  # (shifts away from the eigenvalues)
    for sigma in (0.0, -1.0, 0.7, 0.5 * float(lam[j] + lam[j + 1]), float(lam[0]) - 0.1):
        assert bordered_inertia(Hs, B, sigma, mass, banded) == int(np.sum(lam < sigma)), sigma
    K = bordered_matrix(Hs, B, 0.3, mass).toarray()
    assert K.shape == (60 + p,) * 2 and np.allclose(K, K.T)
    assert np.allclose(K[:60, :60], H - 0.3 * np.diag(mass))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("banded", [False, True])
def test_the_smallest_eigenvalues_are_the_dense_ones(seed, banded):
    """Indefinite pencils (a few negative eigenvalues, some far below zero, which the
    first shift's Lanczos run misses), with and without a border."""
    for p in (0, 2):
        H, mass, B = _case(seed, p=p, shift=1.5)
        H[0, 0] -= 40.0  # an eigenvalue far below the others
        lam = _complement(H, np.diag(mass), B)
        assert lam[0] < -10 and np.sum(lam < 0) >= 1
        got = smallest_eigenvalues(sps.csc_matrix(H), mass, B, 6, banded=banded)
        assert np.allclose(got, lam[:6], rtol=1e-10, atol=1e-12), (got, lam[:6])


@pytest.mark.parametrize("banded", [False, True])
def test_rigid_null_spaces_are_removed_exactly(banded):
    """H singular on R (the rigid motions), B = M R: the complement's spectrum, with
    the shift at zero (where the unbordered matrix is singular)."""
    for seed in range(3):
        H, mass, B = _case(seed, p=2, rigid=True)
        assert np.max(np.abs(H @ (B / mass[:, None]))) < 1e-12 * np.max(np.abs(H))
        lam = _complement(H, np.diag(mass), B)
        assert np.sum(lam < 0) >= 1
        Hs = sps.csc_matrix(H)
        neg = bordered_inertia(Hs, B, 0.0, mass, banded)
        assert neg == int(np.sum(lam < 0))
        got = smallest_eigenvalues(Hs, mass, B, 5, negative=neg, banded=banded)
        assert np.allclose(got, lam[:5], rtol=1e-9, atol=1e-11), (got, lam[:5])


def test_a_general_metric_and_the_identity():
    rng = np.random.default_rng(7)
    H = _banded(rng, 50, 3, 2.0)
    C = _banded(rng, 50, 1, 0.0) * 0.05
    M = np.eye(50) + C @ C.T  # not diagonal: ARPACK's generalised mode
    B = rng.standard_normal((50, 1))
    lam = _complement(H, M, B)
    got = smallest_eigenvalues(sps.csc_matrix(H), sps.csc_matrix(M), B, 4)
    assert np.allclose(got, lam[:4], rtol=1e-10)
    lam = _complement(H, np.eye(50), None)
    assert np.allclose(smallest_eigenvalues(sps.csc_matrix(H), None, None, 3), lam[:3], rtol=1e-10)


def test_bad_sizes_are_refused():
    H = sps.identity(10, format="csc")
    with pytest.raises(ValueError, match="eigenvalues"):
        smallest_eigenvalues(H, None, np.ones((10, 2)), 8)
    with pytest.raises(ValueError, match="eigenvalues"):
        smallest_eigenvalues(H, None, None, 0)


def test_the_banded_inertia_decides_where_its_pivots_do():
    """The banded route's count (LDL^T of the banded block, Haynsworth's formula for
    the border) is its own, not the sparse LDL^T's: both agree with the dense count on
    an indefinite pencil with a border."""
    from casshell.linalg.eigen import _banded

    H, mass, B = _case(11, p=2, shift=0.5)
    lam = _complement(H, np.diag(mass), B)
    fac = _banded(sps.csc_matrix(H), B, 0.2, mass)
    assert fac is not None and fac.negative() == int(np.sum(lam < 0.2))


@pytest.mark.parametrize("banded", [False, True])
def test_a_positive_semidefinite_pencil_with_its_null_space_bordered(banded):
    """H = D^T K D with K > 0: positive definite on the complement of its null space
    (the banded route's Cholesky factorisation), no negative eigenvalue."""
    for seed in range(3):
        H, mass, B = _case(seed, p=2, rigid=True, low=0.5)
        lam = _complement(H, np.diag(mass), B)
        assert lam[0] > 0
        got, neg = smallest_eigenvalues(sps.csc_matrix(H), mass, B, 5, banded=banded,
                                        inertia=True)
        assert neg == 0 and np.allclose(got, lam[:5], rtol=1e-9), (got, lam[:5])


def test_the_shared_fallbacks_against_dense_algebra():
    """linalg.sparse: SuperLU solves and the small symmetric inertia, against numpy on a
    random symmetric indefinite matrix (seeded)."""
    import scipy.sparse as sps

    from casshell.linalg.sparse import sparse_lu, symmetric_eigenvalues, symmetric_negative

    rng = np.random.default_rng(7)
    A = rng.normal(size=(40, 40))
    A = A + A.T
    b = rng.normal(size=40)
    x = sparse_lu(sps.csr_matrix(A)).solve(b)
    np.testing.assert_allclose(A @ x, b, rtol=0, atol=1e-10 * np.abs(b).max() * 40)
    ev = np.linalg.eigvalsh(A)
    np.testing.assert_allclose(symmetric_eigenvalues(sps.csc_matrix(A)), ev, atol=1e-12)
    assert symmetric_negative(A) == int(np.sum(ev < 0)) and 0 < symmetric_negative(A) < 40
