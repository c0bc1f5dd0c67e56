"""The first-order ODE system of the Euler-Lagrange equations for
:mod:`casshell.verify.bvp` (see bvp.py's docstring for the formulation): :class:`_Problem`
(right-hand sides and their Jacobian in solve_bvp's scaled unknowns, the integrands of the
energy and of z) and :class:`_ParamProblem` (a scene parameter as solve_bvp's unknown
parameter, z carried as a fifth component, and the extended system of a fold).

The quadratic form and resultants are in :mod:`casshell.verify.el_energy`, the local
analysis at the poles in :mod:`casshell.verify.el_poles`; their public names are
re-exported here."""
from __future__ import annotations

import copy
from typing import Mapping

import casadi as ca
import numpy as np

from ..problem.models import EnergyModel
from ..problem.scene import Scene
from .el_energy import _MASKS, resultants, shell_resultants, stiffness_matrix
from .el_poles import PoleAnalysis, pole_analysis

__all__ = ["PoleAnalysis", "pole_analysis", "stiffness_matrix", "resultants", "shell_resultants"]

NY = 4  # rt, psit - psi, H/t, Q/t^3


# ---------------------------------------------------------------------------- problem
class _Problem:
    """The ODE system.  Solver unknowns ``y = (rt, psit - psi, H/t, Q/t^3)``; the angle is
    stored relative to the undeformed midline to keep it small near both poles (round-off)."""

    def __init__(self, scene: Scene, model: EnergyModel, p: Mapping[str, float]):
        self.scene, self.model, self.p = scene, model, dict(p)
        self.t = t = float(p["t"])
        self.scale = np.array([1.0, 1.0, t, t**3])
        sx = ca.SX.sym("s")
        _, z, psi = scene.midline(sx)
        self._mid = ca.Function("midline_d", [sx], [ca.jacobian(psi, sx), ca.jacobian(z, sx)])
        self._cache: dict = {}

    def with_params(self, **values) -> "_Problem":
        """The same problem with some scene parameters changed (shares the midline
        function; a fresh geometry cache).  Derived parameters are not re-derived.
        Siblings share the last geometry of each mesh: a sibling recomputes the
        stiffness blocks only where ``eta`` differs (bitwise) from it, and not at all for
        a model without eta-dependent moduli."""
        if self._shared is None:
            self._shared = {}
        new = copy.copy(self)
        new.p = {**self.p, **{k: float(v) for k, v in values.items()}}
        new._cache = {}
        return new

    _shared = None
    _BLOCK = ("C", "Binv", "Es", "T", "S")

    def _blocks(self, eta):
        """The stiffness blocks, functions of eta alone (pointwise; computed at one point
        and repeated for a model without eta-dependent moduli, e.g. classical)."""
        if not getattr(self.model, "moduli", True) and eta.size > 1:
            one = self._blocks(eta[:1])
            return {k: np.repeat(v, eta.size, axis=-1) for k, v in one.items()}
        g = {"C": stiffness_matrix(self.model, self.t, eta)}
        # mixed form: (es, Ks) = Binv [(n_s, m_s) - Es (ephi, Kphi)] and
        # (n_phi, m_phi) = S (ephi, Kphi) + T (n_s, m_s), with T = Ep Binv, S = Dp - T Es.
        # Forming S, T once per node (state-independent) keeps the state-dependent
        # arithmetic free of the large cancellations of the stiff coefficients near
        # |eta| = 1 (round-off noise in H', Q' that otherwise floors solve_bvp's residual).
        # The algebra is done in extended precision: at eta = -0.996, det B cancels by a
        # factor ~1e4 and S by another ~5e3 (measured noise in S: 4e-9 in double, 3e-12 here).
        C = g["C"].astype(np.longdouble)
        det = C[0, 0] * C[2, 2] - C[0, 2] * C[2, 0]
        Binv = np.array([[C[2, 2], -C[0, 2]], [-C[2, 0], C[0, 0]]]) / det
        Es = C[np.ix_([0, 2], [1, 3])]
        Ep = C[np.ix_([1, 3], [0, 2])]
        Dp = C[np.ix_([1, 3], [1, 3])]
        T = np.einsum("ijk,jlk->ilk", Ep, Binv)
        S = Dp - np.einsum("ijk,jlk->ilk", T, Es)
        g["Binv"], g["Es"], g["T"], g["S"] = (np.asarray(v, dtype=float) for v in (Binv, Es, T, S))
        return g

    def geom(self, x):
        key = (x.size, x.tobytes())
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        g = self.scene.evaluate(x, self.p)
        ref = self._shared.get(key) if self._shared is not None else None
        if ref is None:
            g.update(self._blocks(g["eta"]))
            dpsi, dz = self._mid.map(x.size)(x[None, :])
            g["dpsi"], g["dz"] = np.asarray(dpsi).ravel(), np.asarray(dz).ravel()
        else:
            ch = g["eta"] != ref["eta"]
            if ch.any() and getattr(self.model, "moduli", True):   # (classical: no moduli)
                sub = self._blocks(g["eta"][ch])
                for k in self._BLOCK:
                    v = ref[k].copy()
                    v[..., ch] = sub[k]
                    g[k] = v
            else:
                g.update({k: ref[k] for k in self._BLOCK})
            g["dpsi"], g["dz"] = ref["dpsi"], ref["dz"]
        g["c1"] = g["f0s"] ** 2 * g["f0phi"]
        g["c2"] = g["f0s"] * g["f0phi"] ** 2
        if len(self._cache) > 8:
            self._cache.clear()
        self._cache[key] = g
        if self._shared is not None:
            if len(self._shared) > 8:
                self._shared.clear()
            self._shared[key] = g
        return g

    def phys(self, x, y):
        """Physical state ``(rt, psit, H, Q)`` from solver unknowns."""
        Y = y * self.scale[:, None]
        Y[1] = Y[1] + self.geom(x)["psi"]
        return Y

    def unphys(self, x, Y):
        y = np.array(Y, float)
        y[1] = y[1] - self.geom(x)["psi"]
        return y / self.scale[:, None]

    def eval(self, x, Y, jac=False, parts=False):
        """Right-hand sides ``F = (rt', psit', H', Q')`` from the physical state, and the
        integrands ``e2d_r = r e2d`` and ``zdot = fs sin psit``."""
        g = self.geom(x)
        C, r, f0s, f0p, k0s, k0p = g["C"], g["r"], g["f0s"], g["f0phi"], g["k0s"], g["k0phi"]
        c1, c2 = g["c1"], g["c2"]
        rt, psi, H, Q = Y[0], Y[1], Y[2], Y[3]
        ir = 1.0 / r
        cp, sp = np.cos(psi), np.sin(psi)
        ephi = rt * ir / f0p - 1
        Kphi = (sp * ir - f0p * k0p) / c2
        nst = f0s * H * cp * ir
        mst = c1 * Q * ir
        Binv, Es, S, T = g["Binv"], g["Es"], g["S"], g["T"]
        r1 = nst - Es[0, 0] * ephi - Es[0, 1] * Kphi
        r2 = mst - Es[1, 0] * ephi - Es[1, 1] * Kphi
        es = Binv[0, 0] * r1 + Binv[0, 1] * r2
        Ks = Binv[1, 0] * r1 + Binv[1, 1] * r2
        X = np.array([es, ephi, Ks, Kphi])
        nphi = S[0, 0] * ephi + S[0, 1] * Kphi + T[0, 0] * nst + T[0, 1] * mst
        mphi = S[1, 0] * ephi + S[1, 1] * Kphi + T[1, 0] * nst + T[1, 1] * mst
        n = np.array([nst, nphi, mst, mphi])
        fs = f0s * (1 + es)
        F = np.empty((NY, x.size))
        F[0] = fs * cp
        F[1] = f0s * k0s + c1 * Ks
        F[2] = n[1] / f0p
        F[3] = n[3] * cp / c2 + H * fs * sp
        out = {"F": F, "X": X, "fs": fs, "n": n, "dpsi": F[1],
               "e2d_r": 0.5 * r * np.einsum("ik,ik->k", X, n), "zdot": fs * sp}
        if parts:
            for k, m in _MASKS.items():
                out[k] = 0.5 * r * np.einsum("ik,ijk,jk->k", X, C * m[:, :, None], X)
        if not jac:
            return out
        m = x.size
        z = np.zeros(m)
        dephi = np.array([ir / f0p, z, z, z])
        dKphi = np.array([z, cp * ir / c2, z, z])
        dnst = np.array([z, -f0s * H * sp * ir, f0s * cp * ir, z])
        dmst = np.array([z, z, z, c1 * ir])
        dr1 = dnst - Es[0, 0] * dephi - Es[0, 1] * dKphi
        dr2 = dmst - Es[1, 0] * dephi - Es[1, 1] * dKphi
        des = Binv[0, 0] * dr1 + Binv[0, 1] * dr2
        dKs = Binv[1, 0] * dr1 + Binv[1, 1] * dr2
        dn = np.array([dnst, S[0, 0] * dephi + S[0, 1] * dKphi + T[0, 0] * dnst + T[0, 1] * dmst,
                       dmst, S[1, 0] * dephi + S[1, 1] * dKphi + T[1, 0] * dnst + T[1, 1] * dmst])
        dfs = f0s * des
        J = np.zeros((NY, NY, m))
        J[0, :4] = dfs * cp
        J[0, 1] += -fs * sp
        J[1, :4] = c1 * dKs
        J[2, :4] = dn[1] / f0p
        J[3, :4] = dn[3] * cp / c2 + H * sp * dfs
        J[3, 1] += -n[3] * sp / c2 + H * fs * cp
        J[3, 2] += fs * sp
        out["J"] = J
        dzdot = dfs * sp
        dzdot[1] += fs * cp
        out["dzdot"] = dzdot                               # d(fs sin psit)/d(state)
        return out

    # scaled interface for solve_bvp ---------------------------------------------------
    def fun(self, x, y):
        F = self.eval(x, self.phys(x, y))["F"]
        g = self.geom(x)
        F[1] -= g["dpsi"]
        return F / self.scale[:, None]

    def fun_jac(self, x, y):
        J = self.eval(x, self.phys(x, y), jac=True)["J"]
        return J * self.scale[None, :, None] / self.scale[:, None, None]


# ---------------------------------------------------------------------------- parameter as unknown
class _ParamProblem:
    """The ODE system with the scene parameter ``name`` (e.g. ``k``) as the unknown
    parameter of ``solve_bvp`` and ``zeta = int_a^s fs sin psit`` carried as a fifth
    component, for continuation in the posterior displacement ``d`` (see bvp.py,
    "Continuation in d").

    ``fold=True`` appends the linearisation at fixed parameter, ``y1' = J(y) y1`` (five more
    components): the extended system of a fold of the parameter along the branch.

    The parameter enters through the intrinsic geometry only (``k0s``, and ``eta`` hence
    ``C`` for large bending), in any way: ``d F / d k`` is a central difference (step
    ``1e-6 (1 + |k|)``; exact for the classical model, where F is affine in ``k``); for the
    fold system ``d F / d k`` and the second derivatives ``d (J y1) / d y`` are forward
    differences.  They only enter the Newton matrix, never the residual, so they do not
    affect the solution (only the rate of convergence)."""

    FD_REL = 1e-6

    def __init__(self, base: _Problem, name: str, fold: bool = False):
        self.base, self.name, self.fold = base, name, fold
        self.t = base.t
        self.scale = np.append(base.scale, 1.0)          # zeta: unscaled
        self.n = 2 * (NY + 1) if fold else NY + 1
        self._probs: dict = {}

    def at(self, k) -> _Problem:
        k = float(k)
        hit = self._probs.get(k)
        if hit is None:
            hit = self.base.with_params(**{self.name: k})
            if len(self._probs) >= 6:
                self._probs.pop(next(iter(self._probs)))
            self._probs[k] = hit
        return hit

    def _f5(self, x, y, k, jac=False):
        prob = self.at(k)
        ev = prob.eval(x, prob.phys(x, y[:NY]), jac=jac)
        F = np.empty((NY + 1, x.size))
        F[:NY] = ev["F"]
        F[1] -= prob.geom(x)["dpsi"]
        F[:NY] /= prob.scale[:, None]
        F[NY] = ev["zdot"]
        if not jac:
            return F, None
        sc = self.scale[:NY + 1]
        J = np.zeros((NY + 1, NY + 1, x.size))
        J[:NY, :NY] = ev["J"]
        J[NY, :NY] = ev["dzdot"]
        J = J * sc[None, :, None] / sc[:, None, None]
        return F, J

    def fun(self, x, y, p):
        k = p[0]
        F, J = self._f5(x, y[:NY + 1], k, jac=self.fold)
        if not self.fold:
            return F
        return np.concatenate([F, np.einsum("ijm,jm->im", J, y[NY + 1:])])

    def fun_jac(self, x, y, p):
        k = float(p[0])
        m, n5 = x.size, NY + 1
        h = self.FD_REL * (1 + abs(k))
        if not self.fold:
            dfdp = ((self.fun(x, y, [k + h]) - self.fun(x, y, [k - h])) / (2 * h))[:, None, :]
            return self._f5(x, y, k, jac=True)[1], dfdp
        # fold system: forward differences (half the cost; the Newton matrix needs no more)
        F, J = self._f5(x, y[:n5], k, jac=True)
        y1 = y[n5:]
        f0 = np.concatenate([F, np.einsum("ijm,jm->im", J, y1)])
        dfdp = ((self.fun(x, y, [k + h]) - f0) / h)[:, None, :]
        Jx = np.zeros((self.n, self.n, m))
        Jx[:n5, :n5] = J
        Jx[n5:, n5:] = J
        # d(J y1)/dy (zeta enters nothing: column NY stays zero)
        for j in range(NY):
            hj = 1e-7 * (1 + np.abs(y[j]))
            yp = y[:n5].copy()
            yp[j] += hj
            Jp = self._f5(x, yp, k, jac=True)[1]
            Jx[n5:, j] = np.einsum("ijm,jm->im", Jp - J, y1) / hj
        return Jx, dfdp
