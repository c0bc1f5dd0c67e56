"""Deflated continuation on problems with known branches: an isola that continuation from
the start never meets."""
import numpy as np
import scipy.sparse as sps

from casshell.continuation.defcon import deflated_branches


class _Point:
    def __init__(self, F, J):
        self.F, self.J = F, J


class _Factor:
    def __init__(self, J):
        self.J = J

    def solve(self, b):
        return np.linalg.solve(self.J.toarray(), b)


class _Accepted:
    def __init__(self, ok):
        self.ok = ok


class Isola:
    """F(x; mu) = x ((x - 1)^2 + (mu - 2)^2 - 1/4): the branch x = 0 for every mu (the
    start, at mu = 0) and, not connected to it, the circle (x - 1)^2 + (mu - 2)^2 = 1/4
    for mu in [1.5, 2.5]."""

    W = np.array([1.0, 1.0])

    def evaluate(self, w, derivative=True):
        x, mu = float(w[0]), float(w[-1])
        g = (x - 1) ** 2 + (mu - 2) ** 2 - 0.25
        return _Point(np.array([x * g]), sps.csc_matrix([[g + 2 * x * (x - 1)]]))

    def residual(self, w):
        return self.evaluate(w, False)

    def factor(self, P):
        return _Factor(P.J)

    def check(self, w, P, floor=True):
        return _Accepted(bool(abs(P.F[0]) < 1e-12))


def test_deflated_continuation_finds_the_isola_that_continuation_misses():
    values = np.linspace(0.0, 3.0, 31)
    branches = deflated_branches(Isola(), values, [np.array([0.0])])
    first = branches[0]  # the branch of the start: x = 0 everywhere, what tracing follows
    assert len(first) == len(values) and all(abs(z[0]) < 1e-12 for _, z in first)
    isola = [(mu, float(z[0])) for br in branches[1:] for mu, z in br]
    assert isola, "the isola was not found"
    for mu, x in isola:
        assert 1.5 <= mu <= 2.5
        assert abs((x - 1) ** 2 + (mu - 2) ** 2 - 0.25) < 1e-10
    inside = [mu for mu in values if 1.5 + 1e-9 < mu < 2.5 - 1e-9]
    for mu in inside:  # both of its points at every value inside, each once
        xs = sorted(x for m, x in isola if abs(m - mu) < 1e-12)
        r = np.sqrt(0.25 - (mu - 2) ** 2)
        assert np.allclose(xs, [1 - r, 1 + r], atol=1e-9), (mu, xs)


def test_deflated_continuation_of_the_volvox_s_curve_has_its_three_branches():
    """Classical w = 0.8, k = 4.5 ... 5.5 (n = 100), from the undeformed shape alone: at
    every k of the grid, every equilibrium of the branch traced from k = 0 is on one of
    the deflated branches (d to 1e-8, the same stability)."""
    import casshell
    from casshell.continuation.defcon import deflated_continuation

    grid = np.arange(4.5, 5.51, 0.25)
    res = deflated_continuation("volvox", "classical", "k", grid, n=100, params={"w": 0.8})
    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=100, params={"w": 0.8}, levels=1,
                        contact=False, progress=False)
    for k in grid:
        found = [(b["d"][i], b["n_negative"][i]) for b in res.branches
                 for i in np.nonzero(np.abs(b["value"] - k) < 1e-12)[0]]
        for e in casshell.equilibria_at(br, float(k)):
            assert any(abs(d - e.d_mesh) < 1e-8 and nn == e.n_negative for d, nn in found), (k, e.d)


class Pitchfork(Isola):
    """F(x; mu) = x^3 - mu x (the gradient of x^4/4 - mu x^2/2): the branch x = 0, and
    from the pitchfork at mu = 0 the branches x = +-sqrt(mu)."""

    def evaluate(self, w, derivative=True):
        x, mu = float(w[0]), float(w[-1])
        return _Point(np.array([x**3 - mu * x]), sps.csc_matrix([[3 * x * x - mu]]))


def test_deflated_continuation_switches_branches_at_a_pitchfork():
    """From x = 0 at mu = -1: past the pitchfork the deflated runs from the trivial
    branch's solutions land on both bifurcated branches, which are then followed."""
    values = np.linspace(-1.05, 1.0, 21)  # (not on the pitchfork itself, where J = 0)
    branches = deflated_branches(Pitchfork(), values, [np.array([0.0])])
    first = branches[0]
    assert len(first) == len(values) and all(abs(z[0]) < 1e-12 for _, z in first)
    others = branches[1:]
    assert len(others) == 2
    for br in others:
        sign = np.sign(br[-1][1][0])
        assert 0 < br[0][0] <= 0.11  # found right after the pitchfork
        assert all(abs(z[0] - sign * np.sqrt(mu)) < 1e-9 for mu, z in br)
        assert br[-1][0] == values[-1]  # and followed to the end
    assert {np.sign(br[-1][1][0]) for br in others} == {-1.0, 1.0}
