"""The cheaper step at a fixed parameter: the banded factorisation assembled from the
cell outputs, and the predictors of a sequence of steps; each against the plain
computation."""
import numpy as np
import pytest
import scipy.sparse as sps

from casshell.continuation.core import Continuer, State, _extrapolate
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


def _states(ts, f):
    return [State(np.append(f(t), t), None, 0, 0.0) for t in ts]


def _interpolant(ts, f, mu):
    """numpy's interpolating polynomial through (ts, f(ts)) at mu, per component."""
    ys = np.array([f(t) for t in ts])
    return np.array([np.polynomial.Polynomial.fit(ts, ys[:, i], len(ts) - 1)(mu)
                     for i in range(ys.shape[1])])


def test_the_predictor_through_up_to_three_states_is_their_interpolant():
    def f(t):
        return np.array([np.exp(t), np.sin(3 * t), 1 / (1.5 - t)])
    for ts in ([0.4], [0.4, 0.3], [0.4, 0.3, 0.1], [0.4, 0.4, 0.3, 0.3, 0.1]):
        got = _extrapolate(_states(ts, f), 0.5)
        assert np.max(np.abs(got[:-1] - _interpolant(sorted(set(ts)), f, 0.5))) <= 1e-13
        if len(set(ts)) > 1:  # the parameter itself: extrapolated exactly (linear)
            assert got[-1] == pytest.approx(0.5, abs=1e-14)


def test_the_predictor_takes_the_degree_its_states_support():
    """Nine states spaced 0.1: on a smooth curve every term shrinks, and the prediction
    is the interpolant through all nine (50 times closer than the parabola); on a
    straight line and a parabola with 1e-6 noise the terms beyond the parabola do not
    shrink, and the prediction is the parabola's (100 times closer than the
    interpolant through all nine, which amplifies the noise); in any order."""
    ts, mu = 0.1 * np.arange(9)[::-1], 0.9
    rng = np.random.default_rng(0)

    def smooth(t):
        return np.array([np.exp(t), np.sin(3 * t), 1 / (1.5 - t)])
    got = _extrapolate(_states(ts, smooth), mu)[:-1]
    full, parabola = _interpolant(ts, smooth, mu), _interpolant(ts[:3], smooth, mu)
    assert np.max(np.abs(got - full)) <= 1e-12
    assert 50 * np.max(np.abs(got - smooth(mu))) < np.max(np.abs(parabola - smooth(mu)))
    noise = {t: 1e-6 * rng.standard_normal(3) for t in ts}

    def noisy(t):
        return np.array([1 + t, 2 - t, 0.5 * t * t]) + noise[t]
    exact = np.array([1 + mu, 2 - mu, 0.5 * mu * mu])
    got = _extrapolate(_states(ts, noisy), mu)[:-1]
    assert np.max(np.abs(got - _interpolant(ts[:3], noisy, mu))) <= 1e-13
    assert 100 * np.max(np.abs(got - exact)) < np.max(np.abs(_interpolant(ts, noisy, mu) - exact))
    states = _states(ts, smooth)
    shuffled = [states[i] for i in rng.permutation(len(states))]
    assert np.max(np.abs(_extrapolate(shuffled, mu) - _extrapolate(states, mu))) <= 1e-14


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


def test_fixed_steps_from_a_long_history_take_one_newton_update_to_the_same_states(volvox):
    """Steps of 0.1 in k: from the parabola through the last three states each step
    takes two Newton updates; from the polynomial through up to nine, one once five
    states are known, and the states agree to 1e-11 relative."""
    sy, cont, st0 = volvox
    long, short = [st0], [st0]
    for i in range(1, 11):
        k = 0.1 * i
        long.append(cont.fixed(long[-1], k, long[-9:-1][::-1], derivative=False))
        short.append(cont.fixed(short[-1], k, short[-3:-1][::-1], derivative=False))
        assert long[-1] is not None and short[-1] is not None
        scale = 1 + np.max(np.abs(short[-1].w))
        assert np.max(np.abs(long[-1].w - short[-1].w)) <= 1e-11 * scale
        assert abs(float(np.sum(long[-1].kkt.energies)) - float(np.sum(short[-1].kkt.energies))) \
            <= 1e-11 * abs(float(np.sum(short[-1].kkt.energies)))
    assert [s.iterations for s in short[3:]] == [2] * 8
    assert [s.iterations for s in long[5:]] == [1] * 6
