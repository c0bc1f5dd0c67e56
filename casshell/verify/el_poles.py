"""The local (Frobenius) analysis of the Euler-Lagrange equations at a pole, for
:mod:`casshell.verify.bvp`: the indicial exponents and the admissible subspace
(:class:`PoleAnalysis`, :func:`pole_analysis`), the maps between the physical state and the
local pole variables, and the admissible local solution on a pole cap
(:class:`_LocalSolution`: state, strains, the cap's energy and z increment).  See bvp.py's
docstring, "Poles"."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy.linalg import schur

from ..errors import InputError, SolverError
from ..problem.models import get_model
from ..problem.scene import Scene
from .el_energy import _MASKS, stiffness_matrix

__all__ = ["PoleAnalysis", "pole_analysis"]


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
