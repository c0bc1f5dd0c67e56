"""Bifurcations: detected where the inertia changes without a fold (or a fold leaves it
unchanged), located, and switched at, on problems whose branches are known in closed
form and on the mirror-symmetric two-cap shell, whose symmetric branch loses stability
to an antisymmetric mode between two pitchforks."""
import numpy as np
import pytest
import scipy.sparse as sps

import casshell
from casshell.continuation.core import Continuer, SmallSystem
from casshell.errors import InputError


class _Point:
    def __init__(self, F, J, Fmu):
        self.F, self.J, self.Fmu = F, J, Fmu


class _Gradient(SmallSystem):
    """F(x; mu) = dE/dx of a one-unknown energy, J its second derivative."""

    W = np.array([1.0, 1.0])

    def evaluate(self, w, derivative=True):
        x, mu = float(w[0]), float(w[1])
        F, J, Fmu = self.parts(x, mu)
        return _Point(np.array([F]), sps.csc_matrix([[J]]), np.array([Fmu]) if derivative else None)


class Pitchfork(_Gradient):
    """E = x^4/4 - mu x^2/2: x = 0 for every mu, and x = +-sqrt(mu) from mu = 0."""

    def parts(self, x, mu):
        return x**3 - mu * x, 3 * x * x - mu, -x


class Transcritical(_Gradient):
    """E = x^3/3 - mu x^2/2: x = 0 and x = mu, crossing at mu = 0."""

    def parts(self, x, mu):
        return x * x - mu * x, 2 * x - mu, -x


class Fold(_Gradient):
    """E = x^3/3 - mu x: x = +-sqrt(mu), one curve folding at mu = 0 (no bifurcation)."""

    def parts(self, x, mu):
        return x * x - mu, 2 * x, -1.0


def _follow(system, w0, start, stop, before=None, orient=None, max_points=500):
    cont = Continuer(system)
    st = cont.solve_at(np.asarray(w0, dtype=float))
    assert st is not None
    direction = 1.0 if stop > start else -1.0
    return cont, cont.follow(st, direction, start, stop, step=0.05, max_step=0.1, min_step=1e-9,
                             max_points=max_points, max_angle=20.0, bifurcations=True,
                             before=before, orient=orient)


@pytest.mark.parametrize("system, other", [(Pitchfork(), lambda mu, s: s * np.sqrt(mu)),
                                           (Transcritical(), lambda mu, s: mu)])
def test_a_bifurcation_on_a_known_branch_is_located_and_the_crossing_branch_followed(system, other):
    cont, fol = _follow(system, [0.0, -1.0], -1.0, 1.0)
    assert fol.reason == "reached" and not fol.folds
    (b,) = fol.bifurcations
    assert b.located and not b.turns
    assert abs(b.state.w[1]) < 1e-9 and abs(b.state.w[0]) < 1e-12  # at mu = 0
    phi, residual = cont.kernel(b.state, b.tangent)
    assert residual < 1e-9 and abs(phi[1]) < 1e-9 and abs(abs(phi[0]) - 1) < 1e-9
    ends = set()
    for side in (phi[0], -phi[0]):  # towards x > 0, then x < 0
        first = cont.branch_off(b.state, side * phi, 0.05)
        assert first is not None and abs(first.w[0]) > 0.01  # off the parent
        stop = 1.0 if first.w[1] > b.state.w[1] else -1.0
        _, out = _follow(system, first.w, float(b.state.w[1]), stop, before=(b.state, side * phi),
                         orient=first.w - b.state.w)
        assert out.reason == "reached"
        for st in out.states[1:]:
            mu = st.w[1]
            assert abs(st.w[0] - other(mu, np.sign(side))) < 1e-9, (mu, st.w[0])
        ends.add((round(float(out.states[-1].w[0]), 9), round(float(out.states[-1].w[1]), 9)))
    # both halves of the pitchfork, or both sides of the transcritical crossing
    expected = {(1.0, 1.0), (-1.0, 1.0)} if isinstance(system, Pitchfork) else {(1.0, 1.0), (-1.0, -1.0)}
    assert ends == expected


def test_a_fold_is_a_fold_and_a_pitchfork_met_from_its_bifurcated_branch_is_a_bifurcation():
    """x = +-sqrt(mu) of the fold problem turns at mu = 0 with the inertia changing: a
    fold.  The bifurcated branch x^2 = mu of the pitchfork turns at mu = 0 too, but its
    inertia does not change there (both halves stable): the bifurcation where it meets
    its parent x = 0.  Located like a fold, by the zero of the tangent's mu component,
    which stops short of the bifurcation itself, where every bordered system is
    singular: measured x = 4.6e-4, mu = x^2 = 2.1e-7."""
    _, fol = _follow(Fold(), [1.0, 1.0], 1.0, -1.0, max_points=40)  # round the fold
    assert len(fol.folds) == 1 and not fol.bifurcations and fol.states[-1].w[0] < -0.5
    assert abs(fol.folds[0].state.w[1]) < 1e-10
    _, fol = _follow(Pitchfork(), [1.0, 1.0], 1.0, -1.0, max_points=40)
    assert not fol.folds and fol.states[-1].w[0] < -0.5
    (b,) = fol.bifurcations
    assert b.turns and abs(b.state.w[1]) < 1e-6 and abs(b.state.w[0]) < 1e-3


def test_a_bifurcation_in_the_last_step_to_the_stop_value_is_recorded():
    _, fol = _follow(Pitchfork(), [0.0, -1.0], -1.0, 0.02)
    assert fol.reason == "reached"
    (b,) = fol.bifurcations
    assert abs(b.state.w[1]) < 1e-9


@pytest.fixture(scope="module")
def symmetric():
    """The two-cap shell's symmetric branch, classical, w = 1 (n = 240, two levels), in
    the contact-free model: a test of the numerics of a broken symmetry (its shapes
    there overlap across the thickness, min_gap -0.2, and past the second pitchfork the
    midline crosses itself, so contact would change the physics)."""
    # (steps of at most 0.005 of the span, 0.025 in k: the unstable window is 0.08 wide,
    # and bifurcations in one step would cancel)
    return casshell.trace("two-cap", "classical", "k", 0.0, 5.0, n=240,
                          params={"w": 1.0}, contact=False,
                          progress=False, max_step=0.005)


def test_the_symmetric_branch_of_the_two_cap_shell_has_two_pitchforks(symmetric):
    br = symmetric
    assert br.complete and not br.folds
    a, b = br.bifurcations
    assert a.n_negative == (0, 1) and b.n_negative == (1, 0)
    assert not a.turns and not b.turns and a.located and b.located
    assert 3.9 < a.value < b.value < 4.1
    for bif in (a, b):  # the reduced Hessian is singular there
        assert abs(bif.min_eig) < 1e-8
        assert bif.error.method.startswith("richardson") and 0 < bif.error.value < 1e-2
    assert all(p.n_negative == (1 if a.after <= i < b.after else 0) for i, p in enumerate(br.points))
    from casshell.discrete.layout import Layout

    x, _ = br.states[a.after]  # the symmetric branch is mirror-symmetric
    u = Layout(br.n).split(x)
    assert np.max(np.abs(u.rt - u.rt[::-1])) < 1e-9


def test_switching_at_the_first_pitchfork_follows_the_asymmetric_branch_to_the_second(symmetric):
    """The branch born at the first pitchfork is asymmetric and stable, its two sides are
    mirror images of each other, and it meets the symmetric branch again at the second
    pitchfork (located there as its turning bifurcation, at the parent's k to 2e-7:
    measured 9e-8, the location of a turn at a pitchfork stopping short of it, as on the
    test problem); its first point has the parent's extrapolated values; the deflated
    search at a k between them finds the same three equilibria."""
    from casshell.discrete.layout import Layout

    br = symmetric
    a, b = br.bifurcations
    sides = [casshell.switch_branch(br, 0, side) for side in (1, -1)]
    for s in sides:
        assert s.stopped.startswith("reached a bifurcation") and not s.complete
        assert s.switched["value"] == a.value and s.switched["null_residual"] < 1e-10
        (end,) = s.bifurcations
        assert end.turns and end.n_negative == (0, 0)
        assert abs(end.value_mesh - b.value_mesh) < 2e-7
        assert abs(s.points[0].value_mesh - a.value_mesh) < 1e-9
        assert s.points[0].value == a.value and s.points[0].error.value == a.error.value
        inner = s.points[1:end.after]
        assert inner and all(p.n_negative == 0 for p in inner)
    u, v = (Layout(s.n).split(s.states[len(s.points) // 2][0]) for s in sides)
    assert np.max(np.abs(u.rt - u.rt[::-1])) > 1e-3  # asymmetric
    assert np.max(np.abs(u.rt - v.rt[::-1])) < 1e-6  # and the other side its mirror image
    k = 0.5 * (a.value_mesh + b.value_mesh)
    found = casshell.equilibria("two-cap", "classical", n=240, levels=1, params={"k": k, "w": 1.0})
    clear = [e for e in found.equilibria if e.n_negative <= 1]  # (and crossing ones of
    assert sorted(e.n_negative for e in clear) == [0, 0, 1]     # index 2 and 3)
    assert {e.start.split(" moved")[-1] for e in clear if e.n_negative == 0} == {
        " +0.05 along its unstable mode 1", " -0.05 along its unstable mode 1"}
    stable = [e for e in clear if e.n_negative == 0]
    along = [e for e in casshell.equilibria_at(sides[0], k) if e.n_negative == 0]
    assert len(along) == 1
    for e in stable:  # the mirror images have the same d and energy
        assert abs(e.d_mesh - along[0].d_mesh) < 1e-6
        assert abs(e.energy_mesh - along[0].energy_mesh) < 1e-8


def test_switch_branch_refuses_what_it_cannot_do(symmetric):
    with pytest.raises(InputError, match="no bifurcations"):
        casshell.switch_branch(casshell.trace("two-cap", "classical", "k", 0.0, 2.0, n=120,
                                              params={"w": 1.0}, levels=1, contact=False,
                                              progress=False))
    with pytest.raises(InputError, match="which"):
        casshell.switch_branch(symmetric, 5)
    with pytest.raises(InputError, match="side"):
        casshell.switch_branch(symmetric, 0, side=0)
    with pytest.raises(InputError, match="unknown argument"):
        casshell.switch_branch(symmetric, 0, w=0.5)
    with pytest.raises(InputError, match="TraceOptions"):
        casshell.switch_branch(symmetric, 0, options={"step": 0.01})
    with pytest.raises(InputError, match="not beyond"):
        casshell.switch_branch(symmetric, np.int64(0), stop=3.0)
    child = casshell.switch_branch(symmetric, 0, 1, levels=1)
    with pytest.raises(InputError, match="turns back"):
        casshell.switch_branch(child, 0)
