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
residual that stops tight tolerances at small pole offsets.  (The continuation in d below
does carry zt; measured there, with the initial mesh free of near-coincident nodes, it
reaches the same tolerances as solve_el: 1e-10 at pole offsets 1e-3 to 1e-5; both stop
at 1e-11.)

Boundary conditions: 4 for the 4 mechanical unknowns, 2 at each end (a pole: the
admissibility conditions below, which encode ``rt -> 0``, ``psit -> psi(pole)`` and finite
energy; a free edge: ``H = Q = 0``).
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

Continuation in d (folds, coexisting equilibria)
-----------------------------------------------
A branch followed in k (:func:`continue_el`) cannot pass a fold of k(d).  In
:func:`continue_el_in_d` the posterior displacement ``d`` is prescribed and ``k`` is an
unknown parameter of ``solve_bvp`` (``p = [k]``, one more boundary condition).  ``d`` is
an integral, ``d = z(L) - z(0) - int_0^L fs sin psit``, and solve_bvp takes only point
conditions, so ``zeta = int_a^s fs sin psit`` is carried as a fifth component
(``zeta' = fs sin psit``) with ``zeta(a) = 0`` and
``z(L) - z(0) - zeta(b) - cap_0 - cap_1 = d`` (the caps' z increments from the local pole
solutions): 6 conditions for 5 components and 1 parameter.  Alternatives: a root search on
d(k) with the k solver fails at the folds themselves (d(k) has infinite slope there);
imposing d through an axial force would solve a different (loaded) problem.  Carrying zeta
costs nothing measurable: the prescribed-d and the k solutions agree to ~1e-15 in d and
~3e-14 in k at the same point (tol 1e-10), and it reaches the same tolerances as solve_el
(the round-off floor noted above did not appear; what had stopped tight tolerances,
here and in solve_el, was a pair of initial nodes 1.1e-6 apart, now merged in
:func:`_initial_mesh`).  ``dF/dk`` in the Newton matrix is a central difference (k enters
through the intrinsic geometry only; :class:`~casshell.verify.el_system._ParamProblem`).
The pole data must not depend on k (checked; for Volvox k reaches the poles only through
tanh tails ~ e^-70).

:func:`el_fold` solves the extended system of a fold directly: ``F(y; k) = 0`` with the
linearisation at fixed k, ``F_y(y; k) y1 = 0``, ``y1`` normalised by ``zeta1(b) = -1``
(10 components, k unknown, 11 conditions), started from two prescribed-d solutions about
the guess (``y1`` their secant).  A quadratic fold is a regular solution of this system, so
k and d come out to the collocation accuracy; an extremum search on samples of k(d) loses
accuracy in d because k is flat there (a perturbation dk of the samples moves the vertex by
~ dk / (|k''| h) for spacing h, and the quartic fit's truncation grows with h): the
``"vertex"`` method is kept as a check.  Error estimates: the change between the last two
tolerance stages (10 tol -> tol) and when the pole offset is doubled.
:func:`el_equilibria_at` reaches each guessed d by continuation in d and then solves at the
given k with :func:`solve_el` (d released), with the branch slope dk/dd from prescribed-d
solves at ``d +- h``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy.integrate import solve_bvp

from ..errors import InputError, SolverError
from ..problem.models import get_model
from ..problem.scene import FREE, POLE, Scene
from ..problem.scenes import get_scene
from .el_system import (_MASKS, NY, PoleAnalysis, _LocalSolution, _ParamProblem, _Problem,
                        _from_local, _to_local,
                        pole_analysis, resultants, shell_resultants, stiffness_matrix)

__all__ = ["ELResult", "ELFold", "ELEquilibrium", "PoleAnalysis", "solve_el", "continue_el",
           "continue_el_in_d", "el_fold", "el_equilibria_at", "extrapolate_regular",
           "pole_analysis", "stiffness_matrix", "resultants", "shell_resultants"]

PARTS = ("stretch", "couple", "bend")
POLE_METHODS = ("series", "regular")
DEFAULT_OFFSET = {"series": 1e-3, "regular": 1e-4}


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
    """Uniform points, points graded towards each pole and points across each feature;
    points closer than a tenth of the finest of these spacings to a kept point are dropped.
    (Two sets can place points ~1e-6 apart, e.g. 1.508 of the uniform set and
    1.50800112 of a feature at s0 = 1.5: on so short an interval round-off in y,
    ``eps |y| / h``, exceeds a 1e-10 residual tolerance, and solve_bvp then refines there
    without end.)"""
    L = scene.length
    pts = [np.linspace(a, b, 201)]
    gaps = [(b - a) / 200]
    for i, end in enumerate(ends):
        if end != POLE:
            continue
        off = a if i == 0 else L - b
        q = off * 1.25 ** np.arange(0, 80)
        q = q[q < 0.3 * L]
        pts.append(q if i == 0 else L - q)
        gaps.append(0.25 * off)
    for pos, width in scene.feature_list(p):
        pts.append(pos + width * np.linspace(-10, 10, 101))
        gaps.append(0.2 * width)
    x = np.unique(np.concatenate(pts))
    x = x[(x > a) & (x < b)]
    thr = max(0.1 * min(g for g in gaps if g > 0), 1e-12 * L)
    kept = [a]
    for xi in x:
        if xi - kept[-1] >= thr:
            kept.append(xi)
    if b - kept[-1] < thr and len(kept) > 1:
        kept.pop()
    kept.append(b)
    return np.array(kept)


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


# ---------------------------------------------------------------------------- ends
class _Ends:
    """The computational ends ``a = sigma_0``, ``b = L - sigma_1``, the pole analyses and
    the boundary conditions (shared by :func:`solve_el` and the continuation in ``d``)."""

    def __init__(self, scene: Scene, model, p, prob: _Problem, pole_offset, pole_method):
        if pole_method not in POLE_METHODS:
            raise InputError(f"pole_method must be one of {POLE_METHODS}, not {pole_method!r}")
        L = scene.length
        if pole_offset is None:
            pole_offset = DEFAULT_OFFSET[pole_method]
        offs = np.broadcast_to(np.asarray(pole_offset, float), (2,)).copy()
        for i, end in enumerate(scene.ends):
            if end == FREE:
                offs[i] = 0.0
            elif not (0 < offs[i] < 0.1 * L):
                raise InputError(f"pole_offset {offs[i]!r} must be in (0, {0.1 * L:g})")
        self.scene, self.method, self.offs = scene, pole_method, offs
        self.a, self.b = float(offs[0]), float(L - offs[1])
        self.xab = {0: np.array([self.a]), 1: np.array([self.b])}
        self.poles = {i: pole_analysis(scene, model, p, i, prob.scale)
                      for i, end in enumerate(scene.ends) if end == POLE}

    def _pole(self, prob, pa: PoleAnalysis, Ys):
        sig = self.offs[pa.end]
        if self.method == "series":
            Yl = _to_local(pa, Ys[:4])
            return pa.W.T @ ((Yl - sig * pa.g_p) / pa.scale)
        x = self.xab[pa.end]
        ev = prob.eval(x, Ys[:4, None])
        fs, dpsi = ev["fs"][0], ev["dpsi"][0]
        r = float(prob.geom(x)["r"][0])
        return np.array([fs - Ys[0] / r, dpsi / fs - np.sin(Ys[1]) / Ys[0]])

    def mech(self, prob, ya, yb):
        """The 4 mechanical conditions (2 per end) on the solver unknowns at a and b."""
        res = []
        for i, yy in ((0, ya), (1, yb)):
            Ys = prob.phys(self.xab[i], yy[:NY, None])[:, 0]
            res.append(self._pole(prob, self.poles[i], Ys) if i in self.poles
                       else np.array([Ys[2] / prob.t, Ys[3] / prob.t**3]))
        return np.concatenate(res)

    def mech_lin(self, prob, ya1, yb1):
        """The same conditions linearised (exactly: they are affine in the state for the
        series treatment and at a free edge) in the direction (ya1, yb1)."""
        if self.method != "series":
            raise InputError("the fold system needs pole_method='series' (its end "
                             "conditions are affine in the state)")
        res = []
        for i, yy in ((0, ya1), (1, yb1)):
            Y1 = yy[:NY] * prob.scale
            if i in self.poles:
                pa = self.poles[i]
                Yl = Y1.copy() if i == 0 else np.array([Y1[0], -Y1[1], -Y1[2], Y1[3]])
                res.append(pa.W.T @ (Yl / pa.scale))
            else:
                res.append(np.array([Y1[2] / prob.t, Y1[3] / prob.t**3]))
        return np.concatenate(res)

    def cap_dz(self, prob, i, Ys) -> float:
        """z increment of the pole cap ``[0, sigma]`` at end i (as in _postprocess)."""
        if i not in self.poles:
            return 0.0
        pa, sig = self.poles[i], self.offs[i]
        Yl = _to_local(pa, Ys[:4])
        if self.method == "series":
            return float(_LocalSolution(pa, Yl, sig).dz(sig))
        ev = prob.eval(self.xab[i], Ys[:4, None])
        return float(ev["fs"][0] * np.sin(Yl[1]) * sig / 2)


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
    t0 = time.perf_counter()
    scene = get_scene(scene)
    model = get_model(model)
    p = scene.resolve(dict(params or {}), **kw)
    scene.check_intrinsic(p)
    model.check(scene, p)
    if pole_method not in POLE_METHODS:
        raise InputError(f"pole_method must be one of {POLE_METHODS}, not {pole_method!r}")
    prob = _Problem(scene, model, p)
    ends = _Ends(scene, model, p, prob, pole_offset, pole_method)
    offs, a, b, poles = ends.offs, ends.a, ends.b, ends.poles

    def bc(ya, yb):
        return ends.mech(prob, ya, yb)

    x = _initial_mesh(scene, p, a, b, scene.ends)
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



# ---------------------------------------------------------------------------- continuation in d
class _SolView:
    """The first ``n`` components of a solve_bvp solution, as _postprocess and ELResult.at
    use it; ``full`` is the whole solution (with the carried z component, the null vector
    of a fold system and the unknown parameter ``p``)."""

    def __init__(self, sol, n=NY):
        self.full, self.n = sol, n
        self.x, self.y = sol.x, sol.y[:n]
        for k in ("p", "status", "message", "success", "niter", "rms_residuals"):
            setattr(self, k, getattr(sol, k, None))

    def sol(self, s):
        return self.full.sol(s)[:self.n]


@dataclass
class _State:
    """Solver unknowns (rows: the 4 mechanical ones and zeta; for a fold also their
    linearised copies) on mesh x, and the parameter k."""

    x: np.ndarray
    y: np.ndarray
    k: float


class _DContext:
    """What stays fixed along a continuation in d: scene, model, other parameters, the ends,
    and the problems with the parameter ``name`` unknown (plain and fold-extended)."""

    def __init__(self, scene, model, p, name, pole_offset, pole_method):
        self.scene, self.model, self.p, self.name = scene, model, dict(p), name
        if name not in p:
            raise InputError(f"scene {scene.name!r} has no parameter {name!r}")
        if name == "t":
            raise InputError("continuation in d with the thickness t unknown is not supported")
        self.pole_offset, self.pole_method = pole_offset, pole_method
        self.base = _Problem(scene, model, p)
        self.ends = _Ends(scene, model, p, self.base, pole_offset, pole_method)
        self.pp = _ParamProblem(self.base, name)
        self.ppf = _ParamProblem(self.base, name, fold=True)
        self.ppf._probs = self.pp._probs                 # one geometry cache for both
        # the pole analyses (exponents, admissible subspaces) are computed once: they must
        # not depend on the unknown parameter (Volvox: k reaches the poles only through
        # tanh tails ~ e^-70, below round-off)
        k0 = float(p[name])
        for i, pa in self.ends.poles.items():
            for kk in (k0 - 1.0, k0 + 1.0):
                q = pole_analysis(scene, model, {**p, name: kk}, i, self.base.scale)
                if not (np.allclose(q.A, pa.A, rtol=1e-13, atol=1e-13)
                        and np.allclose(q.b, pa.b, rtol=1e-13, atol=1e-13)):
                    raise InputError(f"the pole data at s = {pa.s_pole:g} depend on {name!r}: "
                                     f"continuation in d with {name!r} unknown is not "
                                     f"supported for this scene")
        gz = self.base.geom(np.array([0.0, scene.length]))["z"]
        self.z0, self.zL = float(gz[0]), float(gz[1])

    def with_offset(self, pole_offset) -> "_DContext":
        return _DContext(self.scene, self.model, self.p, self.name, pole_offset,
                         self.pole_method)

    def d_of(self, prob, ya, yb) -> float:
        """d = zt(0) - z(0) with zt(L) = z(L), from the carried component and the caps."""
        e = self.ends
        Ya = prob.phys(e.xab[0], ya[:NY, None])[:, 0]
        Yb = prob.phys(e.xab[1], yb[:NY, None])[:, 0]
        return self.zL - e.cap_dz(prob, 1, Yb) - yb[NY] - e.cap_dz(prob, 0, Ya) - self.z0

    # boundary conditions ----------------------------------------------------------------
    def bc_d(self, d_target):
        def bc(ya, yb, p):
            prob = self.pp.at(p[0])
            return np.concatenate([self.ends.mech(prob, ya, yb), [ya[NY]],
                                   [self.d_of(prob, ya, yb) - d_target]])
        return bc

    def bc_fold(self, ya, yb, p):
        n5 = NY + 1
        prob = self.pp.at(p[0])
        return np.concatenate([self.ends.mech(prob, ya, yb), [ya[NY]],
                               self.ends.mech_lin(prob, ya[n5:], yb[n5:]), [ya[n5 + NY]],
                               [yb[n5 + NY] + 1.0]])

    # states ----------------------------------------------------------------------------
    def state_of(self, res: ELResult) -> _State:
        """The state of a result: a prescribed-d or fold result's own solution; for a
        solve_el result its mesh (or solve_el's initial mesh if its ends differ) with zeta
        from its zt."""
        full = getattr(res.sol, "full", None)
        if full is not None and "d_carried" in res.settings and full.x[0] == self.ends.a \
                and full.x[-1] == self.ends.b:
            return _State(full.x, full.y[:NY + 1], float(full.p[0]))
        e = self.ends
        x = res.sol.x
        if x[0] != e.a or x[-1] != e.b:
            x = _initial_mesh(self.scene, self.p, e.a, e.b, self.scene.ends)
            y4 = _guess_state(self.base, x, res)
        else:
            y4 = res.sol.y[:NY]
        zt = res.at(x)["zt"]
        return _State(x, np.vstack([y4, (zt - zt[0])[None, :]]), float(res.params[self.name]))


def _run_stages(fun, jac, bc, x, y, k, stages, max_nodes, verbose):
    """solve_bvp with the tolerance tightened in stages, each from the previous mesh (as in
    solve_el).  Returns the last solution and the list of (stage_tol, sol) that succeeded."""
    done, p, sol = [], np.array([float(k)]), None
    for st in stages:
        with np.errstate(all="ignore"):
            sol = solve_bvp(fun, bc, x, y, p=p, fun_jac=jac, tol=st, max_nodes=max_nodes,
                            verbose=verbose, bc_tol=st)
        if not sol.success or not np.all(np.isfinite(sol.y)):
            break
        done.append((st, sol))
        x, y, p = sol.x, sol.y, sol.p
    return sol, done


def _stages(tol, extra=()):
    return sorted({q for q in (1e-6, 1e-8) + tuple(extra) if q > tol} | {tol}, reverse=True)


def _finish(ctx: _DContext, sol, ok, msg, settings, t0) -> ELResult:
    k = float(sol.p[0])
    prob = ctx.pp.at(k)
    view = _SolView(sol)
    if ok:
        ok, why = _sanity(prob, view)
        if not ok:
            msg = f"{msg}; but {why}"
    res = _postprocess(ctx.scene, ctx.model, {**ctx.p, ctx.name: k}, prob, view,
                       ctx.ends.poles, ctx.ends.offs, ctx.ends.method, ok, msg)
    res.seconds = time.perf_counter() - t0
    res.settings.update(pole_method=ctx.ends.method,
                        pole_offset=tuple(float(o) for o in ctx.ends.offs), unknown=ctx.name,
                        d_carried=float(ctx.d_of(prob, sol.y[:, 0], sol.y[:, -1])),
                        **settings)
    return res


def _solve_d(ctx: _DContext, d_target: float, st: _State, tol: float, max_nodes: int,
             verbose: int = 0, stages=None, check: bool = True) -> ELResult:
    """One solve at prescribed d (the parameter unknown) from the state st."""
    t0 = time.perf_counter()
    y = st.y[:NY + 1]
    stages = _stages(tol) if stages is None else stages
    sol, done = _run_stages(ctx.pp.fun, ctx.pp.fun_jac, ctx.bc_d(d_target), st.x, y, st.k,
                            stages, max_nodes, verbose)
    ok = len(done) == len(stages)
    msg = str(sol.message)
    if not ok and done:
        msg = f"{msg} (after the tolerance {done[-1][0]:g})"
    if not ok and check:
        raise SolverError(f"prescribed-d solve failed at d = {d_target:.10g} ({ctx.name} "
                          f"from {st.k:.10g}, tol={tol:g}): {msg} (status {sol.status}, "
                          f"{sol.x.size} nodes)")
    return _finish(ctx, sol, ok, msg, {"d_target": float(d_target), "tol": tol,
                                       "max_nodes": max_nodes, "tol_stages": tuple(stages),
                                       "iterations": sum(int(s.niter) for _, s in done)}, t0)


def _march(ctx: _DContext, path: list, d_to: float, ctl: dict) -> None:
    """Natural continuation in d (prescribed-d solves at the loose ``step_tol``) from
    path[-1] to ``d_to``, appending each solution to path.  Predictor: secant in (state, k)
    through the last two prescribed-d solutions, on the last mesh.  A failed step is halved
    (down to ``min_step``), a successful one grows by 1.5 (up to ``max_step``)."""
    def d_of(r):
        return r.settings.get("d_target", r.d)

    step = math.copysign(ctl["step"], d_to - d_of(path[-1]))
    while d_of(path[-1]) != d_to:
        d_cur = d_of(path[-1])
        nxt = d_to if abs(d_to - d_cur) <= abs(step) * (1 + 1e-9) else d_cur + step
        st = ctx.state_of(path[-1])
        if len(path) >= 2 and "d_target" in path[-2].settings and "d_target" in path[-1].settings:
            prev = path[-2]
            sp = ctx.state_of(prev)
            yp = prev.sol.full.sol(st.x)[:NY + 1]
            c = (nxt - d_cur) / (d_cur - d_of(prev))
            st = _State(st.x, st.y + c * (st.y - yp), st.k + c * (st.k - sp.k))
        try:
            res = _solve_d(ctx, nxt, st, ctl["step_tol"], ctl["step_max_nodes"], ctl["verbose"])
        except SolverError as err:
            step /= 2
            if abs(step) < ctl["min_step"]:
                raise SolverError(f"continuation in d stalled at d = {d_cur:.10g} "
                                  f"(step {2 * step:g}): {err}") from None
            continue
        path.append(res)
        step = math.copysign(min(abs(step) * 1.5, ctl["max_step"]), step)
    ctl["step"] = abs(step)


def _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method, step_tol,
             step_max_nodes, kw):
    """Resolve the scene and parameters, build the context and the start of the path (a
    solve_el result at k0, or the given ELResult)."""
    scene = get_scene(scene)
    model = get_model(model)
    p = scene.resolve(dict(params or {}), **kw)
    if isinstance(guess, ELResult):
        p[name] = float(guess.params[name])
        start = guess
    else:
        if k0 is not None:
            p[name] = float(k0)
        start = None
    scene.check_intrinsic(p)
    model.check(scene, p)
    ctx = _DContext(scene, model, p, name, pole_offset, pole_method)
    if start is None:
        start = solve_el(scene, model, p, guess=guess, tol=step_tol, max_nodes=step_max_nodes,
                         pole_offset=pole_offset, pole_method=pole_method)
    return ctx, start


def continue_el_in_d(scene, model, params: Mapping[str, float] | None = None,
                     d_values: Sequence[float] = (), *, name: str = "k", k0: float | None = None,
                     guess=None, tol: float = 1e-10, max_nodes: int = 200000,
                     pole_offset: float | Sequence[float] | None = None,
                     pole_method: str = "series", step: float = 0.05, max_step: float = 0.1,
                     min_step: float = 1e-4, step_tol: float = 1e-6, step_max_nodes: int = 40000,
                     verbose: int = 0, return_path: bool = False, **kw):
    """Euler-Lagrange solutions at prescribed posterior displacements ``d``, with the scene
    parameter ``name`` (default ``k``) found: continuation in d, which goes round folds of
    ``k(d)``.

    Starts from ``guess`` if it is an :class:`ELResult` (any k), else from
    :func:`solve_el` at ``k0`` (default ``params[name]``; ``guess`` then is solve_el's
    guess); marches through ``d_values`` in the given order (natural continuation in d
    with a secant predictor, at the loose ``step_tol``/``step_max_nodes``; steps from
    ``step``, x1.5 on success up to ``max_step``, halved on failure down to ``min_step``)
    and solves each ``d_values[i]`` with ``tol`` (staged 1e-6, 1e-8, tol as solve_el).

    Returns the list of :class:`ELResult`, one per d value: ``params[name]`` is the
    parameter found, ``d`` the displacement from the quadrature of the solution (as
    solve_el), ``settings["d_target"]`` the prescribed one and ``settings["d_carried"]``
    the one of the carried component (the two differ by the collocation error, ~tol).
    With ``return_path`` also the loose-tolerance path (list of ELResult).
    """
    ctx, start = _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method,
                          step_tol, step_max_nodes, kw)
    ctl = dict(step=step, max_step=max_step, min_step=min_step, step_tol=step_tol,
               step_max_nodes=step_max_nodes, verbose=verbose)
    path, out = [start], []
    for dv in d_values:
        _march(ctx, path, float(dv), ctl)
        out.append(_solve_d(ctx, float(dv), ctx.state_of(path[-1]), tol, max_nodes, verbose))
    return (out, path) if return_path else out


# ---------------------------------------------------------------------------- folds
@dataclass
class ELFold:
    """A fold (turning point) of the parameter ``name`` along a branch, from the
    Euler-Lagrange equations.  ``value``: the parameter at the fold (e.g. k), ``d`` and
    ``energy`` there (quadrature of the solution, as solve_el); ``error_value``,
    ``error_d``, ``error_energy``: error estimates (see :func:`el_fold`; their parts in
    ``error_parts``); ``result``: the ELResult at the fold; ``d_carried``: d from the
    carried z component (differs from ``d`` by the collocation error)."""

    value: float
    d: float
    energy: float
    error_value: float
    error_d: float
    error_energy: float
    method: str
    result: ELResult = field(repr=False)
    d_carried: float = math.nan
    error_parts: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    seconds: float = 0.0


def _fold_solve(ctx: _DContext, st: _State, tol, max_nodes, verbose, stages):
    """The extended (fold) system from state st (10 rows: y, y1), k unknown.  Returns the
    ELResult of each successful stage."""
    t0 = time.perf_counter()
    sol, done = _run_stages(ctx.ppf.fun, ctx.ppf.fun_jac, ctx.bc_fold, st.x, st.y, st.k, stages,
                            max_nodes, verbose)
    if len(done) != len(stages):
        msg = str(sol.message)
        raise SolverError(f"fold system failed at tol {stages[len(done)]:g} "
                          f"({ctx.name} from {st.k:.10g}): {msg} (status {sol.status}, "
                          f"{sol.x.size} nodes)")
    # postprocess the last two stages only (the last one and the error estimate)
    return [_finish(ctx, s, True, str(s.message),
                    {"tol": q, "max_nodes": max_nodes, "fold": True,
                     "iterations": int(s.niter)}, t0) for q, s in done[-2:]]


def el_fold(scene, model, params: Mapping[str, float] | None = None,
            d_guess: float | Sequence[float] = 1.0, *, name: str = "k", k0: float | None = None,
            guess=None, tol: float = 1e-10, method: str = "extended", h: float | None = None,
            error: bool = True, max_nodes: int = 200000,
            pole_offset: float | Sequence[float] | None = None, pole_method: str = "series",
            step: float = 0.05, max_step: float = 0.1, step_tol: float = 1e-6,
            step_max_nodes: int = 40000, verbose: int = 0, **kw) -> ELFold:
    """Locate the fold of ``name`` (k) along the branch near ``d_guess`` (a number, or a
    bracket ``(d_lo, d_hi)`` that must contain the fold), from the Euler-Lagrange equations.

    The branch is reached by continuation in d (:func:`continue_el_in_d`, from ``guess``
    or from solve_el at ``k0``).  ``method``:

    * ``"extended"`` (default): the fold is solved for directly, as a regular solution of
      the extended system ``F(y; k) = 0``, ``F_y(y; k) y1 = 0`` (the linearisation at
      fixed k has a null vector at a fold; ``y1`` normalised by ``zeta1(b) = -1``), with k
      unknown; the initial null vector is the secant ``(y(d + h) - y(d - h)) / 2h`` of two
      prescribed-d solutions.  At a quadratic fold this system is nonsingular, so k and d
      are obtained to the collocation accuracy (~tol), with no loss from the flatness of
      k(d) (an extremum search on samples of k(d) with errors dk locates d only to
      ~sqrt(dk/|k''|) by golden section, ~dk/(|k''| h) plus the fit's truncation by a
      fitted vertex at spacing h).
    * ``"vertex"``: the extremum of k(d) from prescribed-d solves (5 points, spacing h,
      quartic interpolant), re-centred and repeated with spacing h/2: a check with no
      null vector.

    Error estimate: ``extended``: the larger of the change between the last two tolerance
    stages (10 tol -> tol, each from the previous mesh; always) and, with ``error=True``,
    the change when the pole offset is doubled (a second fold solve); ``vertex``: the change
    between the two spacings.  The parts are in ``error_parts``.  Measured for the Volvox
    S-curves at tol 1e-10: tolerance part <= 5e-13, pole-offset part <= 4e-10 (k) and
    3e-10 (d); tol 1e-8 gives the same folds to 3e-12.
    """
    t0 = time.perf_counter()
    if method not in ("extended", "vertex"):
        raise InputError(f"method must be 'extended' or 'vertex', not {method!r}")
    if h is None:
        h = 1e-2 if method == "extended" else 2e-3
    bracket = None
    if np.ndim(d_guess) == 1:
        bracket = tuple(sorted(float(v) for v in d_guess))
        if len(bracket) != 2:
            raise InputError("d_guess must be a number or a bracket (d_lo, d_hi)")
        d_c = 0.5 * (bracket[0] + bracket[1])
    else:
        d_c = float(d_guess)
    ctx, start = _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method,
                          step_tol, step_max_nodes, kw)
    ctl = dict(step=step, max_step=max_step, min_step=1e-4, step_tol=step_tol,
               step_max_nodes=step_max_nodes, verbose=verbose)
    path = [start]
    if method == "vertex":
        fold = _vertex(ctx, path, d_c, h, tol, max_nodes, ctl)
    else:
        # secant null vector from two loose prescribed-d solutions about d_c
        d_lo, d_hi = d_c - h, d_c + h
        first, second = (d_lo, d_hi) if abs(d_lo - start.d) < abs(d_hi - start.d) else (d_hi, d_lo)
        _march(ctx, path, first, ctl)
        r1 = path[-1]
        _march(ctx, path, d_c, ctl)
        rc = path[-1]
        _march(ctx, path, second, ctl)
        r2 = path[-1]
        sc = ctx.state_of(rc)
        y1s = [r.sol.full.sol(sc.x)[:NY + 1] for r in (r1, r2)]
        dd = r2.settings["d_target"] - r1.settings["d_target"]
        y1 = (y1s[1] - y1s[0]) / dd
        y1 = y1 / -y1[NY, -1]
        st = _State(sc.x, np.vstack([sc.y, y1]), sc.k)
        stages = _stages(tol, (10 * tol,))
        res = _fold_solve(ctx, st, tol, max_nodes, verbose, stages)
        best = res[-1]
        parts = {}
        if len(res) >= 2:
            prev = res[-2]
            parts["tol"] = {"value": abs(best.params[name] - prev.params[name]),
                            "d": abs(best.d - prev.d), "energy": abs(best.energy - prev.energy),
                            "from_tol": prev.settings["tol"]}
        if error:
            offs2 = tuple(2 * o for o in ctx.ends.offs)
            ctx2 = ctx.with_offset(offs2)
            st2 = _inner_state(ctx2, best)
            alt = _fold_solve(ctx2, st2, tol, max_nodes, verbose, _stages(tol))[-1]
            parts["pole_offset"] = {"value": abs(alt.params[name] - best.params[name]),
                                    "d": abs(alt.d - best.d),
                                    "energy": abs(alt.energy - best.energy),
                                    "pole_offset": offs2}
        err = {q: max([p_[q] for p_ in parts.values()], default=math.nan)
               for q in ("value", "d", "energy")}
        fold = ELFold(value=float(best.params[name]), d=best.d, energy=best.energy,
                      error_value=err["value"], error_d=err["d"], error_energy=err["energy"],
                      method="extended", result=best, d_carried=best.settings["d_carried"],
                      error_parts=parts,
                      settings={"tol": tol, "h": h, "pole_method": pole_method,
                                "pole_offset": best.settings["pole_offset"],
                                "tol_stages": tuple(stages), "nodes": best.nodes})
    if bracket is not None and not bracket[0] <= fold.d <= bracket[1]:
        raise SolverError(f"the fold found at d = {fold.d:.10g} ({name} = {fold.value:.10g}) "
                          f"is outside the bracket {bracket}")
    fold.seconds = time.perf_counter() - t0
    return fold


def _inner_state(ctx2: _DContext, res: ELResult) -> _State:
    """The state of a prescribed-d or fold result for the ends of ctx2 (inside the
    result's own interval): its interpolant at its nodes there and at the new ends, with
    the carried component re-referenced to the new a (and a fold's null vector
    re-normalised)."""
    full = res.sol.full
    a, b = ctx2.ends.a, ctx2.ends.b
    if a < full.x[0] or b > full.x[-1]:
        raise InputError("the new computational interval must lie inside the old one")
    x = full.x[(full.x - a > 1e-9) & (b - full.x > 1e-9)]
    x = np.concatenate([[a], x, [b]])
    y = full.sol(x)
    y[NY] = y[NY] - y[NY][0]
    if y.shape[0] > NY + 1:
        j = NY + 1 + NY
        y[j] = y[j] - y[j][0]
        y[NY + 1:] = y[NY + 1:] / -y[j][-1]
    return _State(x, y, float(full.p[0]))


def _vertex(ctx, path, d_c, h, tol, max_nodes, ctl) -> ELFold:
    """Extremum of k(d): quartic through 5 prescribed-d solves at d_c + h (-2..2), vertex,
    then again about the vertex with h/2."""
    name = ctx.name
    fits = []
    centre = d_c
    for hh in (h, h / 2):
        ds = centre + hh * np.arange(-2, 3)
        order = ds if abs(ds[0] - path[-1].settings.get("d_target", path[-1].d)) <= \
            abs(ds[-1] - path[-1].settings.get("d_target", path[-1].d)) else ds[::-1]
        sols = {}
        for dv in order:
            _march(ctx, path, float(dv), ctl)
            sols[float(dv)] = _solve_d(ctx, float(dv), ctx.state_of(path[-1]), tol, max_nodes,
                                       ctl["verbose"])
        ks = np.array([sols[float(dv)].params[name] for dv in ds])
        xi = (ds - centre) / hh
        c = np.polyfit(xi, ks, 4)
        r = np.roots(np.polyder(c))
        r = r[np.abs(r.imag) < 1e-12].real
        if r.size == 0:
            raise SolverError(f"no extremum of {name}(d) near d = {centre:g}")
        v = r[np.argmin(np.abs(r))]
        fits.append((centre + hh * v, float(np.polyval(c, v)), sols))
        centre = centre + hh * v
    dv, kv, sols = fits[-1]
    # the ELResult at the vertex
    _march(ctx, path, float(dv), ctl)
    res = _solve_d(ctx, float(dv), ctx.state_of(path[-1]), tol, max_nodes, ctl["verbose"])
    parts = {"spacing": {"value": abs(fits[1][1] - fits[0][1]), "d": abs(fits[1][0] - fits[0][0]),
                         "h": (h, h / 2)}}
    return ELFold(value=kv, d=float(dv), energy=res.energy, error_value=parts["spacing"]["value"],
                  error_d=parts["spacing"]["d"], error_energy=math.nan, method="vertex",
                  result=res, d_carried=res.settings["d_carried"], error_parts=parts,
                  settings={"tol": tol, "h": h, "k_at_vertex_solve": res.params[name],
                            "pole_method": ctx.ends.method})


# ---------------------------------------------------------------------------- coexisting equilibria
@dataclass
class ELEquilibrium:
    """An Euler-Lagrange equilibrium at a given parameter value on a multivalued branch.

    ``value`` (k), ``d``, ``energy``: of ``result`` (a :func:`solve_el` result at that k);
    ``dk_dd``: the slope of the branch there, from prescribed-d solves at ``d +- h``.  Where
    the branch starts stable (the undeformed side) and has simple folds, the number of
    unstable directions changes by one at each fold, so on an S-curve ``dk_dd > 0`` marks
    the stable parts and ``dk_dd < 0`` the unstable middle (an inference from the branch,
    not a second-variation computation).  ``error_d``, ``error_energy``: estimates (see
    :func:`el_equilibria_at`), their parts in ``error_parts``."""

    value: float
    d: float
    energy: float
    dk_dd: float
    error_d: float
    error_energy: float
    d_guess: float
    result: ELResult = field(repr=False)
    error_parts: dict = field(default_factory=dict)
    seconds: float = 0.0


def el_equilibria_at(scene, model, params: Mapping[str, float] | None = None,
                     value: float = 5.0, d_guesses: Sequence[float] = (), *, name: str = "k",
                     k0: float | None = None, guess=None, tol: float = 1e-10,
                     error: bool = True, h: float = 1e-3, max_nodes: int = 200000,
                     pole_offset: float | Sequence[float] | None = None,
                     pole_method: str = "series", step: float = 0.05, max_step: float = 0.1,
                     step_tol: float = 1e-6, step_max_nodes: int = 40000, verbose: int = 0,
                     **kw) -> list[ELEquilibrium]:
    """The equilibria at ``name = value`` (k) near each of ``d_guesses``, along one branch.

    The branch is followed by continuation in d (:func:`continue_el_in_d`, from ``guess`` or
    from solve_el at ``k0``; through the guesses in the given order); at each guess the
    prescribed-d solution (whose k differs from ``value``) is the guess of
    :func:`solve_el` at ``name = value`` (d released, k fixed).  A solution that lands
    nearer another guess than its own raises :class:`SolverError`.

    Error estimate (``error=True``): the larger of the change from ``10 tol`` to ``tol``
    (two solve_el runs from the same guess, each refining from its initial mesh) and the
    change when the pole offset is doubled.
    """
    ctx, start = _d_setup(scene, model, params, name, k0, guess, pole_offset, pole_method,
                          step_tol, step_max_nodes, kw)
    ctl = dict(step=step, max_step=max_step, min_step=1e-4, step_tol=step_tol,
               step_max_nodes=step_max_nodes, verbose=verbose)
    guesses = [float(v) for v in d_guesses]
    pk = {**ctx.p, name: float(value)}
    skw = dict(max_nodes=max_nodes, pole_offset=pole_offset, pole_method=pole_method,
               verbose=verbose)
    path, out = [start], []
    for i, dg in enumerate(guesses):
        t1 = time.perf_counter()
        _march(ctx, path, dg, ctl)
        rg = path[-1]
        res = solve_el(ctx.scene, ctx.model, pk, guess=rg, tol=tol, **skw)
        others = [abs(res.d - g) for j, g in enumerate(guesses) if j != i]
        if others and abs(res.d - dg) >= min(others):
            raise SolverError(f"the solve at {name} = {value:g} from d = {dg:g} converged to "
                              f"d = {res.d:.10g}, nearer another guess")
        st = ctx.state_of(res)
        kp, km = (_solve_d(ctx, res.d + sgn * h, st, tol, max_nodes, verbose).params[name]
                  for sgn in (1, -1))
        parts = {}
        if error:
            loose = solve_el(ctx.scene, ctx.model, pk, guess=rg, tol=10 * tol, **skw)
            parts["tol"] = {"d": abs(loose.d - res.d), "energy": abs(loose.energy - res.energy),
                            "from_tol": 10 * tol}
            offs2 = tuple(2 * o for o in ctx.ends.offs)
            alt = solve_el(ctx.scene, ctx.model, pk, guess=res, tol=tol,
                           **{**skw, "pole_offset": offs2})
            parts["pole_offset"] = {"d": abs(alt.d - res.d), "energy": abs(alt.energy - res.energy),
                                    "pole_offset": offs2}
        out.append(ELEquilibrium(
            value=float(value), d=res.d, energy=res.energy, dk_dd=float((kp - km) / (2 * h)),
            error_d=max([q["d"] for q in parts.values()], default=math.nan),
            error_energy=max([q["energy"] for q in parts.values()], default=math.nan),
            d_guess=dg, result=res, error_parts=parts, seconds=time.perf_counter() - t1))
    return out
