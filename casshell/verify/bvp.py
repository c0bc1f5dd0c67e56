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

Where it is
-----------
:mod:`~casshell.verify.el_energy` (the quadratic form and resultants),
:mod:`~casshell.verify.el_poles` (the local analysis at the poles),
:mod:`~casshell.verify.el_system` (the ODE system), :mod:`~casshell.verify.el_result`
(:class:`ELResult`, quadrature, post-processing), :mod:`~casshell.verify.el_solve`
(the ends and their conditions, :func:`solve_el`, :func:`continue_el`,
:func:`extrapolate_regular`), :mod:`~casshell.verify.el_prescribed_d` (the continuation in
d, :func:`continue_el_in_d`) and :mod:`~casshell.verify.el_folds` (:func:`el_fold`,
:func:`el_equilibria_at`).  This module gathers their public names.
"""
from __future__ import annotations

from .el_folds import ELEquilibrium, ELFold, el_equilibria_at, el_fold
from .el_poles import PoleAnalysis, pole_analysis
from .el_prescribed_d import continue_el_in_d
from .el_energy import resultants, shell_resultants, stiffness_matrix
from .el_result import ELResult
from .el_solve import continue_el, extrapolate_regular, solve_el
from . import el_system

__all__ = ["ELResult", "ELFold", "ELEquilibrium", "PoleAnalysis", "solve_el", "continue_el",
           "continue_el_in_d", "el_fold", "el_equilibria_at", "extrapolate_regular",
           "pole_analysis", "stiffness_matrix", "resultants", "shell_resultants"]

#: the ODE system, where it was imported from before the split (kept for callers of
#: ``casshell.verify.bvp._Problem``)
_Problem = el_system._Problem
