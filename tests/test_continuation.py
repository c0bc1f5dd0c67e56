"""Continuation, folds and stability: an analytic S-curve, then the Volvox scene."""
import math

import numpy as np
import pytest

import casshell
from casshell.continuation.branch import Branch
from casshell.continuation.core import Continuer, State
from casshell.continuation.trace import trace
from casshell.linalg.inertia import reduced_inertia, smallest_reduced_eigenvalue

from helpers import ToySCurve

FOLD_MU = 2 / (3 * math.sqrt(3))
FOLD_X = 1 / math.sqrt(3)


def _toy_trace():
    sys = ToySCurve(c=2.0)
    cont = Continuer(sys)  # accepts at max|F| <= ToySCurve.tol = 1e-13
    x0 = np.roots([1, 0, -1, 1.0])  # x^3 - x - mu = 0 at mu = -1
    x0 = float(np.real(x0[np.isreal(x0)][0]))
    w0 = np.array([x0, x0, 0.0, -1.0])
    st = State(w0, sys.evaluate(w0), 0, 0.0)
    return sys, cont.follow(st, 1.0, -1.0, 1.0, step=0.05, max_step=0.2, min_step=1e-9,
                            max_points=1000, max_angle=20.0)


def test_toy_s_curve_folds_located_to_1e8():
    sys, fol = _toy_trace()
    states, folds = fol.states, fol.folds
    assert fol.reason == "reached"
    assert len(folds) == 2
    f1, f2 = folds[0].state, folds[1].state
    assert abs(f1.w[-1] - FOLD_MU) < 1e-8 and abs(f1.w[0] - (-FOLD_X)) < 1e-6
    assert abs(f2.w[-1] + FOLD_MU) < 1e-8 and abs(f2.w[0] - FOLD_X) < 1e-6
    # every state solves the analytic equilibrium equation
    for st in states:
        x, mu = st.w[0], st.w[-1]
        assert abs(x**3 - x - mu) < 1e-10 and abs(st.w[0] - st.w[1]) < 1e-12


def test_toy_s_curve_stability_from_reduced_hessian():
    sys, fol = _toy_trace()
    states, folds = fol.states, fol.folds
    i1, i2 = folds[0].after, folds[1].after
    for k, st in enumerate(states):
        x = st.w[0]
        J = st.kkt.J
        expected = (3 * x**2 - 1) / 2
        nneg = reduced_inertia(J, sys.m)
        assert nneg == (1 if i1 <= k < i2 else 0)
        assert nneg == (1 if expected < 0 else 0)
        assert abs(smallest_reduced_eigenvalue(J, sys.nf) - expected) < 1e-8
        # the full Hessian is indefinite on the stable parts too: the reduction matters
        H = J.toarray()[:2, :2]
        assert np.linalg.eigvalsh(H).min() < 0


def test_toy_tangent_parameter_component_changes_sign_at_folds():
    sys, fol = _toy_trace()
    signs = np.sign([t[-1] for t in fol.tangents])
    changes = np.flatnonzero(np.diff(signs) != 0) + 1
    assert list(changes) == [fol.folds[0].after, fol.folds[1].after]


def test_volvox_classical_s_curve_has_two_folds_and_an_unstable_middle(s_curve):
    br = s_curve
    assert br.stopped == "reached k = 12"
    assert len(br.folds) == 2
    f1, f2 = br.folds
    assert f1.value > f2.value  # S-curve: goes forward, back, forward
    assert f1.n_negative == (0, 1) and f2.n_negative == (1, 0)
    nneg = br.column("n_negative")
    assert np.all(nneg[f1.after:f2.after] == 1)
    assert np.all(nneg[:f1.after] == 0) and np.all(nneg[f2.after:] == 0)
    assert br.points[-1].value == 12.0
    assert np.max(np.abs(np.diff(br.column("d")))) < 0.1  # no jump between points


def test_single_valued_trace_ends_exactly_at_stop_without_jump():
    br = trace("volvox", "classical", "k", 0.0, 12.0, n=200, w=0.3, progress=False)
    assert not br.folds and br.points[-1].value == 12.0
    d = br.column("d")
    assert np.all(np.diff(d) > 0) and np.max(np.diff(d)) < 0.05


def test_volvox_fold_agrees_with_minimiser_limit(s_curve):
    """Just below the first fold (on the finest mesh) the minimiser's stable branch
    exists; just above it, IPOPT warm-started from the lower branch lands on the upper
    one (a jump in d)."""
    f1 = s_curve.folds[0]
    below = casshell.solve("volvox", "classical", n=200, w=0.7, k=f1.value_mesh - 1e-4,
                           error_estimate=False)
    assert abs(below.d_mesh - f1.d_mesh) < 0.02
    nat = trace("volvox", "classical", "k", 5.0, 7.0, n=200, w=0.7, method="natural",
                progress=False, step=0.05)
    assert "fold" in nat.stopped
    assert abs(nat.points[-1].value - f1.value_mesh) < 1e-4


def test_branch_save_load_roundtrip(s_curve, tmp_path):
    path = s_curve.save(tmp_path / "b.json", states=True)
    back = Branch.load(path)
    assert back.summary() == s_curve.summary()
    np.testing.assert_array_equal(back.states[3][0], s_curve.states[3][0])


def test_trace_input_errors():
    with pytest.raises(casshell.InputError, match="not a parameter"):
        trace("volvox", "classical", "kb", 0, 1)
    with pytest.raises(casshell.InputError, match="differ"):
        trace("volvox", "classical", "k", 1, 1)
    with pytest.raises(casshell.InputError, match="method"):
        trace("volvox", "classical", "k", 0, 1, method="magic")


def test_large_bending_trace_stops_at_constriction():
    br = trace("volvox", "large-bending", "k", 7.5, 12.0, n=200, w=0.5, progress=False)
    assert "constriction" in br.stopped
    k_c = 2 * 0.8**2 / 0.15
    assert abs(br.points[-1].value - k_c * (1 - 1e-3)) < 1e-6


@pytest.mark.parametrize("model", ["classical", "large-bending"])
def test_natural_steps_without_dF_dmu_reach_the_same_states(model):
    """Continuer.fixed with derivative=False (Newton at the fixed parameter, F-only
    final check) and with the bordered corrector give the same equilibria, and E from
    the check's cell energies is the post-processed E."""
    from casshell.continuation.system import ShellSystem
    from casshell.problem.scenes import get_scene
    from casshell.problem.models import get_model
    from casshell.discrete.quantities import evaluate_state

    sc, md = get_scene("volvox"), get_model(model)
    p = sc.resolve(None, k=0.0, w=0.5)
    sy = ShellSystem(sc, md, "k", p, 200)
    cont = Continuer(sy, mu_scale=4.0)
    a = b = sy.start(cont, 0.0)
    prev_a = prev_b = None
    for k in (0.5, 1.0, 1.5, 2.0):
        a, prev_a = cont.fixed(a, k, prev_a), a
        b, prev_b = cont.fixed(b, k, prev_b, derivative=False), b
        assert a is not None and b is not None
        np.testing.assert_allclose(b.w, a.w, rtol=0, atol=1e-10)
    x = sy.kkt.x_from(b.w[:-1], sy.xfix)
    q = evaluate_state(sy.disc, sy.nodes, sy.pvec(2.0), x, contact=False)
    E = 2 * math.pi * p["t"] * float(np.sum(b.kkt.energies))
    assert abs(E - q.energy) <= 1e-12 * abs(q.energy)
