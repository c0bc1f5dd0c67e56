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
    br = trace("volvox", "classical", "k", 0.0, 12.0, n=200,
               params={"w": 0.3}, progress=False, contact=False)
    assert not br.folds and br.points[-1].value == 12.0
    d = br.column("d")
    assert np.all(np.diff(d) > 0) and np.max(np.diff(d)) < 0.05


def test_volvox_fold_agrees_with_minimiser_limit(s_curve):
    """Just below the first fold (on the finest mesh) the minimiser's stable branch
    exists; just above it, IPOPT warm-started from the lower branch lands on the upper
    one (a jump in d)."""
    f1 = s_curve.folds[0]
    below = casshell.solve("volvox", "classical", n=200,
                           params={"w": 0.7, "k": f1.value_mesh - 1e-4},
                           error_estimate=False, contact=False)
    assert abs(below.d_mesh - f1.d_mesh) < 0.02
    nat = trace("volvox", "classical", "k", 5.0, 7.0, n=200, params={"w": 0.7}, method="natural",
                progress=False, step=0.05, contact=False)
    assert "fold" in nat.stopped
    assert abs(nat.points[-1].value - f1.value_mesh) < 1e-4


def test_branch_save_load_roundtrip(s_curve, tmp_path):
    path = s_curve.save(tmp_path / "b.json", states=True)
    back = Branch.load(path)
    assert back.summary() == s_curve.summary()
    np.testing.assert_array_equal(back.states[3][0], s_curve.states[3][0])


def test_trace_input_errors():
    with pytest.raises(casshell.InputError, match="not a parameter"):
        trace("volvox", "classical", "kb", 0, 1, contact=False)
    with pytest.raises(casshell.InputError, match="differ"):
        trace("volvox", "classical", "k", 1, 1, contact=False)
    with pytest.raises(casshell.InputError, match="method"):
        trace("volvox", "classical", "k", 0, 1, method="magic", contact=False)


def test_large_bending_trace_stops_at_constriction():
    br = trace("volvox", "large-bending", "k", 7.5, 12.0, n=200,
               params={"w": 0.5}, progress=False, contact=False)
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


# ------------------------------------------------------------------ traces: issue of start, stop, metric
def test_trace_continued_from_its_own_point_reproduces_the_rest(tmp_path):
    """From a point before the first fold (in memory and from the saved file) the trace
    reproduces the rest of the branch: both folds and the end point to 1e-10."""
    br = trace("volvox", "classical", "k", 0.0, 12.0, n=200,
               params={"w": 0.8}, progress=False, contact=False)
    i = br.folds[0].after // 2
    again = trace(start_from=br, index=i, param="k", stop=12.0, progress=False, contact=False)
    path = br.save(tmp_path / "b.json", states=True)
    again_file = trace(start_from=path, index=i, param="k", stop=12.0, progress=False, contact=False)
    for other in (again, again_file):
        assert other.points[0].value == br.points[i].value
        assert len(other.folds) == 2
        for a, b in zip(br.folds, other.folds):
            assert abs(a.value - b.value) < 1e-10 and abs(a.d - b.d) < 1e-10
        assert abs(br.points[-1].d - other.points[-1].d) < 1e-10
        assert abs(br.points[-1].energy - other.points[-1].energy) < 1e-10 * br.points[-1].energy


def test_backward_trace_and_another_parameter_from_a_solution():
    """Either direction, any parameter: from a solve at (k=5, w=0.8) back to k = 0
    and in the thickness down to t = 0.12 (where the direct solves agree: the trace runs
    on the solution's meshes, which these parameters do not move)."""
    sol = casshell.solve("volvox", "classical", n=200, params={"k": 5.0, "w": 0.8}, contact=False)
    back = trace(start_from=sol, param="k", stop=0.0, progress=False, contact=False)
    assert back.complete and back.points[-1].value == 0.0 and back.points[0].value == 5.0
    direct = casshell.solve("volvox", "classical", n=200,
                            params={"k": 0.0, "w": 0.8}, contact=False)
    assert back.points[-1].d == pytest.approx(direct.d, rel=1e-10)
    in_t = trace(start_from=sol, param="t", stop=0.12, progress=False, contact=False)
    assert in_t.complete and in_t.param == "t" and in_t.points[-1].value == 0.12
    direct = casshell.solve("volvox", "classical", n=200,
                            params={"k": 5.0, "w": 0.8, "t": 0.12}, contact=False)
    assert in_t.points[-1].d == pytest.approx(direct.d, rel=1e-10)


def test_events_stop_a_trace_with_their_reason():
    from casshell.continuation import events

    kw = dict(n=200, params={"w": 0.8}, progress=False, levels=1, contact=False)
    at_d = trace("volvox", "classical", "k", 0.0, 12.0, stop_when=[events.d_reaches(1.0)], **kw)
    assert not at_d.complete and "d reached 1" in at_d.stopped
    assert (at_d.points[-2].d - 1.0) * (at_d.points[-1].d - 1.0) <= 0
    one = trace("volvox", "classical", "k", 0.0, 12.0, stop_when=[events.after_folds(1)], **kw)
    assert len(one.folds) == 1 and not one.complete
    touch = trace("volvox", "classical", "k", 0.0, 12.0, stop_when=[events.self_intersects()], **kw)
    assert touch.points[-1].self_intersects or touch.points[-1].interpenetrates
    assert not any(p.self_intersects or p.interpenetrates for p in touch.points[:-1])
    eta = trace("volvox", "large-bending", "k", 0.0, 12.0, n=200, params={"w": 0.5}, progress=False,
                levels=1, stop_when=[events.eta_reaches(0.9)], contact=False)
    assert "max|eta|" in eta.stopped and not eta.complete
    sc = eta.scene
    last = {**eta.params, "k": eta.points[-1].value}
    prev = {**eta.params, "k": eta.points[-2].value}
    assert np.max(np.abs(sc.eta(sc.sample(last), last))) >= 0.9 > np.max(np.abs(sc.eta(sc.sample(prev), prev)))
    full = trace("volvox", "classical", "k", 0.0, 2.0, n=200, progress=False, levels=1, contact=False)
    assert full.complete


def test_trace_cli_exits_1_when_it_stops_early(tmp_path, capsys):
    from casshell.app.cli import main

    out = tmp_path / "t.json"
    rc = main(["trace", "volvox", "--model", "classical", "--set", "w=0.8", "--n", "200",
               "--stop-at-d", "1.0", "--out", str(out), "--json"])
    assert rc == 1 and "stopped before k = 12" in capsys.readouterr().err
    rc = main(["trace", "-", "--from", str(out), "--index", "3", "--stop", "0", "--json"])
    assert rc == 0
    rc = main(["trace", "volvox", "--model", "large-bending", "--set", "w=0.5", "--n", "200",
               "--levels", "1", "--json"])
    assert rc == 0  # ended at the constriction limit: complete


def test_smallest_eigenvalue_converges_with_n_and_vanishes_at_folds():
    """In the L2 metric of the surface the smallest eigenvalue of the reduced Hessian is
    a property of the shell, not of the mesh: second-order convergence in n; it goes
    to zero at the folds (computed beside them by default)."""
    vals = []
    for n in (100, 200, 400):
        br = trace("volvox", "classical", "k", 0.0, 3.0, n=n, params={"w": 0.8}, progress=False,
                   levels=1, eigenvalues=True, step=0.05, contact=False)
        vals.append(br.points[-1].min_eig)
    e1, e2 = abs(vals[0] - vals[1]), abs(vals[1] - vals[2])
    assert 2.5 < e1 / e2 < 6 and abs(vals[2] - 0.3) < 0.1
    br = trace("volvox", "classical", "k", 0.0, 12.0, n=200,
               params={"w": 0.8}, progress=False, levels=1, contact=False)
    for f in br.folds:
        near = [br.points[f.after - 1].min_eig, br.points[f.after].min_eig]
        assert all(np.isfinite(near)) and max(abs(v) for v in near) < 0.1 * vals[1]
        assert abs(f.min_eig) < 1e-4 * vals[1]  # at the fold itself
    assert np.isnan(br.points[1].min_eig)  # not asked for away from the folds


def test_toy_smallest_eigenvalue_tends_to_zero_at_the_analytic_fold():
    """The toy S-curve's reduced Hessian is (3x^2 - 1)/2 (basis (1, 1)/sqrt 2): with the
    mass diag(1/2, 1/2), the eigenvalue is 3x^2 - 1, zero at the folds x = -+1/sqrt 3."""
    from casshell.linalg.inertia import smallest_reduced_eigenvalue

    sys, fol = _toy_trace()
    for st in fol.states:
        a = st.w[0]
        lam = smallest_reduced_eigenvalue(st.kkt.J, 2, mass=np.array([0.5, 0.5]))
        assert lam == pytest.approx(3 * a * a - 1, abs=1e-8)
    for f in fol.folds:
        lam = smallest_reduced_eigenvalue(f.state.kkt.J, 2, mass=np.array([0.5, 0.5]))
        assert abs(lam) < 1e-6
