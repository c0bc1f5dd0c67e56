"""The result of the Euler-Lagrange route (:mod:`casshell.verify.bvp`) and its
post-processing: :class:`ELResult` (the solution on the output grid, and evaluated anywhere,
the pole caps included), the sanity check of a ``solve_bvp`` solution, the Gauss-Legendre
quadrature of the energy and of z on its collocation intervals, and the assembly of a
result from a solution and its pole caps (:func:`_postprocess`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .el_energy import _MASKS
from .el_poles import _LocalSolution, _from_local, _to_local

__all__ = ["ELResult"]

PARTS = ("stretch", "couple", "bend")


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
