"""Euler-Lagrange equations of the shell energy, solved with scipy's ``solve_bvp``.

This is the paper's own solution route (Haas & Goldstein 2021, Appendix B), written
independently of casshell's direct minimiser so that the two can check each other.
Only the energy density (:mod:`casshell.problem.models`) and the scene
(:mod:`casshell.problem.scene`) are shared.

Formulation
-----------
Scaled variables of docs/model.md (C = 1): ``E = 2 pi int_0^L e2d(es, ephi, Ks, Kphi) r ds``
with ``es = fs/f0s - 1``, ``ephi = rt/(r f0phi) - 1``,
``Ks = (psit' - f0s k0s)/(f0s^2 f0phi)``, ``Kphi = (sin psit / r - f0phi k0phi)/(f0s f0phi^2)``.
``e2d = X.C.X/2`` is a quadratic form in ``X = (es, ephi, Ks, Kphi)`` (:func:`stiffness_matrix`),
so ``n = dE2d/dX = C X``: ``n_s, n_phi, m_s, m_phi`` (:func:`resultants`).

Vary ``L = e2d r + H (rt' - fs cos psit) + V (zt' - fs sin psit)`` over ``rt, zt, psit, fs``.
``zt`` enters only the constraint, so ``V' = 0``; the free end (or the regularity at a
pole) gives ``V = 0``: the axial force vanishes.  With ``V = 0`` the rest is

* ``d/dfs``:   ``r n_s / f0s = H cos psit``
* ``d/drt``:   ``H' = n_phi / f0phi``
* ``d/dpsit``: ``Q' = m_phi cos psit / (f0s f0phi^2) + H fs sin psit``,
  ``Q := r m_s / (f0s^2 f0phi)``
* ``rt' = fs cos psit``,  ``psit' = f0s k0s + f0s^2 f0phi Ks``

``H`` is the horizontal (radial) force per radian, ``Q`` the meridional moment per radian.
In the paper's notation (eq:NMB) ``rt N_s = H cos psit``, ``rt T = -H sin psit``,
``rt M_s = Q``, ``fs N_phi = n_phi/f0phi``, ``fs M_phi = m_phi/(f0s f0phi^2)``; the equations
above are eq:dNTB/eq:drB with the first integral ``rt (N_s sin psit + T cos psit) = V = 0``
used to eliminate ``T`` (this form has no ``sec psit`` and no redundant unknown).
At each ``s``, ``es`` and ``Ks`` follow from ``(rt, psit, H, Q)`` by solving the 2x2 linear
system ``(n_s, m_s) = (f0s H cos psit / r, f0s^2 f0phi Q / r)``
(the paper's "Numerical solution" remark).  The unknowns of ``solve_bvp`` are
``(rt, psit - psi, H/t, Q/t^3)`` (the angle relative to the undeformed midline, to keep it
small near both poles).  ``E`` and ``zt`` are integrals of functions of the state: they are
computed by 5-point Gauss-Legendre quadrature on every collocation interval of the
``solve_bvp`` interpolant (``energy_quadrature``: the same with 3 points, a check).  Carrying
them as extra ODE components gives the same numbers (measured: to ~1e-17), but their O(1)
values near the far pole put a round-off floor (``eps |y| / h``) under ``solve_bvp``'s
residual that stops tight tolerances at small pole offsets.

Boundary conditions: 4 for the 4 mechanical unknowns, 2 at each end (a pole: the
admissibility conditions below, which encode ``rt -> 0``, ``psit -> psi(pole)`` and finite
energy; a free edge: ``H = Q = 0``), plus ``I = 0`` and ``zt - z = 0`` at ``s = sigma``.
(In the paper's 5-component form, ``rt = psit = T = 0`` at ``s = 0`` and ``rt = 0``,
``psit = pi`` at ``s = L`` is the non-redundant set: a finite ``T`` at a pole forces the first
integral ``V`` to vanish, after which ``T(L) = 0`` is automatic.)

Poles
-----
At a pole the equations are singular (``1/r``).  Near ``s = 0`` (``r ~ s``, intrinsic data
constant) the system is, to leading order, the Euler system ``s y' = A y + b s`` for
``y = (rt, psit, H, Q)``; its local solutions are ``y = s g_p + sum_i a_i xi_i s^lam_i``
with ``(I - A) g_p = b`` and ``(lam_i, xi_i)`` the eigenpairs of ``A``: the *indicial
exponents*, which come in pairs ``+-lam``.  Finite energy needs ``Re lam > 0``: a
two-parameter admissible family.  Classical model: ``lam = +-1`` (double), the regular
solution.  Large-bending model with ``eta != 0`` at the pole: ``lam = +-lam1, +-lam2`` with
``lam1 < 1 < lam2`` (Volvox: 0.908/1.093 posterior, 0.941/1.059 anterior), so the strains
behave like ``s^(lam1-1)`` and the paper's regular pole limits do not hold.

Two pole treatments (``pole_method``), both at an offset ``sigma`` from the pole:

* ``"series"`` (default): impose at ``s = sigma`` that ``y - sigma g_p`` lies in the
  admissible invariant subspace of ``A`` (2 linear conditions per pole); the cap
  ``[0, sigma]`` is added from the local solution, integrated exactly.  Error O(sigma^4).
* ``"regular"``: impose the paper's regularity conditions ``fs = fphi``, ``ks = kphi`` at
  ``s = sigma`` and add the cap as if the strains were constant.  Exact in the limit
  ``sigma -> 0`` only; for the large-bending model the error goes like
  ``sigma^(lam_i + lam_j)``, so results must be extrapolated (:func:`extrapolate_regular`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy.integrate import solve_bvp
from scipy.linalg import schur

from ..errors import InputError, SolverError
from ..problem.models import EnergyModel, get_model
from ..problem.scene import FREE, POLE, Scene

__all__ = ["ELResult", "PoleAnalysis", "solve_el", "continue_el", "extrapolate_regular",
           "pole_analysis", "stiffness_matrix", "resultants", "shell_resultants"]

PARTS = ("stretch", "couple", "bend")
POLE_METHODS = ("series", "regular")
DEFAULT_OFFSET = {"series": 1e-3, "regular": 1e-4}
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
        import casadi as ca

        self.scene, self.model, self.p = scene, model, dict(p)
        self.t = t = float(p["t"])
        self.scale = np.array([1.0, 1.0, t, t**3])
        sx = ca.SX.sym("s")
        _, z, psi = scene.midline(sx)
        self._mid = ca.Function("midline_d", [sx], [ca.jacobian(psi, sx), ca.jacobian(z, sx)])
        self._cache: dict = {}

    def geom(self, x):
        key = (x.size, x.tobytes())
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        g = self.scene.evaluate(x, self.p)
        g["C"] = stiffness_matrix(self.model, self.t, g["eta"])
        g["c1"] = g["f0s"] ** 2 * g["f0phi"]
        g["c2"] = g["f0s"] * g["f0phi"] ** 2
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
        dpsi, dz = self._mid.map(x.size)(x[None, :])
        g["dpsi"], g["dz"] = np.asarray(dpsi).ravel(), np.asarray(dz).ravel()
        if len(self._cache) > 8:
            self._cache.clear()
        self._cache[key] = g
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


# ---------------------------------------------------------------------------- result
@dataclass
class ELResult:
    """Solution of the Euler-Lagrange boundary-value problem.

    Arrays on the output grid ``s`` (the scene's fine sampling, poles included):
    ``rt, psit, fs, zt``.  ``fs`` at a pole is NaN where the local solution has a
    (weakly) singular strain there (large-bending model).  ``energy`` is E of eq:E2
    (C = 1), ``energy_split`` its stretch/couple/bend parts, ``d = zt(0) - z(0)`` with
    ``zt(L) = z(L)``.  ``exponents`` maps each pole to its indicial exponents; ``caps``
    gives the energies (per radian) and z increments of the pole caps ``[0, sigma]``.
    ``energy`` (and the parts) are 5-point Gauss-Legendre sums over the collocation
    intervals of the interpolant plus the caps; ``energy_quadrature`` is the same with 3
    points (a check of the quadrature error).
    Use :meth:`at` to evaluate the solution anywhere (caps included).
    """

    scene: str
    model: str
    params: dict
    s: np.ndarray
    rt: np.ndarray
    psit: np.ndarray
    fs: np.ndarray
    zt: np.ndarray
    energy: float
    energy_split: dict
    d: float
    success: bool
    message: str
    nodes: int
    seconds: float
    settings: dict
    exponents: dict = field(default_factory=dict)
    caps: dict = field(default_factory=dict)
    energy_quadrature: float = math.nan
    sol: object = field(default=None, repr=False)
    _problem: object = field(default=None, repr=False)
    _local: dict = field(default_factory=dict, repr=False)
    _znodes: np.ndarray = field(default=None, repr=False)
    _zpole: dict = field(default_factory=dict, repr=False)

    def at(self, s) -> dict[str, np.ndarray]:
        """``rt, psit, fs, zt, H, Q`` and strains ``es, ephi, Ks, Kphi`` at arclengths ``s``
        (solve_bvp's interpolant inside, the local pole solution in the caps)."""
        s = np.atleast_1d(np.asarray(s, float))
        a, b = self.sol.x[0], self.sol.x[-1]
        prob = self._problem
        out = {k: np.full(s.shape, np.nan) for k in
               ("rt", "psit", "H", "Q", "fs", "zt", "es", "ephi", "Ks", "Kphi")}
        inside = (s >= a) & (s <= b)
        if inside.any():
            si = s[inside]
            Y = prob.phys(si, self.sol.sol(si))
            ev = prob.eval(si, Y)
            for i, k in enumerate(("rt", "psit", "H", "Q")):
                out[k][inside] = Y[i]
            out["fs"][inside] = ev["fs"]
            xs = self.sol.x
            i = np.clip(np.searchsorted(xs, si, side="right") - 1, 0, xs.size - 2)
            _, evz = _gauss(prob, self.sol, xs[i], si, 5)
            out["zt"][inside] = self._znodes[i] + evz["zdot"]
            for i, k in enumerate(("es", "ephi", "Ks", "Kphi")):
                out[k][inside] = ev["X"][i]
        for end, loc in self._local.items():
            pa = loc.pa
            mask = (s < a) if end == 0 else (s > b)
            if not mask.any():
                continue
            dist = np.abs(s[mask] - pa.s_pole)
            Y = _from_local(pa, loc.state(dist))
            X = loc.strains(dist)
            for i, k in enumerate(("rt", "psit", "H", "Q")):
                out[k][mask] = Y[i]
            for i, k in enumerate(("es", "ephi", "Ks", "Kphi")):
                out[k][mask] = X[i]
            out["fs"][mask] = pa.f0s * (1 + X[0])
            dz = loc.dz(dist)
            out["zt"][mask] = self._zpole[end] + (dz if end == 0 else -dz)
        return out

    def summary(self) -> dict:
        return {"scene": self.scene, "model": self.model, "energy": self.energy,
                "energy_split": dict(self.energy_split), "d": self.d,
                "success": self.success, "nodes": self.nodes, "seconds": self.seconds,
                "pole_method": self.settings.get("pole_method"),
                "pole_offset": self.settings.get("pole_offset"),
                "exponents": {k: [float(np.real(v)) for v in e]
                              for k, e in self.exponents.items()}}


# ---------------------------------------------------------------------------- mesh, guess
def _initial_mesh(scene: Scene, p, a: float, b: float, ends) -> np.ndarray:
    L = scene.length
    pts = [np.linspace(a, b, 201)]
    for i, end in enumerate(ends):
        if end != POLE:
            continue
        off = a if i == 0 else L - b
        q = off * 1.25 ** np.arange(0, 80)
        q = q[q < 0.3 * L]
        pts.append(q if i == 0 else L - q)
    for pos, width in scene.feature_list(p):
        pts.append(pos + width * np.linspace(-10, 10, 101))
    x = np.unique(np.concatenate(pts))
    x = x[(x >= a) & (x <= b)]
    x = np.unique(np.concatenate([[a], x, [b]]))
    keep = np.concatenate([[True], np.diff(x) > 1e-12 * L])
    return x[keep]


def _guess_state(prob: _Problem, x, guess) -> np.ndarray:
    """Initial unknowns on mesh ``x``: from a previous ELResult (its interpolant and local
    pole solutions), from a shape (dict or object with s, rt, psit, fs[, sm]) or, if None,
    the undeformed midline with the intrinsic stretches (rt = f0phi r, psit = psi,
    fs = f0s)."""
    from scipy.integrate import cumulative_trapezoid
    from scipy.interpolate import CubicSpline

    geo = prob.geom(x)
    Y = np.zeros((NY, x.size))
    if isinstance(guess, ELResult):
        g = guess.at(x)
        Y[0], Y[1], Y[2], Y[3] = g["rt"], g["psit"], g["H"], g["Q"]
        if not np.all(np.isfinite(Y[:4])):
            raise InputError("guess ELResult gives non-finite state on the new mesh")
    else:
        if guess is None:
            rt, psi, fs = geo["f0phi"] * geo["r"], geo["psi"].copy(), geo["f0s"].copy()
        else:
            get = (lambda k: guess[k]) if isinstance(guess, Mapping) else \
                (lambda k: getattr(guess, k))
            sg = np.asarray(get("s"), float)
            rt = np.interp(x, sg, np.asarray(get("rt"), float))
            psi = np.interp(x, sg, np.asarray(get("psit"), float))
            try:
                sm = np.asarray(get("sm"), float)
            except (KeyError, AttributeError):
                sm = sg
            fsv = np.asarray(get("fs"), float)
            ok = np.isfinite(fsv)
            fs = np.interp(x, sm[ok], fsv[ok])
        dpsi = CubicSpline(x, psi)(x, 1)
        f0s, f0p, c1, c2 = geo["f0s"], geo["f0phi"], geo["c1"], geo["c2"]
        X = np.array([fs / f0s - 1, rt / (geo["r"] * f0p) - 1,
                      (dpsi - f0s * geo["k0s"]) / c1,
                      (np.sin(psi) / geo["r"] - f0p * geo["k0phi"]) / c2])
        n = np.einsum("ijk,jk->ik", geo["C"], X)
        Y[0], Y[1] = rt, psi
        Y[3] = geo["r"] * n[2] / c1
        H0 = geo["r"][0] * n[0][0] / (f0s[0] * np.cos(psi[0]))
        Y[2] = H0 + cumulative_trapezoid(n[1] / f0p, x, initial=0.0)
    return prob.unphys(x, Y)


# ---------------------------------------------------------------------------- solver
def solve_el(scene: Scene, model, params: Mapping[str, float] | None = None, *,
             guess=None, tol: float = 1e-9, max_nodes: int = 200000,
             pole_offset: float | Sequence[float] | None = None,
             pole_method: str = "series", check: bool = True, verbose: int = 0,
             **kw) -> ELResult:
    """Solve the Euler-Lagrange equations of ``E = 2 pi int e2d r ds`` with ``solve_bvp``.

    Parameters
    ----------
    scene, model
        A :class:`~casshell.scene.Scene` (or name) and an energy model (or name).
    params
        Scene parameters (resolved with ``scene.resolve``); keywords in ``kw`` are merged.
    guess
        ``None`` (the undeformed midline with the intrinsic stretches), a previous
        :class:`ELResult`, or a shape with ``s, rt, psit, fs`` (dict or object, e.g. a
        :class:`casshell.Solution`; ``fs`` on ``sm`` if it has one).
    tol, max_nodes, verbose
        Passed to ``solve_bvp`` (``tol`` bounds its relative collocation residual;
        ``bc_tol`` is set to ``tol`` too); the tolerance is tightened in stages
        (1e-6, 1e-8, ``tol``), each from the previous mesh.  For the Volvox cases E and d
        change by < 2e-11 (relative) between tol = 1e-9 and 1e-10.
    pole_offset
        Distance ``sigma`` of the computational ends from each pole (one number or a
        pair); default 1e-3 for ``"series"``, 1e-4 for ``"regular"``.
    pole_method
        ``"series"`` (admissible local manifold, exact caps) or ``"regular"`` (the paper's
        regularity conditions at the offset; needs extrapolation for large bending).
    check
        Raise :class:`~casshell.errors.SolverError` if solve_bvp fails (otherwise return
        the result with ``success=False``).
    """
    from ..problem.scenes import get_scene

    t0 = time.perf_counter()
    scene = get_scene(scene)
    model = get_model(model)
    p = scene.resolve(dict(params or {}), **kw)
    scene.check_intrinsic(p)
    model.check(scene, p)
    if pole_method not in POLE_METHODS:
        raise InputError(f"pole_method must be one of {POLE_METHODS}, not {pole_method!r}")
    L = scene.length
    ends = scene.ends
    if pole_offset is None:
        pole_offset = DEFAULT_OFFSET[pole_method]
    offs = np.broadcast_to(np.asarray(pole_offset, float), (2,)).copy()
    for i, end in enumerate(ends):
        if end == FREE:
            offs[i] = 0.0
        elif not (0 < offs[i] < 0.1 * L):
            raise InputError(f"pole_offset {offs[i]!r} must be in (0, {0.1 * L:g})")
    a, b = float(offs[0]), float(L - offs[1])
    prob = _Problem(scene, model, p)
    poles = {i: pole_analysis(scene, model, p, i, prob.scale)
             for i, end in enumerate(ends) if end == POLE}
    xab = {0: np.array([a]), 1: np.array([b])}

    def pole_bc(pa: PoleAnalysis, Ys, sig):
        if pole_method == "series":
            Yl = _to_local(pa, Ys[:4])
            return pa.W.T @ ((Yl - sig * pa.g_p) / pa.scale)
        x = xab[pa.end]
        ev = prob.eval(x, Ys[:, None])
        fs, dpsi = ev["fs"][0], ev["dpsi"][0]
        r = float(prob.geom(x)["r"][0])
        return np.array([fs - Ys[0] / r, dpsi / fs - np.sin(Ys[1]) / Ys[0]])

    def free_bc(Ys):
        return np.array([Ys[2] / prob.t, Ys[3] / prob.t**3])

    def bc(ya, yb):
        res = []
        for i, yy in ((0, ya), (1, yb)):
            Ys = prob.phys(xab[i], yy[:, None])[:, 0]
            res.append(pole_bc(poles[i], Ys, offs[i]) if i in poles else free_bc(Ys))
        return np.concatenate(res)

    x = _initial_mesh(scene, p, a, b, ends)
    y = _guess_state(prob, x, guess)
    # tighten the tolerance in stages, each starting from the previous mesh and solution:
    # a direct jump to a small tol from a coarse mesh can make solve_bvp refine without end
    stages = [q for q in (1e-6, 1e-8) if q > 10 * tol] + [tol]
    niter = 0
    for stage_tol in stages:
        with np.errstate(all="ignore"):
            sol = solve_bvp(prob.fun, bc, x, y, fun_jac=prob.fun_jac, tol=stage_tol,
                            max_nodes=max_nodes, verbose=verbose, bc_tol=stage_tol)
        niter += int(sol.niter)
        if not sol.success:
            break
        x, y = sol.x, sol.y
    ok = bool(sol.success) and bool(np.all(np.isfinite(sol.y)))
    msg = str(sol.message)
    if not sol.success and stage_tol != tol:
        msg = f"{msg} (at the intermediate tolerance {stage_tol:g})"
    if ok:
        ok, why = _sanity(prob, sol)
        if not ok:
            msg = f"{msg}; but {why}"
    if not ok and check:
        rms = np.max(sol.rms_residuals) if sol.rms_residuals is not None else math.nan
        raise SolverError(
            f"solve_bvp failed for scene {scene.name!r}, model {model.name!r} "
            f"(pole_method={pole_method!r}, pole_offset={tuple(float(o) for o in offs)}, "
            f"tol={tol:g}): {msg} (status {sol.status}, {sol.x.size} nodes, "
            f"max rms residual {rms:.3g})")
    res = _postprocess(scene, model, p, prob, sol, poles, offs, pole_method, ok, msg)
    res.seconds = time.perf_counter() - t0
    res.settings.update(tol=tol, max_nodes=max_nodes, pole_method=pole_method,
                        pole_offset=tuple(float(o) for o in offs), iterations=niter,
                        tol_stages=tuple(stages))
    return res


def _sanity(prob, sol):
    Y = prob.phys(sol.x, sol.y)
    if np.any(Y[0, 1:-1] <= 0):
        return False, "the solution has rt <= 0 inside (not a valid shell)"
    ev = prob.eval(sol.x, Y)
    if np.any(ev["fs"] <= 0):
        return False, "the solution has fs <= 0 (not a valid shell)"
    return True, ""


def _gauss(prob, sol, lo, hi, npts, parts=False):
    """Integrals over ``[lo_j, hi_j]`` of ``r e2d`` (and its parts) and ``fs sin psit`` on
    the interpolant, by ``npts``-point Gauss-Legendre quadrature (one value per interval)."""
    xg, wg = np.polynomial.legendre.leggauss(npts)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    h = hi - lo
    sq = (0.5 * (lo + hi)[:, None] + 0.5 * h[:, None] * xg[None, :]).ravel()
    wq = 0.5 * h[:, None] * wg[None, :]
    ev = prob.eval(sq, prob.phys(sq, sol.sol(sq)), parts=parts)
    keys = ("e2d_r", "zdot") + (PARTS if parts else ())
    return sq, {k: np.sum(wq * ev[k].reshape(h.size, npts), axis=1) for k in keys}


def _postprocess(scene, model, p, prob, sol, poles, offs, pole_method, ok, msg) -> ELResult:
    L = scene.length
    xs = sol.x
    a, b = xs[0], xs[-1]
    Yend = {0: prob.phys(xs[:1], sol.y[:, :1])[:, 0], 1: prob.phys(xs[-1:], sol.y[:, -1:])[:, 0]}
    caps, local = {}, {}
    for i, pa in poles.items():
        sig = offs[i]
        Ys = Yend[i]
        Yl = _to_local(pa, Ys[:4])
        loc = _LocalSolution(pa, Yl, sig)
        local[i] = loc
        if pole_method == "series":
            caps[i] = loc.cap()
        else:   # regular: constant strains on the cap, psi_loc linear
            x = np.array([a if i == 0 else b])
            ev = prob.eval(x, Ys[:, None])
            X = ev["X"][:, 0]
            c = {k: 0.5 * X @ (pa.C * m) @ X * sig**2 / 2 for k, m in _MASKS.items()}
            c["dz"] = float(ev["fs"][0] * np.sin(Yl[1]) * sig / 2)
            caps[i] = c
    cap_e = sum(sum(c[k] for k in PARTS) for c in caps.values())
    # Gauss-Legendre quadrature on every collocation interval of the interpolant
    n5, ev5 = _gauss(prob, sol, xs[:-1], xs[1:], 5, parts=True)
    energy = 2 * math.pi * (float(np.sum(ev5["e2d_r"])) + cap_e)
    split = {k: float(2 * math.pi * (np.sum(ev5[k]) + sum(c[k] for c in caps.values())))
             for k in PARTS}
    _, ev3 = _gauss(prob, sol, xs[:-1], xs[1:], 3)
    e_quad = 2 * math.pi * (float(np.sum(ev3["e2d_r"])) + cap_e)
    # d: zt(0) - z(0) with zt(L) = z(L); zt at the nodes from the interval integrals
    zint = ev5["zdot"]
    gz = prob.geom(np.array([0.0, L]))["z"]
    dz_caps = {i: c["dz"] for i, c in caps.items()}
    zt_b = gz[1] - dz_caps.get(1, 0.0)
    znodes = zt_b - np.concatenate([np.cumsum(zint[::-1])[::-1], [0.0]])
    zt_a = znodes[0]
    zt_0 = zt_a - dz_caps.get(0, 0.0)
    d = zt_0 - gz[0]
    res = ELResult(scene=scene.name, model=model.name, params=dict(p), s=np.empty(0),
                   rt=np.empty(0), psit=np.empty(0), fs=np.empty(0), zt=np.empty(0),
                   energy=float(energy), energy_split=split, d=float(d), success=bool(ok),
                   message=msg, nodes=int(xs.size), seconds=0.0, settings={}, caps=caps,
                   energy_quadrature=float(e_quad),
                   exponents={("s=0" if i == 0 else "s=L"): pa.exponents
                              for i, pa in poles.items()},
                   sol=sol, _problem=prob, _local=local, _znodes=znodes,
                   _zpole={0: float(zt_0), 1: float(gz[1])})
    # output grid
    s = scene.sample(p)
    s = np.unique(np.concatenate([s[(s > a) & (s < b)], [a, b]]))
    g = res.at(s)
    rt, psit, fs, zt = g["rt"], g["psit"], g["fs"], g["zt"]
    if 0 in poles:
        s = np.concatenate([[0.0], s]); rt = np.concatenate([[0.0], rt])
        psit = np.concatenate([[poles[0].psi_pole], psit])
        fs = np.concatenate([[local[0].fs_limit()], fs]); zt = np.concatenate([[zt_0], zt])
    if 1 in poles:
        s = np.concatenate([s, [L]]); rt = np.concatenate([rt, [0.0]])
        psit = np.concatenate([psit, [poles[1].psi_pole]])
        fs = np.concatenate([fs, [local[1].fs_limit()]])
        zt = np.concatenate([zt, [float(gz[1])]])
    res.s, res.rt, res.psit, res.fs, res.zt = s, rt, psit, fs, zt
    return res


# ---------------------------------------------------------------------------- helpers
def continue_el(scene, model, params: Mapping[str, float] | None = None, *, name: str = "k",
                start: float = 0.0, steps: int = 6, guess=None, min_step: float | None = None,
                step_tol: float = 1e-6, step_max_nodes: int = 40000,
                return_path: bool = False, **kw):
    """Natural-parameter continuation in ``name`` from ``start`` to ``params[name]``.

    Solves at ``start`` (from ``guess``), then steps towards the target, each solve using
    the previous solution as its guess, with the loose ``step_tol``/``step_max_nodes``; a
    failed step is halved (down to ``min_step``, default 1e-3 of the range), a successful
    one grows by 1.5.  The target is finally solved with the requested ``tol`` (and the
    other keywords of :func:`solve_el`).  Returns the final :class:`ELResult` (and the list
    of the intermediate results if ``return_path``).
    """
    from ..problem.scenes import get_scene

    scene = get_scene(scene)
    solve_kw = {k: kw.pop(k) for k in list(kw) if k in (
        "tol", "max_nodes", "pole_offset", "pole_method", "verbose")}
    step_kw = {**solve_kw, "tol": max(step_tol, solve_kw.get("tol", 1e-9)),
               "max_nodes": min(step_max_nodes, solve_kw.get("max_nodes", 200000))}
    p = scene.resolve(dict(params or {}), **kw)
    target = p[name]
    span = target - start
    if min_step is None:
        min_step = 1e-3 * max(abs(span), 1e-12)
    step = span / max(int(steps), 1)
    t0 = time.perf_counter()
    cur = solve_el(scene, model, {**p, name: start}, guess=guess, **step_kw)
    val, path = start, [cur]
    while val != target:
        nxt = target if abs(target - val) <= abs(step) * (1 + 1e-9) else val + step
        try:
            cur = solve_el(scene, model, {**p, name: nxt}, guess=path[-1], **step_kw)
        except SolverError as err:
            step /= 2
            if abs(step) < min_step:
                raise SolverError(f"continuation in {name} stalled at {name} = {val:g} "
                                  f"(step {2 * step:g}): {err}") from None
            continue
        path.append(cur)
        val = nxt
        step *= 1.5
    final = solve_el(scene, model, p, guess=path[-1], **solve_kw)
    final.settings["continuation"] = [r.params[name] for r in path]
    final.seconds = time.perf_counter() - t0
    return (final, path) if return_path else final


def extrapolate_regular(scene, model, params: Mapping[str, float] | None = None, *,
                        sigmas: Sequence[float] = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5),
                        max_powers: int = 3, guess=None, **kw) -> dict:
    """``"regular"`` pole treatment at several offsets, extrapolated to ``sigma -> 0``.

    Imposing the regular conditions at the offset sigma excites the inadmissible local
    modes with amplitudes ~ sigma^(lam_i + lam_j) and misses ~ sigma^(lam_i + 1) of the
    cap's z increment (``lam`` the admissible exponents of each pole); with the O(sigma^2)
    of the classical case this gives the candidate powers
    ``{lam_i + lam_j} | {lam_i + 1} | {2}``.  E(sigma) and d(sigma) are fitted by least
    squares with ``E0 + sum_q c_q sigma^q`` over the smallest candidate powers (at most
    ``max_powers`` and ``len(sigmas) - 2``).  Returns a dict with the extrapolated
    ``energy`` and ``d``, the raw values, the powers used and the per-sigma results.
    """
    from ..problem.scenes import get_scene

    scene = get_scene(scene)
    solve_kw = {k: kw.pop(k) for k in list(kw) if k in ("tol", "max_nodes", "verbose")}
    p = scene.resolve(dict(params or {}), **kw)
    t0 = time.perf_counter()
    # every offset starts from one series solution (its local pole solutions give a good
    # guess in the caps; a regular solution would not)
    base = guess if isinstance(guess, ELResult) and guess.settings.get("pole_method") == \
        "series" else solve_el(scene, model, p, guess=guess, tol=1e-8,
                               max_nodes=solve_kw.get("max_nodes", 200000))
    results = [solve_el(scene, model, p, guess=base, pole_method="regular", pole_offset=sig,
                        **solve_kw) for sig in sigmas]
    lams = [np.real(v[2:]) for v in results[-1].exponents.values()]
    cand = {2.0}
    for lam in lams:
        cand |= {float(x + y) for x in lam for y in lam} | {float(x + 1) for x in lam}
    cand = sorted(cand)
    powers = [cand[0]]
    for q in cand[1:]:          # drop (numerically) repeated powers
        if q - powers[-1] > 1e-6:
            powers.append(q)
    powers = powers[:max(1, min(max_powers, len(sigmas) - 2))]
    sig = np.asarray(sigmas, float)
    M = np.column_stack([np.ones_like(sig)] + [sig**q for q in powers])
    out = {"sigmas": list(sig), "powers": powers, "results": results}
    for key, vals in (("energy", [r.energy for r in results]), ("d", [r.d for r in results])):
        v = np.asarray(vals)
        coef, *_ = np.linalg.lstsq(M, v, rcond=None)
        out[key] = float(coef[0])
        out[key + "_raw"] = list(v)
        out[key + "_coef"] = list(coef[1:])
    out["seconds"] = time.perf_counter() - t0
    out["nodes"] = max(r.nodes for r in results)
    return out
