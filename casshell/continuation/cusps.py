"""Cusp curves: the cusp of the fold curves (the critical param2, w*) continued in a
third parameter (:func:`cusp_curve`).

The cusp is where the fold curve turns in param2: the branch in ``param`` (k), read as a
function k(c) of its coordinate c (d), has k'(c) = 0 (a fold) and k''(c) = 0 (the two
folds merge).  :class:`CuspSystem` is that pair of equations as a continuation system of
two unknowns z = (c, param2) with mu = param3 (t): F = (g, g_c) with g(c, param2; param3)
= k'(c) from one probe of the shell family at param3 (:meth:`ShellFamily.probe`: a solve
at fixed (c, param2) with k free and one bordered solve) and g_c its central difference
in c; J and dF/dmu are differences of probes.  :class:`~casshell.continuation.core.Continuer`
follows it from the cusp that :func:`~casshell.continuation.foldlevels.fold_curve`
locates at the scene's param3 to each requested value (its own step control; a value
is reached by a last step at that value), on each mesh level apart, and the levels'
cusps are extrapolated.
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sps

from ..discrete.kkt import KKTPoint
from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import versions
from ..solvers.cascade import DEFAULT_N
from ..solvers.newton import Acceptance
from .core import Continuer, SmallSystem
from .curves import Cusp, CuspCurve
from .family import Probe, ShellFamily, probe_near
from .foldlevels import _point, fold_curve

__all__ = ["cusp_curve", "CuspSystem"]

_HC = 1e-4  # half-width of the central difference of k'(c) in c, relative to 1 + |c|:
#             its truncation moves the zero of g_c by O(_HC^2), rounding of k' (about
#             1e-12) enters g_c as 1e-8
_HJ = 1e-4  # the forward-difference steps of J (in param2) and dF/dmu (in param3)
_TOL_C, _TOL_V = 1e-7, 1e-11  # accepted distance of c and param2 from the cusp (relative)
_COARSE = 1e2  # the coarse meshes' tolerances are this factor looser: their values
#                enter the extrapolation only through differences of 1e-7 and more


class CuspSystem(SmallSystem):
    """The cusp conditions k'(c) = k''(c) = 0 as a continuation system: z = (c, param2)
    (c the branch coordinate d), mu = param3.  ``family(v3)`` returns the shell family
    (one mesh level) at param3 = v3; ``seed`` is a probe at the cusp (or near it) at
    param3 = ``v3``.  F = (g, (g(c + h) - g(c - h)) / 2h) with g = k'(c) of the probe at
    (c, param2) and h = 1e-4 (1 + |c|); J from those probes (g_c, and g_cc by the
    second difference) and from the same three at param2 + 1e-4 (1 + |param2|); dF/dmu
    from the three at param3 + 1e-4 (1 + |param3|).  A point is accepted where the
    Newton distance J^-1 F (the nearest evaluated J) is at most 1e-7 (1 + |c|) in c and
    1e-11 (1 + |param2|) in param2 (``loose``: 100 times those)."""

    W = (1.0, 1.0, 1.0)  # arclength in the (c, param2, param3) space

    def __init__(self, family, seed: Probe, v3: float, loose: bool = False):
        self.family, self.loose = family, loose
        self._families: dict[float, object] = {}
        self._probes: dict[tuple, Probe] = {}  # the last 96 made
        self._pinned: dict[tuple, Probe] = {(float(v3), float(seed.d), float(seed.v2)): seed}
        self._jacobians: list[tuple[np.ndarray, np.ndarray]] = []  # (w, J) evaluated

    def _family(self, v3: float):
        if v3 not in self._families:
            if len(self._families) > 4:
                self._families.pop(next(iter(self._families)))
            self._families[v3] = self.family(v3)
        return self._families[v3]

    def probe_at(self, v3: float, c: float, v2: float) -> Probe | None:
        """The probe at (c, param2 = v2) of the family at param3 = v3, made once; started
        from the nearest probe made (moved along its branch tangent and its derivative
        in param2 when it is of the same family)."""
        key = (float(v3), float(c), float(v2))
        got = self._pinned.get(key) or self._probes.get(key)
        if got is not None:
            return got
        made = [*self._probes.items(), *self._pinned.items()]
        (kv3, _, _), base = min(made, key=lambda kp: math.dist(kp[0], key))
        p = probe_near(self._family(key[0]), base, v2, c, "d", moved=kv3 == key[0])
        if p is not None:
            self._probes[key] = p
            if len(self._probes) > 96:
                self._probes.pop(next(iter(self._probes)))
        return p

    def probe_of(self, w: np.ndarray) -> Probe | None:
        """The probe (the fold) at an evaluated point w = (c, param2, param3), kept."""
        key = (float(w[2]), float(w[0]), float(w[1]))
        if key not in self._pinned:
            p = self._probes.get(key) or self.probe_at(*key)
            if p is None:
                return None
            self._pinned[key] = p
        return self._pinned[key]

    def _stencil(self, v3: float, c: float, v2: float, centre: bool = True):
        """k'(c) at c - h, (c,) c + h, and h; None where a probe fails."""
        h = _HC * (1 + abs(c))
        ps = [self.probe_at(v3, c + s * h, v2) for s in ((-1, 0, 1) if centre else (-1, 1))]
        if any(p is None for p in ps):
            return None
        return [p.slope for p in ps], h

    def _shifted(self, v3: float, c: float, v2: float) -> np.ndarray | None:
        """F at a point a difference step away, from the two probes at c +- h (g as
        their mean: O(h^2) off, far below the step's own truncation)."""
        got = self._stencil(v3, c, v2, centre=False)
        if got is None:
            return None
        (gm, gp), h = got
        return np.array([0.5 * (gm + gp), (gp - gm) / (2 * h)])

    def evaluate(self, w, derivative=True):
        c, v2, v3 = (float(x) for x in w)
        nan = np.full(2, math.nan)
        bad = KKTPoint(nan, sps.csc_matrix(np.full((2, 2), math.nan)),
                       nan if derivative else None)
        got = self._stencil(v3, c, v2)
        if got is None:
            return bad
        (gm, g0, gp), h = got
        F = np.array([g0, (gp - gm) / (2 * h)])
        mean = np.array([0.5 * (gm + gp), F[1]])  # F as _shifted reads it, for the columns
        hv = _HJ * (1 + abs(v2))
        side = self._shifted(v3, c, v2 + hv)
        if side is None:
            return bad
        J = np.array([[F[1], (side[0] - mean[0]) / hv],
                      [(gp - 2 * g0 + gm) / (h * h), (side[1] - F[1]) / hv]])
        p = self.probe_of(w)
        q = self._probes.get((v3, c + h, v2 + hv))
        base = self._probes.get((v3, c + h, v2))
        if q is not None and base is not None and len(q.state.w) == len(p.state.w):
            p.dw = (q.state.w - base.state.w) / hv  # node by node: nodes move smoothly
        Fmu = None
        if derivative:
            h3 = _HJ * (1 + abs(v3))
            up = self._shifted(v3 + h3, c, v2)
            if up is None:
                return bad
            Fmu = (up - mean) / h3
        self._jacobians = [(np.array(w, dtype=float), J)] + self._jacobians[:7]
        return KKTPoint(F, sps.csc_matrix(J), Fmu)

    def residual(self, w):
        c, v2, v3 = (float(x) for x in w)
        got = self._stencil(v3, c, v2)
        F = np.full(2, math.nan)
        if got is not None:
            (gm, g0, gp), h = got
            F = np.array([g0, (gp - gm) / (2 * h)])
        return KKTPoint(F, sps.csc_matrix(np.full((2, 2), math.nan)))

    def factor(self, P):
        return _Dense2(P)

    def check(self, w, P, floor=True):
        F = np.asarray(P.F, dtype=float)
        J = P.J.toarray()
        if not np.isfinite(J).all():
            near = [(math.dist(v, w), Jv) for v, Jv in self._jacobians if np.isfinite(Jv).all()]
            if not near:
                return Acceptance(False, math.inf, 0.0)
            J = min(near, key=lambda e: e[0])[1]
        if not np.isfinite(F).all():
            return Acceptance(False, math.inf, 0.0)
        try:
            dist = np.abs(np.linalg.solve(J, F))
        except np.linalg.LinAlgError:
            return Acceptance(False, math.inf, 0.0)
        f = _COARSE if self.loose else 1.0
        ok = dist[0] <= f * _TOL_C * (1 + abs(w[0])) and dist[1] <= f * _TOL_V * (1 + abs(w[1]))
        return Acceptance(bool(ok), float(max(dist)), 0.0)


class _Dense2:
    """The factorisation of CuspSystem's 2 x 2 J (its bordered system is 3 x 3)."""

    def __init__(self, P: KKTPoint):
        self.P, self.J = P, P.J.toarray()
        if not np.isfinite(self.J).all():
            raise np.linalg.LinAlgError("not finite")

    def solve(self, b):
        return np.linalg.solve(self.J, np.asarray(b, dtype=float))

    def solve_bordered(self, Fmu, row, rhs, refinements: int = 1):
        A = np.zeros((3, 3))
        A[:2, :2], A[:2, 2], A[2] = self.J, Fmu, row
        return np.linalg.solve(A, rhs)


_STEP = 0.1  # the largest step along the cusp curve (arclength in (c, param2, param3))


def cusp_curve(scene="volvox", model=DEFAULT_MODEL, param: str = "k", param2: str = "w",
               param3: str = "t", values=(0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25),
               *, n: int = DEFAULT_N, params: dict | None = None, options=None,
               through: float = 0.8, levels: int = 3, step: float = _STEP,
               progress: bool | None = None) -> CuspCurve:
    """The cusp (the critical param2, w*) as ``param3`` (t) takes ``values``: located by
    :func:`~casshell.continuation.foldlevels.fold_curve` at the scene's param3 (or
    ``params[param3]``), then followed by the continuation core as the zero set of
    :class:`CuspSystem` (steps of at most ``step`` in arclength), up and down, to each
    value in turn, on each of ``levels`` nested meshes, and extrapolated.  A side ends
    at the first value not reached on every mesh (``ends`` says why).  ``param`` is the
    branches' parameter (k) and ``param2`` the fold curve's second one (w); ``n``: the
    finest mesh's intervals; ``model`` defaults to ``"large-bending"`` (as every
    analysis); ``options``: the keywords from ``through`` on (but ``progress``) as one
    mapping; ``progress``: a bar over the meshes and sides (None: in a terminal or
    notebook; False: none; a callable)."""
    through, levels, step = merged_options("cusp_curve", options, dict(
        through=through, levels=levels, step=step),
        dict(through=0.8, levels=3, step=_STEP)).values()
    t0 = time.perf_counter()
    sc, md = get_scene(scene), get_model(model)
    if param3 not in sc.names or param3 in (param, param2):
        raise InputError(f"param3 must be another parameter of scene {sc.name!r}, not {param3!r}")
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise InputError(f"step must be > 0, not {step!r}")
    params = dict(params or {})
    start = float(params.pop(param3, sc.resolve({}, **{param: 0.0})[param3]))
    values = sorted({float(v) for v in values})
    if not values or not all(math.isfinite(v) for v in values):
        raise InputError("cusp_curve needs finite values of param3")
    for v in values:  # each value is a valid scene (range checks) before any work
        sc.resolve({**params, param3: v}, **{param: 0.0, param2: through})
    with Progress(f"cusp curve ({md.name}, {param2}* over {param3})", 0, 1 + 2 * levels,
                  progress) as bar:
        fc = fold_curve(sc, md, param, param2, through=through, hi=through, n=n, levels=levels,
                        params={**params, param3: start}, others=False, progress=False)
        if fc.cusp is None or len(fc._cusps) < levels:
            raise SolverError(f"no cusp at {param3} = {start:g} to start from")

        def family(j):
            return lambda v3: ShellFamily(sc, md, param, param2, {**params, param3: v3}, n, j)

        tracks = []
        for j, seed in enumerate(fc._cusps[:levels]):  # the cusp of each level, solved again
            system = CuspSystem(family(j), seed, start, loose=j > 0)  # on its system
            cont = Continuer(system)
            st = cont.solve_at(np.array([seed.d, seed.v2, start]))
            if st is None:
                raise SolverError(f"the cusp at {param3} = {start:g} could not be solved on the "
                                  "cusp curve's system")
            tracks.append((system, cont, st))
        done = 1
        bar.update(done, f"the cusp at {param3} = {start:g}")
        found = {start: _point([s.probe_of(st.w) for s, _, st in tracks], Cusp)}
        ends = []
        for side in ([v for v in values if v > start], [v for v in reversed(values) if v < start]):
            per_level = []
            for _, cont, st in tracks:
                per_level.append(_follow_through(cont, st, side, step))
                done += 1
                bar.update(done, f"{len(per_level)} of {len(tracks)} meshes, "
                                 f"{'up' if side and side[0] > start else 'down'}")
            reached = min(len(got) for got in per_level)
            hist = [(start, [s.probe_of(st.w) for s, _, st in tracks])]
            for i, target in enumerate(side[:reached]):
                cusps = [s.probe_of(got[i].w) for (s, _, _), got in zip(tracks, per_level)]
                hist = (hist + [(target, cusps)])[-2:]
                found[target] = _point(cusps, Cusp)
            why = "range" if reached == len(side) else \
                _why_cusp_ends(sc, md, param, param2, param3, params, hist, side[reached])
            ends.append({"side": "up" if side and side[0] > start else "down", "reason": why})
    vals = values if start in values else sorted(values + [start])
    return CuspCurve(sc, md, param, param2, param3, params, n, vals,
                     [found.get(v) for v in vals], levels, time.perf_counter() - t0, ends,
                     versions(), {"through": float(through), "step": float(step)})


def _follow_through(cont: Continuer, st, targets: list[float], step: float) -> list:
    """The states at the values ``targets`` (in order, all on one side of st's param3)
    of the cusp curve followed from st by the continuer (pseudo-arclength, steps of at
    most ``step``): each value passed between two accepted points is solved at that
    value from both (their secant the predictor); the last is the follow's end.  Stops
    at the first value not reached."""
    if not targets:
        return []
    got, pending = [], list(targets)
    direction = 1.0 if targets[0] > st.w[-1] else -1.0

    def on_point(new, tau, out):
        prev = out.states[-2]
        while len(pending) > 1 and (pending[0] - prev.w[-1]) * (new.w[-1] - pending[0]) >= 0:
            v = pending[0]
            hit = new if new.w[-1] == v else cont.fixed(prev, v, [new], derivative=False)
            if hit is None:
                return "failed"
            got.append(hit)
            pending.pop(0)
        return None

    out = cont.follow(st, direction, float(st.w[-1]), targets[-1], step=0.5 * step,
                      max_step=step, min_step=step / 32, max_points=400, max_angle=30.0,
                      on_point=on_point)
    if out.reason != "reached":
        return got
    prev, end = out.states[-2], out.states[-1]
    for v in pending[:-1]:  # passed in the last step, before the end value
        hit = cont.fixed(prev, v, [end], derivative=False)
        if hit is None:
            return got
        got.append(hit)
    return got + [end]


def _why_cusp_ends(sc, md, param, param2, param3, params, hist, target) -> str:
    """Why the cusp could not be continued to param3 = ``target``: it reaches the
    model's constriction limit (|eta| = eta_limit at a param below the cusp's, predicted
    linearly from the last two cusps), or no cusp was found there by the solver."""
    (va, ca), prev = hist[-1], (hist[-2] if len(hist) >= 2 else None)
    k_pred = ca[0].k
    if prev is not None and prev[0] != va:
        k_pred += (ca[0].k - prev[1][0].k) * (target - va) / (va - prev[0])
    if md.eta_limit is not None:
        p = sc.resolve({**params, param3: target, param2: ca[0].v2}, **{param: 0.0})
        k_c = sc.parameter_at_eta(param, p, 0.0, max(4.0 * abs(k_pred), 1.0), md.eta_limit)
        if k_c is not None and k_c <= 1.02 * k_pred:
            return (f"the cusp reaches the constriction limit before {param3} = {target:g}: "
                    f"there |eta| = {md.eta_limit:g} at {param} = {k_c:.4f}, below the cusp's "
                    f"{param} = {k_pred:.4f} extrapolated from the last cusps (the "
                    f"{md.name} energy is defined only for |eta| < {md.eta_limit:g})")
    return (f"no cusp found at {param3} = {target:g} (the cusp curve followed from "
            f"{param3} = {va:g} could not be continued there: its Newton corrector failed "
            f"at every step size down to 1/32 of the step)")
