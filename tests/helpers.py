"""Shared test problems and helpers."""
from __future__ import annotations

import math

import numpy as np

import casshell
from casshell.continuation.contact import ContactSystem
from casshell.continuation.core import SmallSystem
from casshell.continuation.system import ShellSystem
from casshell.discrete.contact import ContactGeometry
from casshell.problem.contact import ContactSpec
from casshell.problem.models import get_model
from casshell.problem.scenes import get_scene

#: the Volvox points of the acceptance criteria: (model, kb, w)
VOLVOX_POINTS = [
    ("classical", -2.0, 0.2),
    ("large-bending", -2.0, 0.2),
    ("classical", -8.5, 0.5),
    ("large-bending", -8.0, 0.5),
]


def richardson(fine: float, coarse: float, order: int = 2) -> float:
    """Extrapolated value from results on nested meshes h and 2h."""
    return fine + (fine - coarse) / (2**order - 1)


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def sphere_radius(sol: casshell.Solution) -> float:
    """Equatorial radius of a sphere-scene solution (node at s = pi/2)."""
    i = len(sol.s) // 2
    assert math.isclose(sol.s[i], math.pi / 2, rel_tol=1e-12)
    return float(sol.rt[i])


class ToySCurve(SmallSystem):
    """Two unknowns (a, b), one constraint a - b = 0, energy
    E = (a^4 + b^4)/8 - (a^2 + b^2)/4 - mu (a + b)/2 - c (a - b)^2.

    On the constraint a = b = x the equilibria solve x^3 - x - mu = 0: an S-curve with
    folds at x = -+1/sqrt(3), mu = +-2/(3 sqrt 3); the reduced Hessian (orthonormal
    basis (1, 1)/sqrt 2) is (3x^2 - 1)/2, while the full Hessian has the extra
    eigenvalue (3x^2 - 1)/2 - 4c across the constraint (negative for large c), which
    the reduction must ignore.  Unknowns w = (a, b, lam, mu).  A point is accepted
    at max|F| <= tol (SmallSystem's check)."""

    nf, m = 2, 1
    W = (0.5, 0.5, 0.0, 1.0)
    tol = 1e-13

    def __init__(self, c: float = 2.0):
        self.c = c

    def evaluate(self, w, derivative=True):
        import numpy as np
        import scipy.sparse as sps

        from casshell.discrete.kkt import KKTPoint

        a, b, lam, mu = w
        c = self.c
        Ea = a**3 / 2 - a / 2 - mu / 2 - 2 * c * (a - b)
        Eb = b**3 / 2 - b / 2 - mu / 2 + 2 * c * (a - b)
        F = np.array([Ea + lam, Eb - lam, a - b])
        J = np.array([[1.5 * a**2 - 0.5 - 2 * c, 2 * c, 1.0],
                      [2 * c, 1.5 * b**2 - 0.5 - 2 * c, -1.0],
                      [1.0, -1.0, 0.0]])
        Fmu = np.array([-0.5, -0.5, 0.0]) if derivative else None
        return KKTPoint(F, sps.csc_matrix(J), Fmu)


def stable_gap(br, value, h=1e-3):
    """At parameter ``value`` of a branch with two stable equilibria: (their energy
    difference, its error bar, the difference of their slopes dE/dvalue)."""
    from casshell import equilibria_at

    def pair(v):
        eq = sorted((e for e in equilibria_at(br, v) if e.stable), key=lambda e: e.d)
        assert len(eq) == 2
        return eq

    a, b = pair(value)
    am, bm = pair(value - h)
    ap, bp = pair(value + h)
    slope = ((ap.energy - bp.energy) - (am.energy - bm.energy)) / (2 * h)
    return a.energy - b.energy, a.error.energy + b.error.energy, slope


class ToyCusp(SmallSystem):
    """Two unknowns (x, y), one constraint y - x = 0, energy E = y^4/4 - a x^2/2 - b x:
    on the constraint x^3 - a x - b = 0, the cusp catastrophe.  Traced in b at fixed a;
    the observable d is x.  Folds where 3x^2 = a: the fold curve a_f(d) = 3 d^2,
    b_f(d) = -2 d^3, its cusp at (d, a, b) = (0, 0, 0).  Unknowns w = (x, y, lam, b)."""

    nf, m = 2, 1
    W = (0.5, 0.5, 0.0, 1.0)
    tol = 1e-13

    def __init__(self, a: float):
        self.a = a

    def evaluate(self, w, derivative=True):
        import numpy as np
        import scipy.sparse as sps

        from casshell.discrete.kkt import KKTPoint

        x, y, lam, b = w
        F = np.array([-self.a * x - b - lam, y**3 + lam, y - x])
        J = np.array([[-self.a, 0.0, -1.0], [0.0, 3 * y**2, 1.0], [-1.0, 1.0, 0.0]])
        return KKTPoint(F, sps.csc_matrix(J), np.array([-1.0, 0.0, 0.0]) if derivative else None)


class ToyCuspFamily:
    """The fold-curve family protocol (casshell.continuation.foldcurve) for ToyCusp."""

    def __init__(self):
        self._cache = {}

    def context(self, a):
        from casshell.continuation.core import Continuer

        if a not in self._cache:
            sys_ = ToyCusp(a)
            self._cache[a] = (sys_, Continuer(sys_))
        return self._cache[a]

    def probe(self, a, seed, d, coord="d", start=None):
        import numpy as np

        from casshell.continuation.foldcurve import Probe

        sys_, cont = self.context(a)
        w0 = (seed.state.w if start is None else start).copy()
        row = np.array([1.0, 0.0, 0.0, 0.0])
        st = cont.solve_constrained(w0, lambda w: (w[0] - d, row))
        if st is None:
            return None
        e = np.array([0.0, 0.0, 0.0, 1.0])
        slope = float(cont._solve_bordered(st.kkt, row, e)[-1])
        x, y, _, b = st.w
        return Probe(a, float(x), float(b), slope, y**4 / 4 - a * x**2 / 2 - b * x,
                     (sys_, cont), st)

    def first_folds(self, a):
        import math

        import numpy as np

        from casshell.continuation.core import State
        from casshell.continuation.foldcurve import Probe

        sys_, _ = self.context(a)
        out = []
        for x in (-math.sqrt(a / 3), math.sqrt(a / 3)):
            w = np.array([x, x, -x**3, x**3 - a * x])
            out.append(Probe(a, x, w[-1], 0.0, 0.0, self.context(a), State(w, sys_.evaluate(w), 0, 0.0)))
        return out


class ToyButterfly(ToyCusp):
    """ToyCusp with the energy y^4/4 - y^6/30 - a x^2/2 - b x: on the constraint
    x^3 - x^5/5 - a x - b = 0, folds where a = 3x^2 - x^4.  That fold curve turns in a
    three times: at the cusp x = 0 (a = 0, a minimum) and at x = +-sqrt(3/2)
    (a = 9/4, maxima, where the folds b_f = x^3 - x^5/5 - a x meet again)."""

    def evaluate(self, w, derivative=True):
        import numpy as np
        import scipy.sparse as sps

        from casshell.discrete.kkt import KKTPoint

        x, y, lam, b = w
        F = np.array([-self.a * x - b - lam, y**3 - y**5 / 5 + lam, y - x])
        J = np.array([[-self.a, 0.0, -1.0], [0.0, 3 * y**2 - y**4, 1.0], [-1.0, 1.0, 0.0]])
        return KKTPoint(F, sps.csc_matrix(J), np.array([-1.0, 0.0, 0.0]) if derivative else None)


class ToyButterflyFamily(ToyCuspFamily):
    """The fold-curve family protocol for ToyButterfly."""

    def context(self, a):
        from casshell.continuation.core import Continuer

        if a not in self._cache:
            sys_ = ToyButterfly(a)
            self._cache[a] = (sys_, Continuer(sys_))
        return self._cache[a]

    def probe(self, a, seed, d, coord="d", start=None):
        p = super().probe(a, seed, d, coord, start)
        if p is not None:
            x, y = p.state.w[:2]
            p.energy = y**4 / 4 - y**6 / 30 - a * x**2 / 2 - p.k * x
        return p

    def first_folds(self, a):
        import math

        import numpy as np

        from casshell.continuation.core import State
        from casshell.continuation.foldcurve import Probe

        sys_, _ = self.context(a)
        out = []
        r = math.sqrt((3 - math.sqrt(9 - 4 * a)) / 2)  # the inner folds, 3x^2 - x^4 = a
        for x in (-r, r):
            w = np.array([x, x, -(x**3 - x**5 / 5), x**3 - x**5 / 5 - a * x])
            out.append(Probe(a, x, w[-1], 0.0, 0.0, self.context(a), State(w, sys_.evaluate(w), 0, 0.0)))
        return out


def sphere_contact_system(gaps, smoothing=None, model="classical", n=16):
    """(base, contact system) on the sphere (t = 0.1, f = 1.05, k0 = 1, a wall at 1.05)
    with the active ``gaps``, on n uniform intervals."""
    sphere = get_scene("sphere")
    p = sphere.resolve({}, t=0.1, f=1.05, k0=1.0)
    base = ShellSystem(sphere, get_model(model), "f", p, n, nodes=np.linspace(0, np.pi, n + 1))
    geom = ContactGeometry(base.disc, base.nodes, ContactSpec(wall=1.05))
    return base, ContactSystem(base, geom, gaps, smoothing=smoothing)


def random_contact_state(base, cs, rng):
    """A state of ``cs`` near the undeformed shape at f = 1.05, from ``rng``: perturbed
    positions, multipliers, nonzero contact forces and translation."""
    x0 = base.disc.initial_guess(base.nodes) * (1 + 0.01 * rng.standard_normal(base.disc.nx))
    return cs.extend(np.append(base.kkt.z_from(x0, 0.1 * rng.standard_normal(base.m)), 1.05),
                     nu=rng.uniform(0.5, 1.5, len(cs.gaps)), zeta=0.01)


class ToyCuspInT(ToyCusp):
    """ToyCusp moved by a third parameter t: on the constraint y = x, the equilibria
    (x - t)^3 - (a - t^2)(x - t) - b = 0.  Traced in b; d = x; folds where
    3 (d - t)^2 = a - t^2; the cusp at d = t, a = t^2, b = 0: the cusp curve in t."""

    def __init__(self, a: float, t: float):
        self.a, self.t = a, t

    def evaluate(self, w, derivative=True):
        import numpy as np
        import scipy.sparse as sps

        from casshell.discrete.kkt import KKTPoint

        x, y, lam, b = w
        a, t = self.a - self.t**2, self.t
        F = np.array([-a * (x - t) - b - lam, (y - t)**3 + lam, y - x])
        J = np.array([[-a, 0.0, -1.0], [0.0, 3 * (y - t)**2, 1.0], [-1.0, 1.0, 0.0]])
        return KKTPoint(F, sps.csc_matrix(J), np.array([-1.0, 0.0, 0.0]) if derivative else None)


class ToyCuspInTFamily(ToyCuspFamily):
    """ToyCuspFamily of :class:`ToyCuspInT` at one value of t."""

    def __init__(self, t: float):
        super().__init__()
        self.t = t

    def context(self, a):
        from casshell.continuation.core import Continuer

        if a not in self._cache:
            sys_ = ToyCuspInT(a, self.t)
            self._cache[a] = (sys_, Continuer(sys_))
        return self._cache[a]
