"""The Euler-Lagrange system of the shell energy for :mod:`casshell.verify.bvp`: the
quadratic form and resultants, the local analysis at the poles (indicial exponents and
admissible local solutions) and the first-order ODE system (see bvp.py's docstring for
the formulation)."""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np
from scipy.linalg import schur

from ..errors import InputError, SolverError
from ..problem.models import EnergyModel, get_model
from ..problem.scene import Scene

__all__ = ["PoleAnalysis", "pole_analysis", "stiffness_matrix", "resultants", "shell_resultants"]

NY = 4  # rt, psit - psi, H/t, Q/t^3


# ---------------------------------------------------------------------------- energy
def stiffness_matrix(model, t, eta) -> np.ndarray:
    """Hessian ``C`` of e2d in ``X = (es, ephi, Ks, Kphi)``: ``e2d = X.C.X / 2`` for the
    quadratic energy models (:meth:`EnergyModel.stiffness_matrix`, shape
    ``(4, 4) + shape(eta)``)."""
    return get_model(model).stiffness_matrix(t, eta)


def _part_masks():
    st = np.zeros((4, 4)); st[:2, :2] = 1
    be = np.zeros((4, 4)); be[2:, 2:] = 1
    co = 1 - st - be
    return {"stretch": st, "couple": co, "bend": be}


_MASKS = _part_masks()


def resultants(model, es, ephi, Ks, Kphi, t, eta=0.0) -> dict[str, np.ndarray]:
    """``n_s, n_phi, m_s, m_phi`` = derivatives of e2d w.r.t. ``es, ephi, Ks, Kphi``
    (eq:NsB-eq:MphiB in casshell's scaled variables: ``n = C X``), and the densities
    ``stretch, couple, bend, total``."""
    X = np.array(np.broadcast_arrays(*(np.asarray(v, float) for v in (es, ephi, Ks, Kphi))))
    C = stiffness_matrix(model, t, np.broadcast_to(np.asarray(eta, float), X.shape[1:]))
    n = np.einsum("ij...,j...->i...", C, X)
    out = dict(zip(("n_s", "n_phi", "m_s", "m_phi"), n))
    for k, m in _MASKS.items():
        out[k] = 0.5 * np.einsum("i...,ij...,j...->...", X, C * m.reshape(4, 4, *[1] * (X.ndim - 1)), X)
    out["total"] = out["stretch"] + out["couple"] + out["bend"]
    return out


def shell_resultants(model, *, es, ephi, Ks, Kphi, t, eta, f0s, f0phi, psit) -> dict:
    """The paper's resultants eq:NMB (``N_s, N_phi, M_s, M_phi``) and the transverse shear
    tension ``T = -N_s tan psit``, from the strains, in casshell's scaled variables."""
    n = resultants(model, es, ephi, Ks, Kphi, t, eta)
    fs = f0s * (1 + np.asarray(es, float))
    fphi = f0phi * (1 + np.asarray(ephi, float))
    Ns = n["n_s"] / (fphi * f0s)
    return {"N_s": Ns, "N_phi": n["n_phi"] / (fs * f0phi),
            "M_s": n["m_s"] / (fphi * f0s**2 * f0phi),
            "M_phi": n["m_phi"] / (fs * f0s * f0phi**2), "T": -Ns * np.tan(psit)}


# ---------------------------------------------------------------------------- poles
@dataclass
class PoleAnalysis:
    """Local (Frobenius) analysis of the Euler-Lagrange equations at a pole.

    Local variables ``y = (rt, psi_loc, H_loc, Q)`` with ``psi_loc = psit - psi(0)``,
    ``H_loc = H`` at ``s = 0`` and ``psi_loc = psi(L) - psit``, ``H_loc = -H`` at ``s = L``
    (the reflection ``s -> L - s`` maps the end pole onto a start pole; the energy is
    invariant).  ``exponents`` are the eigenvalues of ``A``, sorted."""

    end: int
    s_pole: float
    psi_pole: float
    t: float
    eta: float
    f0s: float
    f0phi: float
    k0s: float
    k0phi: float
    C: np.ndarray
    A: np.ndarray
    b: np.ndarray
    g_p: np.ndarray
    exponents: np.ndarray
    adm_exponents: np.ndarray
    adm_vectors: np.ndarray      # 4 x 2 eigenvectors of the admissible exponents
    W: np.ndarray                # 4 x 2 (scaled variables): y - s g_p admissible <=> W.T (.)=0
    scale: np.ndarray
    resonant: bool

    def strains_of_g(self, g):
        """Strains ``X = (es, ephi, Ks, Kphi)`` from ``g = y/s`` (leading-order local maps)."""
        return _local_strains(g, self.C, self.f0s, self.f0phi, self.k0phi)


def _local_strains(g, C, f0s, f0p, k0p):
    g = np.asarray(g)
    c1, c2 = f0s**2 * f0p, f0s * f0p**2
    ephi = g[0] / f0p - 1
    Kphi = (g[1] - f0p * k0p) / c2
    r1 = f0s * g[2] - C[0, 1] * ephi - C[0, 3] * Kphi
    r2 = c1 * g[3] - C[2, 1] * ephi - C[2, 3] * Kphi
    det = C[0, 0] * C[2, 2] - C[0, 2] * C[2, 0]
    es = (C[2, 2] * r1 - C[0, 2] * r2) / det
    Ks = (-C[2, 0] * r1 + C[0, 0] * r2) / det
    return np.array([es, ephi, Ks, Kphi])


def _local_rhs(g, C, f0s, f0p, k0s, k0p):
    X = _local_strains(g, C, f0s, f0p, k0p)
    n = np.einsum("ij,j...->i...", C, X)
    c1, c2 = f0s**2 * f0p, f0s * f0p**2
    return np.array([f0s * (1 + X[0]), f0s * k0s + c1 * X[2], n[1] / f0p, n[3] / c2])


def pole_analysis(scene: Scene, model, p: Mapping[str, float], end: int,
                  scale=None) -> PoleAnalysis:
    """Indicial exponents and admissible local solutions at the pole ``end`` (0 or 1)."""
    model = get_model(model)
    L = scene.length
    s_pole = 0.0 if end == 0 else L
    g = scene.evaluate(np.array([s_pole]), p)
    vals = {k: float(v[0]) for k, v in g.items()}
    t = float(p["t"])
    eta = vals["eta"]
    C = stiffness_matrix(model, t, eta)
    f0s, f0p, k0s, k0p = vals["f0s"], vals["f0phi"], vals["k0s"], vals["k0phi"]
    b = _local_rhs(np.zeros(4), C, f0s, f0p, k0s, k0p)
    A = np.column_stack([_local_rhs(e, C, f0s, f0p, k0s, k0p) - b for e in np.eye(4)])
    lam, V = np.linalg.eig(A)
    order = np.argsort(lam.real)
    lam, V = lam[order], V[:, order]
    # a double exponent (+-1 of the classical pole) is computed only to ~sqrt(eps)
    for target in (1.0, -1.0):
        lam = np.where(np.abs(lam - target) < 1e-6, target, lam)
    if np.sum(lam.real > 0) != 2 or np.any(np.abs(lam.real) < 1e-9):
        raise SolverError(f"pole at s = {s_pole:g}: indicial exponents {lam} do not split "
                          f"2 + 2 about Re = 0; no admissible local solution family")
    adm = lam.real > 0
    # particular solution (I - A) g_p = b; singular (resonant) when lam = 1 is an exponent
    M = np.eye(4) - A
    g_p, *_ = np.linalg.lstsq(M, b, rcond=1e-10)
    resonant = bool(np.min(np.abs(lam - 1)) < 1e-8)
    if np.linalg.norm(M @ g_p - b) > 1e-9 * (1 + np.linalg.norm(b)):
        raise SolverError(f"pole at s = {s_pole:g}: resonant pole with logarithmic local "
                          f"solutions (not supported)")
    sc = np.ones(4) if scale is None else np.asarray(scale, float)[:4]
    As = A * sc[None, :] / sc[:, None]
    T, Z, sdim = schur(As, sort="rhp")
    if sdim != 2:
        raise SolverError(f"pole at s = {s_pole:g}: Schur ordering failed (sdim={sdim})")
    W = Z[:, 2:]
    psi_pole = float(g["psi"][0])
    if abs(math.cos(psi_pole) - (1.0 if end == 0 else -1.0)) > 1e-9:
        raise InputError(f"pole at s = {s_pole:g}: the midline must leave the axis outwards "
                         f"(psi = 0 at s = 0, psi = pi at s = L, mod 2 pi); psi = {psi_pole:g}")
    return PoleAnalysis(end=end, s_pole=s_pole, psi_pole=psi_pole, t=t, eta=eta, f0s=f0s,
                        f0phi=f0p, k0s=k0s, k0phi=k0p, C=C, A=A, b=b, g_p=g_p,
                        exponents=lam.real if np.all(np.abs(lam.imag) < 1e-12) else lam,
                        adm_exponents=lam[adm], adm_vectors=V[:, adm], W=W, scale=sc,
                        resonant=resonant)


def _to_local(pa: PoleAnalysis, Y):
    """Physical state (rt, psit, H, Q) -> local pole variables."""
    Y = np.asarray(Y, float)
    if pa.end == 0:
        return np.array([Y[0], Y[1] - pa.psi_pole, Y[2], Y[3]])
    return np.array([Y[0], pa.psi_pole - Y[1], -Y[2], Y[3]])


def _from_local(pa: PoleAnalysis, Yl):
    Yl = np.asarray(Yl)
    if pa.end == 0:
        return np.array([Yl[0], Yl[1] + pa.psi_pole, Yl[2], Yl[3]])
    return np.array([Yl[0], pa.psi_pole - Yl[1], -Yl[2], Yl[3]])


class _LocalSolution:
    """``y(s) = s g_p + sum_i a_i xi_i (s/sigma)^lam_i`` on the cap ``0 < s <= sigma``
    (``s`` the distance from the pole), fitted to the state at ``s = sigma``."""

    def __init__(self, pa: PoleAnalysis, Yl_sigma, sigma):
        self.pa, self.sigma = pa, sigma
        Xi = pa.adm_vectors
        self.a, *_ = np.linalg.lstsq(Xi, Yl_sigma - sigma * pa.g_p + 0j, rcond=None)
        self.lam = pa.adm_exponents
        # strains: X(s) = X_p + sum_i (s/sigma)^(lam_i - 1) Y_i
        self.Xp = pa.strains_of_g(pa.g_p)
        X0 = pa.strains_of_g(np.zeros(4))
        self.Yi = [np.asarray(pa.strains_of_g(Xi[:, i] * self.a[i] / sigma) - X0, complex)
                   for i in range(len(self.lam))]

    def state(self, d):
        d = np.asarray(d, float)
        out = np.outer(self.pa.g_p, d).astype(complex)
        for i, lam in enumerate(self.lam):
            out += np.outer(self.a[i] * self.pa.adm_vectors[:, i], (d / self.sigma) ** lam)
        return out.real

    def strains(self, d):
        d = np.asarray(d, float)
        X = np.repeat(self.Xp[:, None], d.size, axis=1).astype(complex)
        for i, lam in enumerate(self.lam):
            with np.errstate(divide="ignore", invalid="ignore"):
                X += np.outer(self.Yi[i], (d / self.sigma) ** (lam - 1))
        return X.real

    def energy(self, d=None) -> dict:
        """Energies per radian (without 2 pi) of ``0 < s < d`` (default the cap), exactly
        for the local solution (``r = s``)."""
        pa, sig = self.pa, self.sigma
        d = sig if d is None else d
        q = d / sig
        mu = self.lam - 1
        out = {}
        for k, m in _MASKS.items():
            Ck = pa.C * m
            val = 0.25 * self.Xp @ Ck @ self.Xp
            for i in range(len(mu)):
                val += (self.Xp @ Ck @ self.Yi[i]) * q ** mu[i] / (mu[i] + 2)
                for j in range(len(mu)):
                    val += 0.5 * (self.Yi[i] @ Ck @ self.Yi[j]) * q ** (mu[i] + mu[j]) \
                        / (mu[i] + mu[j] + 2)
            out[k] = float(np.real(val)) * d**2
        return out

    def dz(self, d):
        """``int_0^d fs sin(psi_loc) ds`` (``sin psi_loc ~ psi_loc``), exactly."""
        pa, sig = self.pa, self.sigma
        d = np.asarray(d, float)
        q = np.where(d > 0, d / sig, 1.0)
        mu = self.lam - 1
        gps = pa.g_p[1]
        axi = [self.a[i] * pa.adm_vectors[1, i] for i in range(len(mu))]
        val = (1 + self.Xp[0]) * (gps * d**2 / 2 + sum(
            axi[i] * d * q ** self.lam[i] / (self.lam[i] + 1) for i in range(len(mu))))
        for i in range(len(mu)):
            val = val + self.Yi[i][0] * (gps * d**2 * q ** mu[i] / (mu[i] + 2) + sum(
                axi[j] * d * q ** (mu[i] + self.lam[j]) / (mu[i] + self.lam[j] + 1)
                for j in range(len(mu))))
        return np.where(d > 0, np.real(pa.f0s * val), 0.0)

    def cap(self) -> dict:
        out = self.energy()
        out["dz"] = float(self.dz(self.sigma))
        return out

    def fs_limit(self):
        """fs at the pole itself: finite only if no admissible strain mode is singular."""
        es = self.Xp[0]
        for i, lam in enumerate(self.lam):
            mu = lam.real - 1
            if abs(mu) < 1e-12:
                es = es + self.Yi[i][0]
            elif mu < 0 and abs(self.Yi[i][0]) > 1e-13:
                return math.nan
        return float(np.real(self.pa.f0s * (1 + es)))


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
        dX = np.array([des, dephi, dKs, dKphi])            # (4 strains, 4 states, m)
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
