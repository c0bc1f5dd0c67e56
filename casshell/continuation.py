"""Continuation of equilibria in one scene parameter: natural and pseudo-arclength.

``trace(..., method="arclength")`` (default) follows a solution curve of the KKT
equations F(z; mu) = 0 (:mod:`casshell.kkt`) with a tangent predictor and a Newton
corrector on the bordered system

    [ F(z, mu)                               ]
    [ <W tau, (z, mu) - (z, mu)_prev> - ds   ] = 0,

W weighting the shape unknowns by their RMS and the parameter by 1 (multipliers not at
all).  It goes round folds and along unstable parts in either direction.  Steps grow
after easy corrections and shrink on failure, slow convergence or a turn of the
tangent by more than ``max_angle`` (the guard against jumping to another branch).
Folds are where the parameter component of the tangent changes sign; each is located
by regula falsi on the arclength, with a corrector solve per trial, to ~1e-10 in mu.

``trace(..., method="natural")`` steps the parameter and re-solves the NLP with IPOPT
warm-started from the previous primal and dual solution; it stops where the branch
folds (a step that jumps in ``d`` or in shape even at the smallest step) and reports
the jump, since a minimiser cannot follow the unstable part.

Every point carries its stability: the inertia of the KKT matrix (number of negative
eigenvalues of the reduced Hessian) and its eigenvalue of smallest magnitude.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .branch import Branch, BranchPoint, Fold
from .discretisation import get_discretisation
from .errors import InputError, SolverError
from .kkt import KKTPoint, converged_step, get_kkt, smallest_reduced_eigenvalue
from .mesh import MeshSpec, check_resolution, make_mesh
from .models import get_model
from .progress import Progress
from .scenes import get_scene
from .solving import (DEFAULT_N, RESIDUAL_TOL, STATIONARITY_TOL, _check_n, _homotopy, _run,
                      evaluate_state)

__all__ = ["trace", "Continuer", "ShellSystem", "State", "constriction_value"]

FTOL = 1e-8  # max |F| (scaled KKT residual) of an accepted corrector solution


def constriction_value(scene, p: Mapping[str, float], param: str, start: float,
                       stop: float, level: float = 1.0) -> float | None:
    """Value of ``param`` between start and stop where max |eta| first reaches ``level``
    (``start`` itself if it is already there; None if it is never reached)."""
    s = scene.sample(p)
    if float(np.max(np.abs(scene.eta(s, {**p, param: start})))) >= level:
        return start
    return scene.parameter_at_eta(param, p, start, stop, level, s=s)


@dataclass
class State:
    """A point of a solution curve: w = (z, mu), the KKT data there, and its cost."""

    w: np.ndarray
    kkt: KKTPoint
    iterations: int
    seconds: float


class Continuer:
    """Predictor-corrector machinery on any system with ``evaluate(w) -> KKTPoint``
    (F, dF/dz, dF/dmu at w = (z, mu)), an arclength weight vector ``W`` and the
    counts ``nf`` (unknowns with curvature) and ``m`` (constraints) of its KKT matrix.
    Arclength is measured with the parameter divided by ``mu_scale`` (the span of a
    trace), so that steps are fractions of the interval and of the shape's RMS change."""

    def __init__(self, system, ftol: float = FTOL, mu_scale: float = 1.0):
        self.system = system
        self.W = np.array(system.W, dtype=float)
        self.W[-1] /= mu_scale**2  # arclength in the parameter relative to mu_scale
        self.ftol = ftol

    def unit_mu(self) -> np.ndarray:
        e = np.zeros_like(self.W)
        e[-1] = 1.0
        return e

    def _bordered(self, P: KKTPoint, row: np.ndarray) -> sps.csc_matrix:
        if P.vals is not None and hasattr(self.system, "bordered"):
            return self.system.bordered(P, row)
        return sps.bmat([[sps.csc_matrix(P.J), sps.csc_matrix(P.Fmu[:, None])],
                         [sps.csr_matrix(row[None, :-1]), np.array([[row[-1]]])]], format="csc")

    def _solve_bordered(self, P: KKTPoint, row: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """[[J, F_mu], [row]]^-1 rhs: block elimination with the system's factorisation
        of J when it has one, checked by the residual; SuperLU on the bordered matrix
        otherwise (or if J itself is singular, exactly at a fold)."""
        if hasattr(self.system, "factor"):
            try:
                w = self.system.factor(P).solve_bordered(P.Fmu, row, rhs)
                if not np.any(row[:-1]):  # fixed parameter: one backward-stable LU solve
                    return w
                r = np.append(P.J @ w[:-1] + P.Fmu * w[-1], row @ w) - rhs
                scale = np.append(abs(P.J) @ abs(w[:-1]) + abs(P.Fmu) * abs(w[-1]),
                                  abs(row) @ abs(w)) + abs(rhs)
                if np.all(np.abs(r) <= 1e-10 * scale + 1e-300):
                    return w
            except np.linalg.LinAlgError:
                pass
        return spla.splu(self._bordered(P, row)).solve(rhs)

    def correct(self, w0: np.ndarray, wp: np.ndarray, tau: np.ndarray, ds: float,
                max_iter: int = 10, derivative: bool = True) -> State | None:
        """Newton on [F; <W tau, w - wp> - ds] from w0; None if it does not converge."""
        t0 = time.perf_counter()
        row = self.W * tau
        w = np.array(w0, dtype=float)
        last = np.inf
        last_step = np.inf
        for it in range(1, max_iter + 1):
            P = self._evaluate(w, derivative)
            G = np.append(P.F, row @ (w - wp) - ds)
            res = float(np.max(np.abs(G)))
            if not np.isfinite(res) or res > 1e3 * max(last, 1e-3):
                return None
            last = res
            try:
                dw = self._solve_bordered(P, row, -G)
            except (RuntimeError, np.linalg.LinAlgError):  # exactly singular
                return None
            w = w + dw
            if converged_step(dw, w, last_step):
                return self._accepted(w, self._evaluate(w, derivative), it, t0)
            last_step = float(np.max(np.abs(dw)))
        return None

    def _accepted(self, w: np.ndarray, P: KKTPoint, iterations: int, t0: float) -> State | None:
        """The state at w if its residual passes (ftol, or 10 x the noise floor)."""
        res = float(np.max(np.abs(P.F)))
        if res <= self.ftol or res <= 10 * self.noise_floor(w, P):
            return State(w, P, iterations, time.perf_counter() - t0)
        return None

    def noise_floor(self, w: np.ndarray, P: KKTPoint) -> float:
        """Rounding level of F at w: its change under a relative perturbation of w by a
        few ulps.  Near the constriction limit the moduli grow like (1 - eta^2)^-2 and
        this floor can exceed ``ftol``; a converged Newton step at the floor is then
        as good as the arithmetic allows."""
        rng = np.random.default_rng(1)
        wp = w * (1 + 4 * np.finfo(float).eps * rng.choice((-1.0, 1.0), size=w.shape))
        wp[-1] = w[-1]
        return float(np.max(np.abs(self.system.evaluate(wp).F - P.F)))

    def tangent(self, st: State, tau_prev: np.ndarray) -> np.ndarray:
        """Unit tangent (W-norm) at a state, oriented along tau_prev."""
        rhs = np.zeros(len(st.w))
        rhs[-1] = 1.0
        tau = self._solve_bordered(st.kkt, self.W * tau_prev, rhs)
        return tau / math.sqrt(float(tau @ (self.W * tau)))

    def _newton_fixed(self, w0: np.ndarray, max_iter: int = 10) -> State | None:
        """Newton on F(z; mu) = 0 at the fixed parameter w0[-1], from w0: what
        :meth:`correct` does with a parameter row, without the bordering (and without
        dF/dmu); the same convergence test and final check."""
        t0 = time.perf_counter()
        w = np.array(w0, dtype=float)
        z = w[:-1]  # a view: updated in place
        last, last_step = np.inf, np.inf
        for it in range(1, max_iter + 1):
            P = self.system.evaluate(w, derivative=False)
            res = float(np.max(np.abs(P.F)))
            if not np.isfinite(res) or res > 1e3 * max(last, 1e-3):
                return None
            last = res
            try:
                dz = self.system.factor(P).solve(-P.F)
            except np.linalg.LinAlgError:
                return None
            z += dz
            if converged_step(dz, z, last_step):  # the check needs F alone
                return self._accepted(w, self.system.residual(w), it, t0)
            last_step = float(np.max(np.abs(dz)))
        return None

    def _evaluate(self, w: np.ndarray, derivative: bool) -> KKTPoint:
        if derivative:
            return self.system.evaluate(w)
        return self.system.evaluate(w, derivative=False)

    def fixed(self, st: State, mu: float, prev: State | Sequence[State] | None = None,
              derivative: bool = True) -> State | None:
        """The equilibrium at parameter mu reached by Newton from state st, predicted by
        the polynomial through st and the earlier states ``prev`` (one: the secant; two:
        a parabola).  ``derivative=False`` (systems that support it): dF/dmu is not
        computed, since a step at a fixed parameter does not need it; the state then
        carries F alone (its check), not J, and cannot give a tangent or a stability."""
        guess = _extrapolate([st] + ([prev] if isinstance(prev, State) else list(prev or ())), mu)
        guess[-1] = mu
        if not derivative and hasattr(self.system, "residual"):
            return self._newton_fixed(guess)
        new = self.correct(guess, st.w, self.unit_mu(), (mu - st.w[-1]) * self.W[-1],
                           derivative=derivative)
        if new is not None and abs(new.w[-1] - mu) > 1e-9 * max(1.0, abs(mu)):
            return None
        return new

    def locate_fold(self, st: State, tau: np.ndarray, ds: float, tau_end: np.ndarray,
                    tol: float = 1e-12) -> tuple[State, np.ndarray] | None:
        """Fold between st (arclength 0) and the accepted point at ds: the zero of the
        parameter component of the tangent, by the Illinois variant of regula falsi.
        The parameter is stationary there, so its error is quadratic in that of s."""
        a, fa = 0.0, float(tau[-1])
        b, fb = ds, float(tau_end[-1])
        best = None
        side = 0
        for _ in range(80):
            c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not (min(a, b) < c < max(a, b)):
                c = 0.5 * (a + b)
            sc = self.correct(st.w + c * tau, st.w, tau, c)
            if sc is None:
                return best
            tc = self.tangent(sc, tau)
            fc = float(tc[-1])
            best = (sc, tc)
            if fc == 0.0 or abs(b - a) < tol * max(1.0, abs(ds)):
                break
            if (fc > 0) == (fb > 0):
                b, fb = c, fc
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = c, fc
                if side == 1:
                    fb *= 0.5
                side = 1
        return best

    def follow(self, st: State, direction: float, start: float, stop: float, *,
               step: float, max_step: float, min_step: float, max_points: int,
               max_angle: float, on_point=None):
        """Pseudo-arclength continuation from st towards ``stop``.

        Returns (states, tangents, folds, reason): folds are (index of the state just
        after the fold, fold state, its tangent)."""
        span = abs(stop - start)
        cos_min = math.cos(math.radians(max_angle))
        tau = self.tangent(st, direction * self.unit_mu())
        states, tangents, folds = [st], [tau], []
        ds = step
        reason = ""
        while True:
            if len(states) >= max_points:
                reason = f"stopped after max_points={max_points} points"
                break
            new = self.correct(st.w + ds * tau, st.w, tau, ds)
            tau_new = self.tangent(new, tau) if new is not None else None
            if new is None or float(tau_new @ (self.W * tau)) < cos_min:
                ds *= 0.5
                if ds < min_step:
                    reason = (f"step size collapsed at parameter {st.w[-1]:.8g}: the Newton "
                              f"corrector failed or the tangent turned by more than "
                              f"{max_angle:g} degrees")
                    break
                continue
            mu_new = float(new.w[-1])
            if (mu_new - stop) * direction >= 0:  # past the end: finish exactly at stop
                end = self.fixed(st, stop)
                if end is not None:
                    states.append(end)
                    tangents.append(self.tangent(end, tau))
                    reason = "reached"
                    break
                ds *= 0.5
                if ds < min_step:
                    reason = f"could not converge at the end value {stop:g}"
                    break
                continue
            if tau[-1] != 0 and np.sign(tau_new[-1]) != np.sign(tau[-1]):
                found = self.locate_fold(st, tau, ds, tau_new)
                if found is not None:
                    folds.append((len(states), found[0], found[1]))
            states.append(new)
            tangents.append(tau_new)
            if on_point is not None:
                on_point(new, len(states), len(folds))
            if (mu_new - start) * direction < -0.05 * span:
                reason = f"branch turned back and left the interval at parameter {mu_new:.6g}"
                break
            st, tau = new, tau_new
            if new.iterations <= 3:
                ds = min(ds * 1.5, max_step)
            elif new.iterations >= 6:
                ds *= 0.7
        return states, tangents, folds, reason


def _extrapolate(states: list[State], mu: float) -> np.ndarray:
    """Lagrange extrapolation of the states' w to parameter mu (distinct parameters)."""
    pts = [states[0]]
    for s in states[1:]:
        if all(s.w[-1] != q.w[-1] for q in pts):
            pts.append(s)
    out = np.zeros_like(states[0].w)
    for i, si in enumerate(pts):
        c = 1.0
        for j, sj in enumerate(pts):
            if i != j:
                c *= (mu - sj.w[-1]) / (si.w[-1] - sj.w[-1])
        out += c * si.w
    return out


class ShellSystem:
    """The KKT equations of one (scene, model, parameter, mesh) as a continuation
    system, with IPOPT for starting points and the branch quantities of a state.  The
    mesh is fixed for a trace (built for the starting parameters, checked at the end)."""

    def __init__(self, scene, model, param: str, p: Mapping[str, float], n: int,
                 mesh: MeshSpec = MeshSpec()):
        self.scene, self.model, self.param = scene, model, param
        self.p = dict(p)
        self.disc = get_discretisation(scene, model, n)
        self.nodes = make_mesh(scene, p, n, mesh)
        check_resolution(scene, p, self.nodes)
        self.kkt = get_kkt(self.disc, param, self.nodes)
        self.nf, self.m = self.kkt.nf, self.kkt.m
        lbx, _ = self.disc.bounds(self.nodes)
        self.xfix = lbx[self.kkt.fix_idx]
        self.pbase = scene.vector(p)
        self.j = self.kkt.index
        self.W = self.kkt.weights()
        geo, _ = self.kkt.data(self.nodes, self.pbase)
        self.stiffness = self.disc.stiffness(geo)
        self.c = self.disc.scale / self.stiffness
        self._data = None  # (mu, geo, dgeo) of the last evaluation

    def pvec(self, mu: float) -> np.ndarray:
        pv = self.pbase.copy()
        pv[self.j] = mu
        return pv

    def evaluate(self, w: np.ndarray, derivative: bool = True) -> KKTPoint:
        """F, J (and dF/dmu with ``derivative``) at w = (z, mu)."""
        mu = float(w[-1])
        # Newton steps at a fixed parameter reuse the per-interval data
        if self._data is None or self._data[0] != mu or (derivative and self._data[2] is None):
            self._data = (mu, *self.kkt.data(self.nodes, self.pvec(mu), derivative))
        _, geo, dgeo = self._data
        return self.kkt.evaluate(w[:-1], geo, dgeo if derivative else None, self.c, self.xfix)

    def bordered(self, P: KKTPoint, row: np.ndarray):
        return self.kkt.bordered(P, row)

    def residual(self, w: np.ndarray) -> KKTPoint:
        """F alone at w (and the cell energies), for the check ending a fixed step."""
        mu = float(w[-1])
        if self._data is None or self._data[0] != mu:
            self._data = (mu, *self.kkt.data(self.nodes, self.pvec(mu), False))
        return self.kkt.residual(w[:-1], self._data[1], self.c, self.xfix)

    def factor(self, P: KKTPoint):
        return self.kkt.factor(P)

    def state_from(self, x, lam_g, mu, iterations=0, seconds=0.0) -> State:
        """A state from an IPOPT solution (its multipliers rescaled to this scaling)."""
        geo, _ = self.kkt.data(self.nodes, self.pvec(mu))
        lam = np.asarray(lam_g) * self.disc.stiffness(geo) / self.stiffness
        w = np.append(self.kkt.z_from(x, lam), mu)
        return State(w, self.evaluate(w), iterations, seconds)

    def start(self, cont: Continuer, mu: float, x0=None) -> State:
        """An equilibrium at mu, a minimum: from the undeformed shape by Newton's method
        (solving._homotopy) or, if that fails or x0 is given, IPOPT from x0; polished
        by Newton."""
        t0 = time.perf_counter()
        p = {**self.p, self.param: mu}
        hom = _homotopy(self.disc, self.nodes, self.scene.vector(p)) if x0 is None else None
        if hom is not None and hom.kkt <= STATIONARITY_TOL and hom.residual <= RESIDUAL_TOL:
            run = {"ok": True, "x": hom.x, "lam_g": hom.lam, "iterations": hom.iterations}
        else:
            run = _run(self.scene, self.model, p, self.nodes, x0, None)
        if not run["ok"]:
            raise SolverError(f"no converged starting solution at {self.param}={mu:g}: "
                              f"IPOPT {run['status']}")
        st = self.state_from(run["x"], run["lam_g"], mu)
        polished = cont.fixed(st, mu)
        if polished is None:
            raise SolverError(f"Newton polish of the starting solution at {self.param}={mu:g} failed")
        polished.iterations += run["iterations"]
        polished.seconds = time.perf_counter() - t0
        return polished

    def point(self, st: State, tau: np.ndarray | None = None,
              eigenvalues: bool = True) -> tuple[BranchPoint, tuple]:
        x = self.kkt.x_from(st.w[:-1], self.xfix)
        q = evaluate_state(self.disc, self.nodes, self.pvec(st.w[-1]), x)
        nneg = self.kkt.negative_curvature(st.kkt)
        mineig = math.nan
        if eigenvalues:
            try:
                mineig = smallest_reduced_eigenvalue(st.kkt.J, self.nf, self.kkt.factor(st.kkt))
            except np.linalg.LinAlgError:  # J singular: exactly at a fold
                mineig = 0.0
        pt = BranchPoint(value=float(st.w[-1]), energy=q["energy"], energy_split=q["split"],
                         d=q["d"], converged=True, iterations=st.iterations,
                         seconds=st.seconds, n_negative=nneg, min_eig=mineig,
                         dvalue=math.nan if tau is None else float(tau[-1]),
                         residual=float(np.max(np.abs(st.kkt.F))),
                         self_intersects=q["contact"]["self_intersects"],
                         interpenetrates=q["contact"]["interpenetrates"],
                         min_gap=q["contact"]["min_gap"])
        return pt, (x, st.w[self.nf:-1].copy())


def trace(scene="volvox", model="large-bending", param: str = "k", start: float = 0.0,
          stop: float = 12.0, *, n: int = DEFAULT_N, params: Mapping | None = None,
          method: str = "arclength", step: float | None = None, min_step: float = 1e-7,
          max_step: float | None = None, max_points: int = 5000, max_angle: float = 20.0,
          eigenvalues: bool = True, shapes: bool = True, progress: bool | None = None,
          constriction_margin: float = 1e-3, mesh: MeshSpec = MeshSpec(), **kw) -> Branch:
    """Follow equilibria of ``scene`` as ``param`` goes from ``start`` to ``stop``.

    ``method="arclength"`` (Newton on the KKT equations, goes round folds and along
    unstable parts; ``step``/``max_step`` in normalised arclength: parameter change
    over |stop - start| combined with the RMS change of the shape unknowns) or
    ``"natural"`` (IPOPT re-solves warm-started with the previous primal and dual
    solution, ``step`` in the parameter; stops at a fold).  For the large-bending model the trace
    ends where max |eta| reaches ``1 - constriction_margin``.  Returns a
    :class:`Branch`; ``branch.stopped`` says why it ended.
    """
    sc = get_scene(scene)
    md = get_model(model)
    n = _check_n(n)
    if method not in ("arclength", "natural"):
        raise InputError(f"method must be 'arclength' or 'natural', not {method!r}")
    if param not in sc.names:
        key = sc.aliases.get(param)
        hint = f" (use {key[0]!r}: {key[0]} = {key[1]:g} * {param})" if key else ""
        raise InputError(f"cannot continue in {param!r}: not a parameter of scene "
                         f"{sc.name!r}{hint}; parameters: {', '.join(sc.names)}")
    for name, v in (("start", start), ("stop", stop)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise InputError(f"{name}={v!r} must be a finite number")
    if start == stop:
        raise InputError("start and stop must differ")
    p0 = sc.resolve(params, **{**kw, param: start})
    sc.resolve(params, **{**kw, param: stop})  # the end value must be valid too
    sc.check_intrinsic(p0)
    stopped_at_limit = ""
    if md.uses_eta:
        sc.check_constriction(p0)
        lim = constriction_value(sc, p0, param, start, stop, 1.0 - constriction_margin)
        if lim is not None:
            stop = lim
            stopped_at_limit = (f"stopped at the constriction limit: max|eta| = "
                                f"{1 - constriction_margin:g} at {param} = {lim:.6g}")
    if method == "natural":
        return _trace_natural(sc, md, param, p0, start, stop, n, step, min_step, max_step,
                              max_points, eigenvalues, shapes, progress, mesh, stopped_at_limit)
    return _trace_arclength(sc, md, param, p0, start, stop, n, step, min_step, max_step,
                            max_points, max_angle, eigenvalues, shapes, progress, mesh,
                            stopped_at_limit)


def _new_branch(sc, md, param, p0, n, method, tr, **options) -> Branch:
    from .solution import versions

    return Branch(scene=sc.name, model=md.name, param=param, params=dict(p0), n=n,
                  method=method, nodes=tr.nodes, versions=versions(),
                  options={k: v for k, v in options.items() if v is not None})


def _trace_arclength(sc, md, param, p0, start, stop, n, step, min_step, max_step,
                     max_points, max_angle, eigenvalues, shapes, progress, mesh, limit_msg):
    t_start = time.perf_counter()
    span = abs(stop - start)
    direction = 1.0 if stop > start else -1.0
    system = ShellSystem(sc, md, param, p0, n, mesh)
    cont = Continuer(system, mu_scale=span)
    br = _new_branch(sc, md, param, p0, n, "arclength", system, step=step, max_step=max_step,
                     min_step=min_step, max_angle=max_angle, ftol=FTOL)
    st = system.start(cont, start)
    with Progress(f"trace {param}", start, stop, progress) as bar:
        states, tangents, folds, reason = cont.follow(
            st, direction, start, stop, step=step if step is not None else 0.01,
            max_step=max_step if max_step is not None else 0.04, min_step=min_step,
            max_points=max_points, max_angle=max_angle,
            on_point=lambda s, k, f: bar.update(float(s.w[-1]), f"{k} points, {f} folds"))
        for state, tau in zip(states, tangents):
            pt, s = system.point(state, tau, eigenvalues)
            br.points.append(pt)
            if shapes:
                br.states.append(s)
        for after, fstate, ftau in folds:
            fp, _ = system.point(fstate, ftau, eigenvalues=False)
            br.folds.append(Fold(value=fp.value, d=fp.d, energy=fp.energy, after=after,
                                 n_negative=(br.points[after - 1].n_negative,
                                             br.points[after].n_negative)))
    br.stopped = (limit_msg or f"reached {param} = {stop:g}") if reason == "reached" else reason
    _check_final_mesh(sc, br, system)
    br.seconds = time.perf_counter() - t_start
    return br


def _jumped(history, mu, shape, rel: float = 0.5, first: float = 0.05) -> bool:
    """Whether a natural-continuation step left the branch: the new shape departs from
    the secant extrapolation of the last two by more than ``rel`` times the last step
    (an O(dmu^2) quantity on a smooth branch), or by ``first`` (RMS) on the first step."""
    if not history:
        return False
    if len(history) == 1:
        return float(np.sqrt(np.mean((shape - history[0][1]) ** 2))) > first
    (m0, s0), (m1, s1) = history
    pred = s1 + (s1 - s0) * (mu - m1) / (m1 - m0)
    step = float(np.sqrt(np.mean((s1 - s0) ** 2))) * abs((mu - m1) / (m1 - m0))
    return float(np.sqrt(np.mean((shape - pred) ** 2))) > rel * step + 1e-9


def _check_final_mesh(sc, br, tr):  # tr: the ShellSystem of the trace
    """The mesh was built for the starting parameters: say so if it no longer resolves."""
    if not br.points:
        return
    try:
        check_resolution(sc, {**tr.p, br.param: br.points[-1].value}, tr.nodes)
    except InputError as exc:
        br.stopped += f"; warning: {exc}"


def _trace_natural(sc, md, param, p0, start, stop, n, step, min_step, max_step,
                   max_points, eigenvalues, shapes, progress, mesh, limit_msg):
    t_start = time.perf_counter()
    span = abs(stop - start)
    direction = 1.0 if stop > start else -1.0
    tr = ShellSystem(sc, md, param, p0, n, mesh)
    br = _new_branch(sc, md, param, p0, n, "natural", tr, step=step, max_step=max_step,
                     min_step=min_step)
    dmu = step if step is not None else 0.02 * span
    dmu_max = max_step if max_step is not None else 0.1 * span
    warm = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-12,
            "warm_start_mult_bound_push": 1e-12}
    x, lam = None, None
    mu = start
    history: list[tuple[float, np.ndarray]] = []  # last accepted (mu, shape)
    with Progress(f"trace {param}", start, stop, progress) as bar:
        while len(br.points) < max_points:
            p = {**p0, param: mu}
            t0 = time.perf_counter()
            disc = tr.disc
            pv = sc.vector(p)
            x1, _, lam1, stats, _ = disc.solve(tr.nodes, pv, x0=x, lam_g0=lam,
                                              ipopt=warm if x is not None else None)
            ok = stats.get("return_status") in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
            if ok:
                kkt, resid = disc.stationarity(tr.nodes, pv, x1, lam1)
                ok = kkt <= 1e-8 and resid <= 1e-10
            shape = x1[: 2 * n + 2] if ok else None
            jump = ok and _jumped(history, mu, shape)
            if not ok or jump:
                if x is None:
                    raise SolverError(f"no converged starting solution at {param}={mu:g}")
                mu -= direction * dmu
                dmu *= 0.5
                if dmu < min_step:
                    br.stopped = (f"{'jump in shape (fold)' if jump else 'IPOPT failed'} at "
                                  f"{param} = {mu:.8g}: the branch folds; use "
                                  f"method='arclength' to follow it")
                    break
                mu += direction * dmu
                continue
            state = tr.state_from(x1, lam1, mu, int(stats.get("iter_count", -1)),
                                  time.perf_counter() - t0)
            pt, s = tr.point(state, None, eigenvalues)
            br.points.append(pt)
            if shapes:
                br.states.append(s)
            x, lam = x1, lam1
            history = (history + [(mu, shape)])[-2:]
            bar.update(mu, f"{len(br.points)} points")
            if (mu - stop) * direction >= -1e-14:
                br.stopped = limit_msg or f"reached {param} = {stop:g}"
                break
            if pt.iterations <= 4:
                dmu = min(1.5 * dmu, dmu_max)
            mu = mu + direction * dmu
            if (mu - stop) * direction > 0:
                mu = stop
        else:
            br.stopped = f"stopped after max_points={max_points} points"
    br.seconds = time.perf_counter() - t_start
    return br
