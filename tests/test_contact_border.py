"""The fast paths of the contact equations against what they replace: the Schur
complement of the contact border by the compiled banded routine (casshell.linalg.border)
against dense algebra, the contact factorisation through it against the plain one
(every column solved over the whole band), and the stability from the shell's own
inertia or a shared hard system against a fresh hard system."""
import numpy as np
import pytest
import scipy.sparse as sps

from casshell.continuation import contactfactor
from casshell.continuation.contact import ContactSystem
from casshell.discrete.contact import Gap
from casshell.linalg import border
from casshell.linalg.banded import BandLayout

from helpers import random_contact_state, sphere_contact_system

compiled = pytest.mark.skipif(not border.available(), reason="no C compiler")


def _banded_symmetric(rng, N, bw):
    """A random symmetric indefinite matrix of half-bandwidth bw in a shuffled order of
    its unknowns (keys: the band order), CSC with both triangles."""
    keys = rng.permutation(N)
    rows, cols = [], []
    for i in range(N):
        for j in range(max(0, i - bw), min(N, i + bw + 1)):
            rows.append(i)
            cols.append(j)
    rows, cols = np.array(rows), np.array(cols)
    vals = rng.standard_normal(len(rows))
    A = sps.coo_matrix((vals, (rows, cols)), shape=(N, N)).toarray()
    A = A + A.T + np.diag(rng.choice([-1.0, 1.0], N) * 3.0)
    inv = np.argsort(keys)  # band position -> unknown
    Ao = A[np.ix_(np.argsort(inv), np.argsort(inv))]  # unknown i at band position keys[i]
    M = sps.csc_matrix(Ao)
    M.sort_indices()
    return M, keys


@compiled
@pytest.mark.parametrize("seed", range(4))
def test_border_schur_is_the_dense_complement(seed):
    """C A^-1 C^T from the compiled routine equals the dense computation for rows of C
    reaching different parts of the band (unsorted, one empty), A symmetric and
    indefinite, its LU with row interchanges."""
    rng = np.random.default_rng(seed)
    N, bw, k = 120, 4, 9
    M, keys = _banded_symmetric(rng, N, bw)
    layout = BandLayout(M.indices, M.indptr, keys, N)
    lu = layout.factor(M.data)
    pos = layout.pos  # unknown -> band position
    unk = np.argsort(pos)  # band position -> unknown
    Cd = np.zeros((k, N))
    for r in range(k):
        if r == 3:
            continue  # an empty row
        lo = int(rng.integers(0, N - 10))
        width = int(rng.integers(1, 15))
        cells = rng.choice(np.arange(lo, min(N, lo + width)), size=min(4, width), replace=False)
        Cd[r, unk[cells]] = rng.standard_normal(len(cells))
    C = sps.csr_matrix(Cd)
    C.sort_indices()
    pattern = border.BorderPattern(C.indptr, C.indices, pos)
    T = border.border_schur(lu, pattern, C.data)
    ref = Cd @ np.linalg.solve(M.toarray(), Cd.T)
    assert T.shape == (k, k)
    assert np.max(np.abs(T - ref)) < 1e-11 * max(1.0, np.max(np.abs(ref)))
    assert np.array_equal(T, T.T)
    assert np.all(T[3] == 0) and np.all(T[:, 3] == 0)


@compiled
@pytest.mark.parametrize("smoothing", [None, 1e-4])
def test_contact_factor_through_the_border_routine_matches_the_plain_one(smoothing, monkeypatch):
    """The factorisation with the border's complement from the compiled routine (no
    N x k block kept) gives the plain path's complement, solves (one and many
    right-hand sides) and inertia, to rounding."""
    gaps = [Gap("self", 2, 12, 1.0), Gap("self", 3, 11, -1.0), Gap("node", 4, 13),
            Gap("wall", 8), Gap("wall", 20)]
    base, cs = sphere_contact_system(gaps, smoothing, n=24)
    rng = np.random.default_rng(3)
    w = random_contact_state(base, cs, rng)
    P = cs.evaluate(w)
    fast = cs.factor(P)
    assert fast.sparse is None and fast.Z is None  # (the compiled border path)
    monkeypatch.setattr(contactfactor, "border_schur", lambda *a: None)
    plain = cs.factor(P)
    assert plain.Z is not None
    scale = np.max(np.abs(plain.T))
    assert np.max(np.abs(fast.T - plain.T)) < 1e-12 * scale
    B = rng.standard_normal((cs.size, 3))
    ref = plain.solve(B)
    assert np.max(np.abs(fast.solve(B) - ref)) < 1e-10 * np.max(np.abs(ref))
    assert np.max(np.abs(fast.solve(B[:, 1]) - ref[:, 1])) < 1e-10 * np.max(np.abs(ref))
    if smoothing is None:
        assert fast.negative() == plain.negative()


def test_stability_from_the_shell_and_the_hard_system_as_before():
    """n_negative of a smoothed system: with no gap in contact the shell's own inertia,
    with some the hard system evaluated on the point's shell evaluation; both equal to
    the hard system of those gaps evaluated afresh (the earlier route), and the hard
    systems are shared by systems given the same dict."""
    gaps = [Gap("wall", i) for i in range(3, 12)]
    base, cs = sphere_contact_system(gaps, 1e-4, n=24)
    rng = np.random.default_rng(7)
    x0 = base.disc.initial_guess(base.nodes) * (1 + 0.001 * rng.standard_normal(base.disc.nx))
    z = np.append(base.kkt.z_from(x0, 0.01 * rng.standard_normal(base.m)), 1.05)
    for strong in ([], [1, 4, 5]):
        nu = np.full(len(gaps), 1e-9)
        nu[strong] = 10.0
        w = cs.extend(z, nu=nu)
        P = cs.evaluate(w)
        assert cs.strong(w, P) == strong
        hard = ContactSystem(base, cs.geometry, [gaps[a] for a in strong])
        ref = hard.n_negative(hard.evaluate(hard.extend(cs.base_w(w), nu=nu[strong])))
        assert ref >= 0
        assert cs.n_negative(P, w) == ref
    shared = {}
    a = ContactSystem(base, cs.geometry, gaps, smoothing=1e-4, hard=shared)
    b = ContactSystem(base, cs.geometry, gaps[:6], smoothing=1e-4, hard=shared)
    for s in (a, b):
        s.n_negative(s.evaluate(s.extend(z, nu=np.where(np.arange(s.mc) == 4, 10.0, 1e-9))),
                     s.extend(z, nu=np.where(np.arange(s.mc) == 4, 10.0, 1e-9)))
    assert list(shared) == [(gaps[4],)]


@pytest.mark.parametrize("smoothing", [None, 1e-3])
def test_contact_solve_by_columns_is_the_block_solve(smoothing):
    """ContactFactor's banded solves of a few right-hand sides, one column after the
    other, give the block solve's values (the same operations: equal to rounding), and
    the contact solve of two columns equals each column solved alone and, through the
    assembled J, solves the system to rounding."""
    gaps = [Gap("self", 2, 12, 1.0), Gap("node", 4, 13), Gap("wall", 8), Gap("wall", 20)]
    base, cs = sphere_contact_system(gaps, smoothing, n=24)
    rng = np.random.default_rng(5)
    P = cs.evaluate(random_contact_state(base, cs, rng))
    fac = cs.factor(P)
    assert fac.sparse is None
    X = rng.standard_normal((cs.N, 3))
    block = fac.hb.solve(X)
    cols = fac._band_solve(X)
    assert np.max(np.abs(cols - block)) <= 1e-13 * np.max(np.abs(block))
    B = rng.standard_normal((cs.size, 2))
    W = fac.solve(B)
    for c in range(2):
        assert np.max(np.abs(W[:, c] - fac.solve(B[:, c]))) <= 1e-13 * np.max(np.abs(W))
    J = P.J.toarray()
    assert np.max(np.abs(J @ W - B)) < 1e-9 * np.max(np.abs(B))


@pytest.mark.parametrize("smoothing", [None, 1e-4])
def test_product_from_the_parts_is_the_assembled_jacobians(smoothing):
    """ContactPoint.apply_abs (the backward errors' J v and |J| |v|, J not assembled)
    is the assembled sparse Jacobian's product, with every block present (self, node
    and wall gaps, the translation free); its scale takes the coordinates' gradient
    D = U Dl as |D| = U |Dl| (the factors the solves use), which bounds |U Dl| and
    differs from it where a zt row's two terms of one cell cancel."""
    gaps = [Gap("self", 2, 12, 1.0), Gap("self", 3, 11, -1.0), Gap("node", 4, 13),
            Gap("wall", 8), Gap("wall", 20)]
    base, cs = sphere_contact_system(gaps, smoothing, n=24)
    rng = np.random.default_rng(5)
    P = cs.evaluate(random_contact_state(base, cs, rng))
    assert cs.o == 1
    N, k = cs.N, cs.k
    rows, cols, _, _ = P.Dl.pattern
    Dl = np.zeros((k, N))
    np.add.at(Dl, (rows, cols), P.Dl.data)
    A = abs(P.J).toarray()
    UDl = contactfactor.up(np.abs(Dl))
    assert np.all(UDl >= np.abs(A[cs.sPi, :N]) - 1e-15) and not np.allclose(UDl, A[cs.sPi, :N])
    A[cs.sPi, :N], A[:N, cs.sPi] = UDl, UDl.T
    for _ in range(3):
        v = rng.standard_normal(cs.size)
        y, s = P.apply_abs(v)
        ref_y, ref_s = P.J @ v, A @ np.abs(v)
        assert np.max(np.abs(y - ref_y)) <= 1e-13 * np.max(ref_s)
        assert np.max(np.abs(s - ref_s)) <= 1e-13 * np.max(ref_s)
