"""An independent stationarity (first-order KKT) check of a casshell solution.

casshell's own check (:meth:`casshell.discretisation.Discretisation.stationarity`) uses
the CasADi graph of the NLP it solved and the multipliers IPOPT returned.  This module
re-implements the discrete problem of the box scheme in numpy, from its written
definition (docs/model.md, the docstring of :mod:`casshell.discrete.boxscheme`), and asks whether
the returned unknowns are a stationary point of it, with multipliers of its own:

* unknowns ``x = [rt_0..rt_n, psit_0..psit_n, fs_0..fs_{n-1}]``; a pole end fixes
  ``rt = 0`` and ``psit = psi(pole)`` there (those unknowns are not free);
* on interval ``i`` (``h = s_{i+1} - s_i``, midpoint ``m``, ``x_m`` the average of the
  two nodal values): ``es = fs/f0s - 1``, ``ephi = rt_m/(r(m) f0phi) - 1``,
  ``Ks = ((psit_{i+1} - psit_i)/h - f0s k0s)/(f0s^2 f0phi)``,
  ``Kphi = (sin(psit_m)/r(m) - f0phi k0phi)/(f0s f0phi^2)``;
* energy ``E = 2 pi sum_i h r(m) e2d(m)``; constraints
  ``c_i = (rt_{i+1} - rt_i)/h - fs_i cos(psit_m) = 0``.

Only the midpoint geometry (:meth:`casshell.Scene.evaluate`) and the energy density with
its derivatives ``n_s, n_phi, m_s, m_phi`` (:meth:`casshell.EnergyModel.evaluate`) are
taken from casshell; the gradient ``g`` of ``E`` is assembled by the chain rule, the
constraint Jacobian ``A`` analytically, and the multipliers are the least-squares ones,
``lam = argmin ||g + A^T lam||`` (by default from the sparse augmented system
``[[a I, A^T], [A, 0]]`` with LU and iterative refinement, O(n); ``method="dense"`` uses
a QR least-squares solve of the dense ``A^T`` instead, for cross-checking).  The result
is independent of IPOPT's multipliers and of casshell's scaling of the NLP.

The measure
-----------
With ``r = g + A^T lam`` on the free unknowns,

    relative = max_j |r_j| / D_j,     D_j = max( mag_j, floor_j ),

i.e. ``||D^{-1}(g + A^T lam)||_inf``: the inf-norm of the residual, each entry in units
of its own natural size ``D_j`` (a diagonal scaling: the "scale" is per unknown).

* ``mag_j = sum_k |term_k(j)|`` runs over every individual contribution to entry ``j``
  (each cell's ``n_phi`` or ``n_s`` term, each cell's ``m_s`` and ``m_phi`` terms, each
  ``lam_i dc_i/dx_j``).  At a stationary point these terms cancel; ``mag_j`` is the size
  of the numbers that cancel, hence ``eps mag_j`` the rounding floor of that sum.
* ``floor_j = sum_cells w |dX/dx_j| . c + sum_i |dc_i/dx_j| Lam_i`` is the gradient
  entry that a unit strain (every ``|es|, |ephi|, |Ks|, |Kphi| <= 1``) would produce in
  the unknown's own cells, directly or through the multiplier it implies
  (``Lam_i = w c_s / f0s``, from the fs row ``w n_s/f0s = lam cos psit_m``), with
  ``c_k = sum_l |C_kl|`` from the moduli ``C`` of e2d and ``w = 2 pi h r``
  (:meth:`BoxProblem.unit_strain_floor`).  Strains are differences of O(1) numbers
  (``es = fs/f0s - 1``), so they carry absolute rounding errors ~eps and ``eps floor_j``
  is a second rounding floor, the one that matters where the moduli are huge (large
  bending, ``|eta| -> 1``), where the stresses vanish (the pure-stretch sphere,
  ``E = 0``), and in the psit rows of very thin shells (bending terms ~t^3 are then
  below the rounding of the stretching terms coupled in through the constraint).

So ``relative`` reads "the residual is what a strain error of size ``relative`` would
produce" (or "... ``relative`` of the cancelling terms"), independently of thickness,
mesh spacing, position (``r -> 0`` at a pole) and stiffness: indeed 1e-4 added to one
``rt`` or ``fs`` of a Volvox solution gives ``relative`` ~1e-5 to 1e-2.  (A caveat
of measuring in strain units: for very thin shells, t <~ 1e-5, errors in the directions
that only bending resists cost almost no strain and are hard to see.)

Why per unknown and not one global scale (``global_relative = ||r||_inf / max_j D_j``,
returned too, the form of casshell's own check): in a stiff scene ``max_j D_j`` comes
from the stiff cells and is orders of magnitude above ``D_j`` elsewhere, so a single
scale is blind where the shell is soft.  On Volvox, large bending, ``kb = -8.5,
w = 0.5``, ``max D / min D ~ 2e8``: 1e-4 added to ``psit`` at node 300 of 400 gives
``global_relative = 9e-10`` (it would pass) but ``relative = 2e-3``; and near the
constriction limit (``k = 8.533``, ``|eta| = 0.99996``) casshell's solutions, accepted by
its global measure at ~1e-13, have soft-region residuals up to ``relative = 2e-4``
(``tests/test_fuzz.py::test_near_constriction_solution_is_stationary_everywhere``);
re-solving them with a tighter IPOPT tolerance brings that down by 4 orders.

Threshold
---------
Measured on the Volvox scene at the default mesh (n = 400, adapted), casshell's
converged solutions give::

    kb = -2,   w = 0.2   classical      relative 2.0e-13
    kb = -2,   w = 0.2   large-bending  relative 1.0e-13
    kb = -8.5, w = 0.5   classical      relative 6.7e-14
    kb = -8.5, w = 0.5   large-bending  relative 6.8e-11

(``tests/test_fuzz.py::test_volvox_threshold_measurements``), and the random scenes of
the fuzz campaign (``benchmarks/fuzz_campaign.py``, 1000 cases, seed 0) reach at most
2.3e-10 on their 605 converged solutions (median 1e-14); adding 1e-4 to
one interior ``psit`` gives ``relative >= 1e-3`` anywhere on the midline (next to a
pole, a quarter, half, three quarters along).  ``THRESHOLD = 1e-7`` leaves two orders
of margin above the worst converged value and four below the smallest perturbation; it
is ten times casshell's own acceptance level (1e-8, on its global measure).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..problem.models import get_model
from ..problem.scene import POLE, Scene
from ..problem.scenes import get_scene
from ..solvers.newton import accept, rounding_floor as floor_rule

__all__ = ["THRESHOLD", "BoxProblem", "projected_gradient", "passes"]

#: a converged solution must have ``relative <= THRESHOLD`` (see module docstring)
THRESHOLD = 1e-7


@dataclass
class BoxProblem:
    """The discrete energy and constraints of the box scheme on one mesh, in numpy.

    ``h, r, f0s, f0phi, k0s, k0phi, eta`` are the per-interval data (interval lengths and
    midpoint geometry, arrays of length n), ``t`` the thickness; ``fixed`` is a boolean
    mask of the unknowns fixed by pole conditions and ``fixed_values`` their values.
    Unknowns ``x = [rt (n+1), psit (n+1), fs (n)]`` as in casshell.
    """

    nodes: np.ndarray
    model: object
    t: float
    h: np.ndarray
    r: np.ndarray
    f0s: np.ndarray
    f0phi: np.ndarray
    k0s: np.ndarray
    k0phi: np.ndarray
    eta: np.ndarray
    fixed: np.ndarray
    fixed_values: np.ndarray

    @classmethod
    def from_scene(cls, scene: Scene, model, nodes, params: Mapping[str, float]) -> "BoxProblem":
        nodes = np.asarray(nodes, dtype=float)
        n = len(nodes) - 1
        sm = 0.5 * (nodes[1:] + nodes[:-1])
        g = scene.evaluate(sm, params)
        fixed = np.zeros(3 * n + 2, dtype=bool)
        values = np.zeros(3 * n + 2)
        for end, j in zip(scene.ends, (0, n)):
            if end == POLE:
                psi = float(scene.evaluate(nodes[j], params)["psi"][0])
                fixed[j] = fixed[n + 1 + j] = True
                values[j], values[n + 1 + j] = 0.0, psi
        return cls(nodes=nodes, model=get_model(model), t=float(params["t"]),
                   h=np.diff(nodes), r=g["r"], f0s=g["f0s"], f0phi=g["f0phi"],
                   k0s=g["k0s"], k0phi=g["k0phi"], eta=g["eta"],
                   fixed=fixed, fixed_values=values)

    # ------------------------------------------------------------------ layout
    @property
    def n(self) -> int:
        return len(self.h)

    def split(self, x):
        n = self.n
        x = np.asarray(x, dtype=float).ravel()
        return x[: n + 1], x[n + 1: 2 * n + 2], x[2 * n + 2:]

    # ------------------------------------------------------------------ pieces
    def strains(self, x):
        R, P, F = self.split(x)
        Pm = 0.5 * (P[1:] + P[:-1])
        Rm = 0.5 * (R[1:] + R[:-1])
        es = F / self.f0s - 1.0
        ephi = Rm / (self.r * self.f0phi) - 1.0
        Ks = ((P[1:] - P[:-1]) / self.h - self.f0s * self.k0s) / (self.f0s**2 * self.f0phi)
        Kphi = (np.sin(Pm) / self.r - self.f0phi * self.k0phi) / (self.f0s * self.f0phi**2)
        return es, ephi, Ks, Kphi

    def density(self, x) -> dict:
        es, ephi, Ks, Kphi = self.strains(x)
        return self.model.evaluate(es, ephi, Ks, Kphi, self.t, self.eta)

    def cell_energies(self, x) -> np.ndarray:
        return 2.0 * math.pi * self.h * self.r * self.density(x)["total"]

    def energy(self, x) -> float:
        return float(np.sum(self.cell_energies(x)))

    def constraints(self, x) -> np.ndarray:
        R, P, F = self.split(x)
        Pm = 0.5 * (P[1:] + P[:-1])
        return (R[1:] - R[:-1]) / self.h - F * np.cos(Pm)

    # ------------------------------------------------------------------ derivatives
    def gradient_terms(self, x):
        """Per-cell contributions to dE/dx, as (indices, values) pairs: the stretching,
        m_s and m_phi terms are kept apart so that their cancellation can be measured."""
        n = self.n
        R, P, F = self.split(x)
        d = self.density(x)
        w = 2.0 * math.pi * self.h * self.r
        Pm = 0.5 * (P[1:] + P[:-1])
        iR0, iR1 = np.arange(n), np.arange(1, n + 1)
        iP0, iP1 = n + 1 + iR0, n + 1 + iR1
        iF = 2 * n + 2 + np.arange(n)
        tR = w * d["n_phi"] * 0.5 / (self.r * self.f0phi)
        tF = w * d["n_s"] / self.f0s
        tKs = w * d["m_s"] / (self.h * self.f0s**2 * self.f0phi)
        tKphi = w * d["m_phi"] * 0.5 * np.cos(Pm) / (self.r * self.f0s * self.f0phi**2)
        return [(iR0, tR), (iR1, tR), (iF, tF), (iP0, -tKs), (iP1, tKs),
                (iP0, tKphi), (iP1, tKphi)]

    def stiffness_rows(self) -> np.ndarray:
        """``c_k = sum_l |C_kl|`` per cell, shape (4, n): the largest ``|dE2d/dX_k|`` for
        a unit strain (every ``|X_l| <= 1``), with ``C`` the Hessian of e2d in
        ``X = (es, ephi, Ks, Kphi)`` (e2d is quadratic, so ``n = C X``)."""
        n = self.n
        cols = []
        for l in range(4):
            X = [np.zeros(n) for _ in range(4)]
            X[l] = np.ones(n)
            d = self.model.evaluate(*X, self.t, self.eta)
            cols.append(np.vstack([d["n_s"], d["n_phi"], d["m_s"], d["m_phi"]]))
        return sum(np.abs(c) for c in cols)

    def unit_strain_floor(self, x) -> np.ndarray:
        """Per unknown: ``sum_cells w |dX/dx_j| . c + sum_i |dc_i/dx_j| Lam_i``, the gradient
        entry that a unit strain in its cells could produce, directly or through the
        multiplier it implies (``Lam_i = w c_s / f0s``, from the fs row).  Strains are
        differences of O(1) numbers (``es = fs/f0s - 1``), so their rounding error is
        absolute, ~eps, and eps times this floor is the rounding floor of the entry."""
        n = self.n
        R, P, F = self.split(x)
        Pm = 0.5 * (P[1:] + P[:-1])
        c = self.stiffness_rows()
        w = 2.0 * math.pi * self.h * self.r
        fR = w * c[1] * 0.5 / (self.r * self.f0phi)
        fF = w * c[0] / self.f0s
        fP = w * (c[2] / (self.h * self.f0s**2 * self.f0phi)
                  + c[3] * 0.5 * np.abs(np.cos(Pm)) / (self.r * self.f0s * self.f0phi**2))
        out = np.zeros(3 * n + 2)
        for idx, val in ((np.arange(n), fR), (np.arange(1, n + 1), fR),
                         (n + 1 + np.arange(n), fP), (n + 2 + np.arange(n), fP),
                         (2 * n + 2 + np.arange(n), fF)):
            np.add.at(out, idx, val)
        # the multiplier of a unit strain, lam_i ~ fF_i (the fs row: w n_s/f0s = lam cos):
        # through the constraint it reaches the rt and psit rows too
        rows, cols, vals = self.jacobian_entries(x)
        np.add.at(out, cols, np.abs(vals) * fF[rows])
        return out

    def gradient(self, x) -> np.ndarray:
        g = np.zeros(3 * self.n + 2)
        for idx, val in self.gradient_terms(x):
            np.add.at(g, idx, val)
        return g

    def jacobian_entries(self, x):
        """Constraint Jacobian as (rows, cols, values) of its nonzeros (all unknowns)."""
        n = self.n
        R, P, F = self.split(x)
        Pm = 0.5 * (P[1:] + P[:-1])
        rows = np.arange(n)
        half = 0.5 * F * np.sin(Pm)
        blocks = [(rows, -1.0 / self.h), (rows + 1, 1.0 / self.h),
                  (n + 1 + rows, half), (n + 2 + rows, half),
                  (2 * n + 2 + rows, -np.cos(Pm))]
        r = np.concatenate([rows] * len(blocks))
        c = np.concatenate([b[0] for b in blocks])
        v = np.concatenate([b[1] for b in blocks])
        return r, c, v

    def jacobian(self, x, dense: bool = False):
        import scipy.sparse as sps

        r, c, v = self.jacobian_entries(x)
        A = sps.csr_matrix((v, (r, c)), shape=(self.n, 3 * self.n + 2))
        return A.toarray() if dense else A


def _least_squares_multipliers(At, g, method="sparse"):
    """lam minimising ||g + At lam|| (At: free unknowns x constraints, sparse csr)."""
    nf, m = At.shape
    if method not in ("sparse", "dense"):
        raise ValueError(f"method must be 'sparse' or 'dense', not {method!r}")
    if method == "dense":
        import scipy.linalg as sla

        lam = sla.lstsq(At.toarray(), -g, lapack_driver="gelsy")[0]
        return lam
    import scipy.sparse as sps
    import scipy.sparse.linalg as spl

    # augmented system [[a I, At], [At^T, 0]] [y; lam] = [-g; 0]: y = -(g + At lam)/a and
    # At^T (g + At lam) = 0, the normal equations, without forming them; a ~ size of At
    a = float(abs(At).max()) or 1.0
    K = sps.bmat([[a * sps.identity(nf), At], [At.T, None]], format="csc")
    lu = spl.splu(K)
    rhs = np.concatenate([-g, np.zeros(m)])
    sol = lu.solve(rhs)
    for _ in range(3):  # iterative refinement
        sol = sol + lu.solve(rhs - K @ sol)
    return sol[nf:]


def projected_gradient(sol, scene: Scene | None = None, method: str = "sparse") -> dict:
    """Independent stationarity check of a :class:`casshell.Solution` (module docstring).

    ``scene``: the scene, if not ``sol.scene``;
    ``method`` (``"sparse"`` or ``"dense"``) how the least-squares multipliers are found.
    Returns a dict with

    * ``relative``: ``max_j |g + A^T lam|_j / D_j`` over the free unknowns (module
      docstring; ``inf`` for a non-finite solution); a converged solution has
      ``relative <= THRESHOLD``; ``worst``: where it is attained;
    * ``absolute``: ``||g + A^T lam||_inf``; ``scale``: ``max_j D_j``;
      ``global_relative``: ``absolute / scale`` (a diagnostic: blind in soft regions
      of stiff scenes); ``worst_absolute``: where ``absolute`` is attained;
    * ``constraint``: ``max |c(x)|`` (compatibility residual per unit length);
    * ``boundary``: largest deviation of a pole-fixed unknown from its value;
    * ``energy``: E of the numpy re-implementation (agrees with ``sol.energy_mesh``);
      ``energy_magnitude``: the sum of |cell energies| (for relative comparisons);
    * ``lam``: the multipliers.  Locations are ``(block, index, s)`` with block one of
      ``"rt", "psit", "fs"``.
    """
    sc = get_scene(sol.scene if scene is None else scene)
    prob = BoxProblem.from_scene(sc, sol.model, sol.s, sol.params)
    n = prob.n
    x = np.concatenate([np.asarray(sol.rt, float), np.asarray(sol.psit, float),
                        np.asarray(sol.fs, float)])
    if x.size != 3 * n + 2:
        raise ValueError(f"solution has {x.size} unknowns, expected {3 * n + 2} for n={n}")
    out = {"relative": math.inf, "absolute": math.inf, "global_relative": math.inf,
           "scale": math.nan, "worst_absolute": None,
           "constraint": math.inf, "boundary": math.inf, "energy": math.nan,
           "energy_magnitude": math.nan, "worst": None, "lam": None}
    if not np.all(np.isfinite(x)):
        return out
    cells = prob.cell_energies(x)
    out["energy"] = float(np.sum(cells))
    out["energy_magnitude"] = float(np.sum(np.abs(cells)))
    c = prob.constraints(x)
    out["constraint"] = float(np.max(np.abs(c)))
    out["boundary"] = float(np.max(np.abs(x - prob.fixed_values)[prob.fixed], initial=0.0))

    free = ~prob.fixed
    terms = prob.gradient_terms(x)
    g = np.zeros(3 * n + 2)
    mag = np.zeros(3 * n + 2)
    for idx, val in terms:
        np.add.at(g, idx, val)
        np.add.at(mag, idx, np.abs(val))
    A = prob.jacobian(x)
    At = A.T.tocsr()[free]
    lam = _least_squares_multipliers(At, g[free], method)
    rows, cols, vals = prob.jacobian_entries(x)
    res = g + A.T @ lam
    np.add.at(mag, cols, np.abs(vals * lam[rows]))
    floor = prob.unit_strain_floor(x)
    scale = max(float(np.max(mag[free])), float(np.max(floor[free])))
    r_free = np.abs(res[free])
    if not np.all(np.isfinite(r_free)) or not math.isfinite(scale) or scale <= 0:
        return out
    local = r_free / np.maximum(mag[free], floor[free])

    def where(j):
        block, k = (("rt", j) if j <= n else ("psit", j - n - 1) if j <= 2 * n + 1
                    else ("fs", j - 2 * n - 2))
        s_at = float(sol.s[k]) if block != "fs" else float(0.5 * (sol.s[k] + sol.s[k + 1]))
        return block, k, s_at

    idx = np.flatnonzero(free)
    out["residual_free"] = res[free]  # signed, and its per-unknown units
    out["units_free"] = np.maximum(mag[free], floor[free])
    out.update(relative=float(np.max(local)), worst=where(int(idx[np.argmax(local)])),
               absolute=float(np.max(r_free)), scale=scale,
               global_relative=float(np.max(r_free)) / scale,
               worst_absolute=where(int(idx[np.argmax(r_free)])), lam=lam)
    return out


def passes(check: dict, threshold: float = THRESHOLD, constraint_tol: float = 1e-9,
           floor: float | None = None) -> bool:
    """Whether a :func:`projected_gradient` result shows a stationary, feasible point, by
    casshell's acceptance rule (:func:`casshell.solvers.newton.accept`) with this check's
    own tolerances: relative residual at most ``threshold`` (or, given the measured
    rounding ``floor``, within FLOOR_FACTOR of it), constraint at most ``constraint_tol``,
    and the pole values exact."""
    return check["boundary"] <= 1e-12 and accept(
        check["relative"], check["constraint"], None if floor is None else (lambda: floor),
        tol=threshold, residual_tol=constraint_tol).ok


def rounding_floor(sol, scene: Scene | None = None, trials: int = 3, ulps: float = 4.0,
                   seed: int = 0) -> float:
    """How much the residual of :func:`projected_gradient` moves, in its per-unknown
    units, when the solution is perturbed by a few ulps (random signs, boundary values
    kept): max_j |r_j(x') - r_j(x)| / D_j, the median of ``trials``
    (:func:`casshell.solvers.newton.rounding_floor`, the rule casshell's own check
    uses).  A residual below this level cannot be told apart from that of the exact
    discrete solution in double precision.  Near the constriction (|eta| -> 1, moduli
    ~ (1 - eta^2)^-2) and on fine meshes it exceeds THRESHOLD.  (It is the change, not
    the perturbed residual itself, so an unconverged point does not raise its own
    floor.)"""
    import dataclasses

    base = projected_gradient(sol, scene)
    if base.get("residual_free") is None:
        return math.inf
    n = len(sol.fs)
    x = np.concatenate([np.asarray(sol.rt, float), np.asarray(sol.psit, float),
                        np.asarray(sol.fs, float)])
    keep = np.array([0, n, n + 1, 2 * n + 1])  # the end values of rt and psit stay exact

    def change(xp):
        pert = projected_gradient(dataclasses.replace(
            sol, rt=xp[: n + 1], psit=xp[n + 1: 2 * n + 2], fs=xp[2 * n + 2:]), scene)
        if pert.get("residual_free") is None:
            return math.inf
        return float(np.max(np.abs(pert["residual_free"] - base["residual_free"])
                            / base["units_free"]))

    return floor_rule(change, x, trials, ulps, keep=keep, seed=seed)
