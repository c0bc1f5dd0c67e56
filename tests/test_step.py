"""The cheaper step at a fixed parameter: chord updates in Newton's method, the banded
factorisation assembled from the cell outputs, the deferred Jacobian of a state, and the
cubic predictor of a sequence of steps; each against the plain computation."""
import numpy as np
import pytest
import scipy.sparse as sps

from casshell.continuation.core import Continuer
from casshell.continuation.system import ShellSystem
from casshell.discrete.kkt import KKTPoint
from casshell.linalg.banded import BandLayout, compiled_available
from casshell.problem.models import get_model
from casshell.problem.scenes import get_scene
from casshell.solvers.newton import newton


def _cubic_system(n=40, seed=3):
    """F(w) = A w + 0.1 w^3 - b: a dense, well-conditioned nonlinear test system."""
    rng = np.random.default_rng(seed)
    A = np.eye(n) * 4 + rng.standard_normal((n, n)) * 0.3
    b = rng.standard_normal(n)
    counts = {"linearise": 0, "residual": 0}

    def F(w):
        return A @ w + 0.1 * w**3 - b

    def linearise(w):
        counts["linearise"] += 1
        J = A + np.diag(0.3 * w**2)
        return F(w), lambda rhs: np.linalg.solve(J, rhs)

    def residual(w):
        counts["residual"] += 1
        return F(w)

    return F, linearise, residual, counts


def test_chord_updates_reach_the_same_root_with_fewer_jacobians():
    F, linearise, residual, counts = _cubic_system()
    w_ref = newton(np.zeros(40), linearise, 20)[0]  # plain Newton to convergence
    start = w_ref + 1e-5 * np.random.default_rng(0).standard_normal(40)
    checked = []

    def confirm(w):
        checked.append(float(np.max(np.abs(F(w)))))
        return checked[-1] <= 1e-10

    counts.update(linearise=0, residual=0)
    plain = newton(start, linearise, 10, confirm=confirm)
    n_plain = counts["linearise"]
    counts.update(linearise=0, residual=0)
    chord = newton(start, linearise, 10, confirm=confirm, residual=residual)
    assert plain is not None and chord is not None
    assert np.max(np.abs(chord[0] - w_ref)) <= 1e-12 * (1 + np.max(np.abs(w_ref)))
    assert np.max(np.abs(chord[0] - plain[0])) <= 1e-12 * (1 + np.max(np.abs(w_ref)))
    assert counts["linearise"] == 1 < n_plain  # one Jacobian, then a chord update
    assert chord[1] == plain[1]  # counted as Newton counts its iterations
    assert counts["residual"] >= 1


def test_a_chord_that_does_not_contract_falls_back_to_newton():
    F, linearise, residual, counts = _cubic_system()
    w_ref = newton(np.zeros(40), linearise, 20)[0]

    def bad_residual(w):  # a residual that the last factorisation cannot reduce
        return 1e3 * F(w)

    out = newton(w_ref + 1e-3, linearise, 12,
                 confirm=lambda w: float(np.max(np.abs(F(w)))) <= 1e-10, residual=bad_residual)
    assert out is not None
    assert np.max(np.abs(out[0] - w_ref)) <= 1e-10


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


def test_deferred_point_evaluates_once_on_first_use():
    calls = []

    class Special(KKTPoint):
        @property
        def J(self):
            return "own J"

    def evaluate():
        calls.append(1)
        return Special(np.arange(3.0))

    P = KKTPoint.deferred(evaluate)
    assert not calls
    assert P.J == "own J" and isinstance(P, Special)
    assert np.array_equal(P.F, np.arange(3.0)) and len(calls) == 1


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
    # the same equilibrium by Newton from the previous state, without predictor or chord
    ref = cont.fixed(states[-2], 1.0)  # bordered Newton with dF/dmu
    assert np.max(np.abs(last.w - ref.w)) <= 1e-10 * (1 + np.max(np.abs(ref.w)))
    # the state's Jacobian (deferred or the last Newton one) gives the stability at it
    assert sy.negative(last) == sy.kkt.negative_curvature(sy.evaluate(last.w, False)) == 0
    assert sy.min_eig(last) == pytest.approx(
        sy.min_eig(cont.full(type(last)(last.w.copy(), last.kkt, 0, 0.0))), rel=1e-9)
