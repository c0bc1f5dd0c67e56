"""The cheaper step at a fixed parameter: the banded factorisation assembled from the
cell outputs, and the predictors of a sequence of steps; each against the plain
computation."""
import numpy as np
import pytest
import scipy.sparse as sps

from casshell.continuation.core import Continuer
from casshell.continuation.system import ShellSystem
from casshell.linalg.banded import BandLayout, compiled_available
from casshell.problem.models import get_model
from casshell.problem.scenes import get_scene


def _banded(n, kl, seed):
    rng = np.random.default_rng(seed)
    A = np.zeros((n, n))
    for d in range(-kl, kl + 1):
        A += np.diag(rng.standard_normal(n - abs(d)), d)
    A += np.eye(n) * 0.5
    perm = rng.permutation(n)
    B = A[np.ix_(perm, perm)]  # a banded matrix scrambled: banded in the order of keys
    return B, perm.astype(np.int64)  # unknown i of B is unknown perm[i] of A


@pytest.mark.parametrize("n,kl", [(60, 5), (9, 5), (50, 3)])
def test_banded_solve_and_assembled_factor_against_dense(n, kl):
    B, keys = _banded(n, kl, seed=n + kl)
    S = sps.csc_matrix(B)
    layout = BandLayout(S.indices, S.indptr, keys, n)
    assert layout.kl == kl
    b = np.random.default_rng(1).standard_normal(n)
    x = layout.factor(S.data).solve(b)
    assert np.max(np.abs(x - np.linalg.solve(B, b))) <= 1e-10 * np.max(np.abs(x))
    X = layout.factor(S.data).solve(np.stack([b, -2 * b], axis=1))  # several at once
    assert np.array_equal(X[:, 0], x) and np.allclose(X[:, 1], -2 * x, rtol=0, atol=1e-13)
    if not compiled_available():
        return
    # each nonzero as the sum of two terms, assembled straight into the band
    entries = np.concatenate([np.arange(S.nnz), np.arange(S.nnz)])
    half = 0.25 * S.data
    src = np.concatenate([half, S.data - half])
    lu = layout.factor_sum(layout.terms(entries, np.arange(2 * S.nnz)), src)
    ref = layout.factor((half + (S.data - half)))
    assert np.array_equal(lu.lu, ref.lu) and np.array_equal(lu.piv, ref.piv)


@pytest.fixture(scope="module")
def volvox():
    sc, md = get_scene("volvox"), get_model("classical")
    p = sc.resolve(None, k=0.0, w=0.5)
    sy = ShellSystem(sc, md, "k", p, 100)
    cont = Continuer(sy, mu_scale=2.0)
    return sy, cont, sy.start(cont, 0.0)


def test_fixed_steps_agree_with_newton_at_the_step_and_keep_the_stability(volvox):
    sy, cont, st0 = volvox
    states = [st0]
    for k in (0.2, 0.4, 0.6, 0.8, 1.0):
        states.append(cont.fixed(states[-1], k, states[-3:-1][::-1], derivative=False))
        assert states[-1] is not None
    last = states[-1]
    # the same equilibrium by Newton from the previous state, without predictor
    ref = cont.fixed(states[-2], 1.0)  # bordered Newton with dF/dmu
    assert np.max(np.abs(last.w - ref.w)) <= 1e-10 * (1 + np.max(np.abs(ref.w)))
    # the state's Jacobian (the last Newton one) gives the stability at it
    assert sy.negative(last) == sy.kkt.negative_curvature(sy.evaluate(last.w, False)) == 0
    assert sy.min_eig(last) == pytest.approx(
        sy.min_eig(cont.full(type(last)(last.w.copy(), last.kkt, 0, 0.0))), rel=1e-9)
