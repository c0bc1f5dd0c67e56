"""Non-axisymmetric stability: the second variation of the general shell energy in
azimuthal modes m = 0, 1, 2, ...

An axisymmetric equilibrium X0(s, phi) = (r(s) cos phi, r(s) sin phi, z(s)) is perturbed
by displacements u(s) cos(m phi) (radial), v(s) sin(m phi) (azimuthal) and w(s) cos(m phi)
(axial); for m = 0 the three fields do not depend on phi (v: torsion).  The Hessian of
the general (non-axisymmetric) energy is formed exactly by CasADi, node by node, in the
node's jet once per state for every m, and integrated exactly in phi in closed form
(:mod:`casshell.azimuthal.density`).  For m >= 1 the other parity (u sin, v cos, w sin)
has the same spectrum.  The spectra come from :mod:`casshell.azimuthal.spectrum` (no
dense eigensolver), the discretisation from :mod:`casshell.azimuthal.system`.

The energy is the model's own (:meth:`casshell.EnergyModel.general_density`; docs/model.md,
section 7e); the classical one is, in tensorial form,
t [tr E^2 + (tr E)^2] + t^3/12 [tr K^2 + (tr K)^2] per unit undeformed area, with the
strains written so that they reduce exactly to casshell's axisymmetric strains: in the
frame orthonormal for the intrinsic metric abar = diag(f0s^2, f0phi^2 r^2),
C = abar^-1/2 a abar^-1/2 (a the deformed metric), U = C^1/2, E = U - I, and
K = (U^-1/2 B U^-1/2 - B0) / (f0s f0phi) with B = abar^-1/2 b abar^-1/2 (b the deformed
second fundamental form) and B0 = diag(k0s, k0phi).

Discretisation in s: the displacements at the nodes of the equilibrium's mesh; X_s and
X_ss by the three-point differences of the (non-uniform) mesh, the density at the
interior nodes and the trapezoidal rule (the poles carry no area).  The equilibrium is
first solved again on this discretisation (Newton on the axisymmetric energy from the
given shape), so that rigid rotations are exact zero modes.  Regularity at a pole: m = 0,
u = v = 0 (w free); m = 1, w = 0 and v = -u (a uniform transverse displacement); m >= 2,
u = v = w = 0.  Eigenvalues are in the L2 metric of the displacements over the
undeformed surface (mesh independent), on the complement (in that metric) of the mode's
rigid motions: they are known in closed form, so they are removed exactly rather than
told apart from soft elastic modes by a threshold.  Their Rayleigh quotients are
evaluated from the discrete energy by forward-over-forward differentiation in their
direction (zero to rounding where the discretisation is invariant), and from the
assembled Hessian (zero only to its rounding, eps |H|).
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..continuation.branch import Branch
from ..continuation.equilibrium import as_solution
from ..discrete.boxscheme import get_discretisation
from ..errors import InputError, SolverError
from ..problem.arguments import modes_list
from ..progress import Progress
from ..results import ErrorEstimate, Solution, versions
from ..solvers.cascade import check_n
from .arguments import stability_input
from .density import general_density
from .results import BranchStability, Stability
from .spectrum import ModeSpectrum, mode_spectrum
from .system import MOVE_LIMIT, ModeSystem, system_of

__all__ = ["stability", "stability_along", "Stability", "BranchStability", "ModeSpectrum",
           "ModeSystem", "mode_spectrum", "system_of", "max_mode", "MODES_PER_INTERVAL"]


MODES_PER_INTERVAL = 0.5  # the largest m examined on a mesh of n intervals is n / 2: an
#                          azimuthal wavelength 2 pi r / m of at least four of its cells on
#                          a meridian of length ~ pi r (the meridional discretisation
#                          resolves no finer pattern; the phi-integral is exact for any m)


def max_mode(n: int) -> int:
    """The largest azimuthal wavenumber examined on a modes' mesh of n intervals
    (:data:`MODES_PER_INTERVAL`)."""
    return int(MODES_PER_INTERVAL * n)


def _modes_of(modes, n: int) -> list[int]:
    """The sorted distinct m of ``modes`` (an iterable of non-negative integers, none
    beyond :func:`max_mode` of the modes' mesh of n intervals)."""
    import itertools


    limit = max_mode(n)
    if isinstance(modes, range):  # (a huge range is judged by its ends, not listed)
        if len(modes[:1]) and max(modes[0], modes[-1]) > limit:
            raise InputError(f"modes up to m = {max(modes[0], modes[-1])} on a mesh of {n} "
                             f"intervals: at most m = {limit} (n / 2) is examined")
    cap = 100 * (limit + 1)  # (an endless iterable is refused, not listed)
    try:
        items = list(itertools.islice(modes, cap + 1))
    except TypeError:
        raise InputError(f"modes must be an iterable of non-negative integers (such as "
                         f"range(0, 4)), not {modes!r}") from None
    if not items or any(isinstance(m, (bool, np.bool_)) or not isinstance(m, (int, np.integer))
                        or m < 0 for m in items):
        raise InputError(f"modes must be non-negative integers, not {modes!r}")
    big = max(int(m) for m in items)
    if big > limit:
        raise InputError(f"modes up to m = {big} on a mesh of {n} intervals: at most "
                         f"m = {limit} (n / 2) is examined")
    if len(items) > cap:
        raise InputError(f"modes has more than {cap} entries")
    return sorted({int(m) for m in items})


def stability(scene, model=None, *, n: int | None = None, params=None, options=None,
              modes: int = 3, index: int = -1, eigenvalues: int = 8) -> Stability:
    """The stability of an axisymmetric equilibrium against perturbations of azimuthal
    wavenumber m = 0 ... ``modes`` (module docstring): the ``eigenvalues``
    smallest eigenvalues per m in the L2 metric, their number of negative ones and the
    rigid motions' Rayleigh quotients.

    ``scene``: a scene (a name or a :class:`casshell.Scene`), whose contact-free
    equilibrium under ``model`` (None: ``"large-bending"``, the default of every
    analysis) at ``params`` on ``n`` intervals (default 400) is solved first; or the equilibrium
    itself: a :class:`casshell.Solution` or a :class:`casshell.Branch` (its point
    ``index``, with states), or any other equilibrium the package returns (an
    equilibrium of :func:`casshell.equilibria`, a saved file:
    :func:`casshell.continuation.equilibrium.as_solution`), contact-free, of a closed
    shell, whose own model is used (``model`` None, or naming it) and
    ``n`` the intervals of the modes' mesh (default the equilibrium's).  ``modes``: the
    largest m (an int; a range or a sequence of m is converted), at most
    :func:`max_mode` (n / 2); ``eigenvalues`` fewer than the free amplitudes;
    ``options``: ``modes``, ``index``, ``eigenvalues`` as one mapping."""

    equilibrium, modes, index, n, eigenvalues = stability_input(
        scene, model, n, params, options, modes, index, eigenvalues)
    t0 = time.perf_counter()
    if not isinstance(equilibrium, (Solution, Branch)):  # any equilibrium of the package
        equilibrium = as_solution(equilibrium, index)
    if isinstance(equilibrium, Solution):
        if not equilibrium.converged or not (np.all(np.isfinite(equilibrium.rt))
                                             and np.all(np.isfinite(equilibrium.zt))):
            raise InputError("stability needs a converged solution")
        sc, md, p = equilibrium.scene, equilibrium.model, dict(equilibrium.params)
        s, rt, zt = np.asarray(equilibrium.s), equilibrium.rt, equilibrium.zt
        energy, nneg = equilibrium.energy_mesh, equilibrium.n_negative
        best = (equilibrium.energy, equilibrium.error.energy)  # (extrapolated, its bar)
        contact = bool(getattr(equilibrium, "contact", None))
        param = "k" if "k" in sc.names else None
        derived = tuple(q for q in sc.derived(()) if q != param  # those at their derived values
                        and sc.resolve({kk: v for kk, v in p.items() if kk != q})[q] == p[q])
    elif isinstance(equilibrium, Branch):
        br = equilibrium
        if not br.states:
            raise InputError("the branch has no states: trace it with shapes=True")
        try:
            pt, (x, _) = br.points[index], br.states[index]
        except (IndexError, TypeError):
            raise InputError(f"index {index!r} is not one of the branch's "
                             f"{len(br.points)} points") from None
        sc, md = br.scene, br.model
        p = br.scene.path(br.params, br.param, br.derived).values(
            pt.value_mesh if math.isfinite(pt.value_mesh) else pt.value)
        disc = get_discretisation(sc, md, br.n)
        s = np.asarray(br.nodes)
        rt = disc.split(x).rt
        zt = disc.deformed_z(s, x)[0]
        energy, nneg = pt.energy_mesh, pt.n_negative
        best = (pt.energy, pt.error.energy)
        contact = br.contact is not None
        param, derived = br.param, br.derived
    else:
        raise InputError(f"stability takes a casshell.Solution or Branch, not "
                         f"{type(equilibrium).__name__}")
    general_density(md)  # (InputError for a model without one)
    if not sc.closed:
        raise InputError("stability needs a closed shell (poles at both ends)")
    if contact:
        raise InputError("stability covers contact-free equilibria (contact=False)")
    if n is not None:
        n = check_n(n)
    ms_list = _modes_of(modes, len(s) - 1 if n is None else n)
    if isinstance(eigenvalues, bool) or not isinstance(eigenvalues, int) or eigenvalues < 1:
        raise InputError(f"eigenvalues must be a positive integer, not {eigenvalues!r}")
    ms, mu = system_of(sc, p, s, rt, zt, n, param, derived, md)
    if mu is not None:  # (solved again at another parameter value: no best estimate there)
        p = dict(sc.path(p, param, derived).values(mu))
        best = (math.nan, math.nan)
    spectra = [mode_spectrum(ms, m, eigenvalues) for m in ms_list]
    e_modes = ms.energy()
    bar = abs(e_modes - best[0]) + best[1]  # against the equilibrium's best estimate
    return Stability(scene=sc, model=md, params=p, n=ms.N - 1, modes=spectra,
                     energy=e_modes, energy_solution=energy, n_negative_axisymmetric=nneg,
                     error=ErrorEstimate.bars("against-best" if math.isfinite(bar) else "none",
                                              energy=bar),
                     seconds=time.perf_counter() - t0, versions=versions(), system=ms,
                     options={"modes": ms_list, "eigenvalues": eigenvalues, "n": n})


def _first_unstable(rows: list, done: list, where) -> dict | None:
    """The first examined point satisfying ``where`` at which a mode m >= 1 has a
    negative eigenvalue: its index, m (the most negative such mode), its value and d, and
    where that mode's smallest eigenvalue crosses zero (linear interpolation from the
    examined point before it, where that mode is stable)."""
    for j, i in enumerate(done):
        r = rows[i]
        if not where(r):
            continue
        bad = [m for m, c in r["negative"].items() if m >= 1 and c > 0]
        if not bad:
            continue
        m = min(bad, key=lambda q: r["lowest"][q])
        out = {"index": r["index"], "m": m, "value_point": r["value"], "d_point": r["d"]}
        if j > 0:  # the examined point before it, if mode m is stable there
            q = rows[done[j - 1]]
            a, b = q["lowest"][m], r["lowest"][m]
            if q["negative"][m] == 0 and a > 0 > b:
                u = a / (a - b)
                out["value"] = q["value"] + u * (r["value"] - q["value"])
                out["d"] = q["d"] + u * (r["d"] - q["d"])
                out["error"] = ErrorEstimate(method="bracket", value=abs(r["value"] - q["value"]),
                                             d=abs(r["d"] - q["d"]))
        return out
    return None


def stability_along(branch, modes: int = 5, *, every: int = 1,
                    progress: bool | None = None) -> BranchStability:
    """:func:`stability` at every point of a branch (every ``every``-th, and the last;
    module docstring), and where along it a mode m >= 1 first goes unstable; ``modes``:
    the largest m (m = 0 ... modes; a range or a sequence of m is converted);
    ``progress``: a bar (None: in a terminal or notebook; False: none; a callable:
    called with the progress)."""
    modes = modes_list(modes)


    t0 = time.perf_counter()
    if not isinstance(branch, Branch):
        raise InputError(f"stability_along takes a casshell.Branch, not {type(branch).__name__}")
    if not branch.points or not branch.states:
        raise InputError("the branch has no points with states (trace it with shapes=True)")
    ms_list = _modes_of(modes, branch.n)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise InputError(f"every must be a positive integer, not {every!r}")
    picks = sorted(set(range(0, len(branch.points), every)) | {len(branch.points) - 1})
    rows = []
    with Progress("modes", 0, len(picks), progress) as bar:
        for i in picks:
            p = branch.points[i]
            row = {"index": i, "value": p.value_mesh if math.isfinite(p.value_mesh) else p.value,
                   "d": p.d_mesh, "n_negative": p.n_negative}
            try:
                st = stability(branch, modes=ms_list, index=i, eigenvalues=2)
            except SolverError as exc:  # recorded: not examined there
                rows.append({**row, "lowest": None, "negative": None, "why": str(exc)})
                continue
            rows.append({**row, "lowest": {sp.m: sp.smallest_elastic for sp in st.modes},
                         "negative": {sp.m: sp.n_negative for sp in st.modes},
                         "rigid": {sp.m: max(map(abs, sp.rigid.values())) for sp in st.modes
                                   if sp.rigid}})
            bar.update(len(rows), f"point {i + 1} of {len(branch.points)}")
    done = [i for i, r in enumerate(rows) if r["negative"] is not None]
    first = _first_unstable(rows, done, lambda r: True)
    first_stable = _first_unstable(rows, done, lambda r: r["n_negative"] == 0)
    mismatches = []
    if 0 in ms_list:  # mode 0 against the axisymmetric inertia; beside a fold the two
        folds = [f.value for f in branch.folds]  # discretisations' folds differ slightly
        for i in done:
            r = rows[i]
            if r["negative"][0] != r["n_negative"]:
                gap = min((abs(r["value"] - f) for f in folds), default=math.inf)
                mismatches.append({"index": r["index"], "value": r["value"],
                                   "axisymmetric": r["n_negative"],
                                   "m0": r["negative"][0], "from_fold": gap,
                                   "beside_fold": gap <= MOVE_LIMIT * max(1.0, abs(r["value"]))})
    m0 = all(q["beside_fold"] for q in mismatches) if 0 in ms_list else None
    return BranchStability(scene=branch.scene, model=branch.model, params=dict(branch.params),
                           n=branch.n, param=branch.param, branch=branch, modes=ms_list,
                           points=rows, first=first, first_on_stable=first_stable,
                           m0_matches=m0, m0_mismatches=mismatches,
                           unexamined=len(rows) - len(done), seconds=time.perf_counter() - t0,
                           options={"modes": ms_list, "every": every}, versions=versions())
