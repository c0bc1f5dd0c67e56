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
from typing import Mapping

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .branch import Branch, BranchPoint, Fold
from .discretisation import get_discretisation
from .errors import InputError, SolverError
from .kkt import KKTPoint, get_kkt
from .mesh import MeshSpec, check_resolution, make_mesh
from .models import get_model
from .progress import Progress
from .scenes import get_scene
from .solving import DEFAULT_N, _check_n, _run, evaluate_state

__all__ = ["trace", "Tracer", "constriction_value"]

FTOL = 1e-8  # max |F| (scaled KKT residual) of an accepted corrector solution


def constriction_value(scene, p: Mapping[str, float], param: str, start: float,
                       stop: float, level: float = 1.0) -> float | None:
    """Value of ``param`` between start and stop where max |eta| first reaches ``level``."""
    s = scene.sample(p)

    def excess(v):
        return float(np.max(np.abs(scene.eta(s, {**p, param: v})))) - level

    if excess(start) >= 0:
        return start
    if excess(stop) < 0:
        return None
    lo, hi = start, stop
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (lo, mid) if excess(mid) >= 0 else (mid, hi)
    return lo


@dataclass
class _State:
    w: np.ndarray  # (z, mu)
    kkt: KKTPoint
    iterations: int
    seconds: float


class Tracer:
    """Newton machinery of one (scene, model, parameter, mesh): corrector, tangent,
    stability and the quantities of a state.  The mesh is fixed for a trace (it is
    built for the starting parameters and checked again at the end)."""

    def __init__(self, scene, model, param: str, p: Mapping[str, float], n: int,
                 mesh: MeshSpec = MeshSpec()):
        self.scene, self.model, self.param = scene, model, param
        self.p = dict(p)
        self.disc = get_discretisation(scene, model, n)
        self.nodes = make_mesh(scene, p, n, mesh)
        check_resolution(scene, p, self.nodes)
        self.kkt = get_kkt(self.disc, param, self.nodes)
        lbx, _ = self.disc.bounds(self.nodes)
        self.xfix = lbx[self.kkt.fix_idx]
        self.pbase = scene.vector(p)
        self.j = self.kkt.index
        self.W = self.kkt.weights()
        geo, _ = self.kkt.data(self.nodes, self.pbase)
        self.stiffness = self.disc.stiffness(geo)
        self.c = self.disc.scale / self.stiffness

    # ------------------------------------------------------------ basics
    def pvec(self, mu: float) -> np.ndarray:
        pv = self.pbase.copy()
        pv[self.j] = mu
        return pv

    def evaluate(self, w: np.ndarray) -> KKTPoint:
        geo, dgeo = self.kkt.data(self.nodes, self.pvec(w[-1]))
        return self.kkt.evaluate(w[:-1], geo, dgeo, self.c, self.xfix)

    def start(self, mu: float, x0=None) -> _State:
        """An equilibrium at mu from IPOPT (a minimum: the usual start of a branch)."""
        t0 = time.perf_counter()
        run = _run(self.scene, self.model, {**self.p, self.param: mu}, self.nodes, x0, None)
        if not run["ok"]:
            raise SolverError(f"no converged starting solution at {self.param}={mu:g}: "
                              f"IPOPT {run['status']}")
        # IPOPT's multipliers belong to its objective scaling at mu; rescale to ours
        geo, _ = self.kkt.data(self.nodes, self.pvec(mu))
        lam = run["lam_g"] * self.disc.stiffness(geo) / self.stiffness
        w = np.append(self.kkt.z_from(run["x"], lam), mu)
        st = self.correct(w, w, self.unit_mu(), 0.0)  # polish in this scaling
        if st is None:
            raise SolverError(f"Newton polish of the starting solution at {self.param}={mu:g} failed")
        st.iterations += run["iterations"]
        st.seconds = time.perf_counter() - t0
        return st

    def unit_mu(self) -> np.ndarray:
        e = np.zeros_like(self.W)
        e[-1] = 1.0
        return e

    def _bordered(self, P: KKTPoint, row: np.ndarray) -> sps.csc_matrix:
        return sps.bmat([[P.J, sps.csc_matrix(P.Fmu[:, None])],
                         [sps.csr_matrix(row[None, :-1]), np.array([[row[-1]]])]], format="csc")

    def correct(self, w0: np.ndarray, wp: np.ndarray, tau: np.ndarray, ds: float,
                max_iter: int = 10) -> _State | None:
        """Newton on [F; <W tau, w - wp> - ds] from w0; None if it does not converge."""
        t0 = time.perf_counter()
        row = self.W * tau
        w = w0.copy()
        last = np.inf
        for it in range(1, max_iter + 1):
            P = self.evaluate(w)
            G = np.append(P.F, row @ (w - wp) - ds)
            res = float(np.max(np.abs(G)))
            if not np.isfinite(res) or res > 1e3 * max(last, 1e-3):
                return None
            last = res
            try:
                dw = spla.splu(self._bordered(P, row)).solve(-G)
            except RuntimeError:  # exactly singular bordered matrix
                return None
            w = w + dw
            if np.max(np.abs(dw)) <= 1e-11 * (1 + np.max(np.abs(w))):
                P = self.evaluate(w)
                if np.max(np.abs(P.F)) <= FTOL:
                    return _State(w, P, it, time.perf_counter() - t0)
                return None
        return None

    def tangent(self, st: _State, tau_prev: np.ndarray) -> np.ndarray:
        """Unit tangent (W-norm) at a state, oriented along tau_prev."""
        rhs = np.zeros(len(st.w))
        rhs[-1] = 1.0
        tau = spla.splu(self._bordered(st.kkt, self.W * tau_prev)).solve(rhs)
        return tau / math.sqrt(float(tau @ (self.W * tau)))

    def fixed(self, st: _State, mu: float) -> _State | None:
        """The equilibrium at parameter mu reached by Newton from state st."""
        guess = st.w.copy()
        guess[-1] = mu
        return self.correct(guess, st.w, self.unit_mu(), mu - st.w[-1])

    def point(self, st: _State, tau: np.ndarray | None = None,
              eigenvalues: bool = True) -> tuple[BranchPoint, tuple]:
        x = self.kkt.x_from(st.w[:-1], self.xfix)
        q = evaluate_state(self.disc, self.nodes, self.pvec(st.w[-1]), x)
        nneg = self.kkt.inertia(st.kkt.J)
        mineig = self.kkt.smallest_eigenvalue(st.kkt.J) if eigenvalues else math.nan
        pt = BranchPoint(value=float(st.w[-1]), energy=q["energy"], energy_split=q["split"],
                         d=q["d"], converged=True, iterations=st.iterations,
                         seconds=st.seconds, n_negative=nneg, min_eig=mineig,
                         dvalue=math.nan if tau is None else float(tau[-1]),
                         residual=float(np.max(np.abs(st.kkt.F))))
        return pt, (x, st.w[self.kkt.nf:-1].copy())

    # ------------------------------------------------------------ folds
    def locate_fold(self, st: _State, tau: np.ndarray, ds: float, tau_end: np.ndarray,
                    tol: float = 1e-10) -> tuple[_State, np.ndarray] | None:
        """Fold between st (arclength 0) and the accepted point at ds: the zero of the
        parameter component of the tangent, by the Illinois variant of regula falsi."""
        a, fa = 0.0, float(tau[-1])
        b, fb = ds, float(tau_end[-1])
        best = None
        side = 0
        for _ in range(60):
            c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not (min(a, b) < c < max(a, b)):
                c = 0.5 * (a + b)
            sc = self.correct(st.w + c * tau, st.w, tau, c)
            if sc is None:
                return best
            tc = self.tangent(sc, tau)
            fc = float(tc[-1])
            best = (sc, tc)
            if fc == 0.0 or abs(b - a) * max(abs(tau[-1]), 1e-3) < tol:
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
            if abs(fc) < 1e-12:
                break
        return best


def trace(scene="volvox", model="large-bending", param: str = "k", start: float = 0.0,
          stop: float = 12.0, *, n: int = DEFAULT_N, params: Mapping | None = None,
          method: str = "arclength", step: float | None = None, min_step: float = 1e-7,
          max_step: float | None = None, max_points: int = 5000, max_angle: float = 20.0,
          eigenvalues: bool = True, shapes: bool = True, progress: bool | None = None,
          constriction_margin: float = 1e-3, mesh: MeshSpec = MeshSpec(), **kw) -> Branch:
    """Follow equilibria of ``scene`` as ``param`` goes from ``start`` to ``stop``.

    ``method="arclength"`` (Newton on the KKT equations, goes round folds and along
    unstable parts) or ``"natural"`` (IPOPT re-solves warm-started with the previous
    primal and dual solution; stops at a fold).  For the large-bending model the trace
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


def _new_branch(sc, md, param, p0, n, method, tr) -> Branch:
    return Branch(scene=sc.name, model=md.name, param=param, params=dict(p0), n=n,
                  method=method, nodes=tr.nodes)


def _trace_arclength(sc, md, param, p0, start, stop, n, step, min_step, max_step,
                     max_points, max_angle, eigenvalues, shapes, progress, mesh, limit_msg):
    t_start = time.perf_counter()
    span = abs(stop - start)
    direction = 1.0 if stop > start else -1.0
    tr = Tracer(sc, md, param, p0, n, mesh)
    br = _new_branch(sc, md, param, p0, n, "arclength", tr)
    st = tr.start(start)
    tau = tr.tangent(st, direction * tr.unit_mu())
    ds = step if step is not None else 0.02 * span
    ds_max = max_step if max_step is not None else 0.1 * span
    cos_min = math.cos(math.radians(max_angle))

    def add(state, t):
        pt, s = tr.point(state, t, eigenvalues)
        br.points.append(pt)
        if shapes:
            br.states.append(s)
        return pt

    add(st, tau)
    with Progress(f"trace {param}", start, stop, progress) as bar:
        while True:
            if len(br.points) >= max_points:
                br.stopped = f"stopped after max_points={max_points} points"
                break
            new = tr.correct(st.w + ds * tau, st.w, tau, ds)
            tau_new = tr.tangent(new, tau) if new is not None else None
            if new is None or float(tau_new @ (tr.W * tau)) < cos_min:
                ds *= 0.5
                if ds < min_step:
                    br.stopped = (f"step size collapsed at {param} = {st.w[-1]:.8g} (d = "
                                  f"{br.points[-1].d:.6g}): Newton corrector failed or the "
                                  f"tangent turned by more than {max_angle:g} degrees")
                    break
                continue
            mu_new = float(new.w[-1])
            if (mu_new - stop) * direction >= 0:  # past the end: finish exactly at stop
                end = tr.fixed(st, stop)
                if end is not None:
                    add(end, tr.tangent(end, tau))
                    br.stopped = limit_msg or f"reached {param} = {stop:g}"
                    break
                ds *= 0.5
                continue
            if (mu_new - start) * direction < -0.05 * span:
                br.stopped = f"branch turned back and left the interval at {param} = {mu_new:.6g}"
                add(new, tau_new)
                break
            if np.sign(tau_new[-1]) != np.sign(tau[-1]) and tau[-1] != 0:
                found = tr.locate_fold(st, tau, ds, tau_new)
                if found is not None:
                    fs_, ft_ = found
                    fp, _ = tr.point(fs_, ft_, eigenvalues=False)
                    br.folds.append(Fold(value=fp.value, d=fp.d, energy=fp.energy,
                                         after=len(br.points),
                                         n_negative=(br.points[-1].n_negative, -1)))
            pt = add(new, tau_new)
            if br.folds and br.folds[-1].after == len(br.points) - 1:
                f = br.folds[-1]
                f.n_negative = (f.n_negative[0], pt.n_negative)
            st, tau = new, tau_new
            if new.iterations <= 3:
                ds = min(ds * 1.5, ds_max)
            elif new.iterations >= 6:
                ds *= 0.7
            bar.update(mu_new, f"{len(br.points)} points, {len(br.folds)} folds")
    _check_final_mesh(sc, br, tr)
    br.seconds = time.perf_counter() - t_start
    return br


def _check_final_mesh(sc, br, tr):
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
    tr = Tracer(sc, md, param, p0, n, mesh)
    br = _new_branch(sc, md, param, p0, n, "natural", tr)
    dmu = step if step is not None else 0.02 * span
    dmu_max = max_step if max_step is not None else 0.1 * span
    warm = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-12,
            "warm_start_mult_bound_push": 1e-12}
    x, lam = None, None
    mu = start
    prev_shape = None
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
            jump = (ok and prev_shape is not None and
                    np.sqrt(np.mean((shape - prev_shape) ** 2)) > 20 * abs(dmu) + 0.02)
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
            geo, _ = tr.kkt.data(tr.nodes, tr.pvec(mu))
            lam_ours = lam1 * disc.stiffness(geo) / tr.stiffness
            w = np.append(tr.kkt.z_from(x1, lam_ours), mu)
            P = tr.evaluate(w)
            state = _State(w, P, int(stats.get("iter_count", -1)), time.perf_counter() - t0)
            pt, s = tr.point(state, None, eigenvalues)
            br.points.append(pt)
            if shapes:
                br.states.append(s)
            x, lam, prev_shape = x1, lam1, shape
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
