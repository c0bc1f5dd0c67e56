"""The critical bend width: where the (k, d) curve first becomes multivalued.

Below the critical width the curve k(d) rises monotonically; above it, it has an S
(two folds).  At the cusp where the two folds are born the smallest slope dk/dd along
the curve is zero, and near the cusp (k - k_c ~ a (w - w*)(d - d_c) + b (d - d_c)^3)
that smallest slope is a smooth function of w crossing zero at w*.  So

    g(w) = min over the branch of tau_k / |(tau_k, grad d . tau_x)|

(the sine of the curve's angle in the (d, k) plane, = dk/dd near the cusp; tau the unit
tangent, exact derivatives) is computed for each trial width and w* is the root of g by
Brent's method.  The cusp's k and d are those of the minimum-slope point at w*.

Two ways to g(w), the same minimum:

* **global** (:func:`min_slope`): the whole branch from k = 0 by pseudo-arclength
  continuation, the minimum over its points, refined by a march in small arclength
  steps around it (vertex of a parabola).  Used at the ends of the bracket (they
  prove the sign change over the whole branch) and wherever the local search fails.
* **local** (default inside the search): the branch parametrised by d near the
  minimum-slope point of the nearest width already done (its state interpolated to
  this width's mesh, Newton at fixed d with k free), k'(d) exact from the tangent of
  that parametrisation ([J, F_k; grad d, 0] tau = e), and the minimum of k'(d) by
  three rounds of parabola vertices through d - delta, d, d + delta (delta = 0.02,
  0.004, 0.0008), the last vertex solved again exactly.  A dozen Newton solves instead
  of a whole trace; the tests check both give the same g and w*.

The reported w*, k and d are Richardson's extrapolations from the same computation on
the nested coarse mesh (the n-mesh values in ``w_mesh``, ``k_mesh``, ``d_mesh``, the
coarse mesh's in ``coarse``), with error bars |fine - coarse| / 3 (``error``: ``value2``
that of w, ``value`` of k, ``d`` of d); the coarse mesh runs first: its root narrows the fine mesh's bracket to +-NARROW (the whole
bracket again if the fine root is not there), and its minimum-slope state seeds the fine
mesh's local searches.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..discrete.mesh import check_resolution, make_mesh
from ..errors import InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import ErrorEstimate, ResultBase, _int, _num, versions
from ..results.fields import Codec, numbers
from ..solvers.cascade import DEFAULT_N, check_n
from ..solvers.extrapolation import ORDER, richardson
from .core import Continuer, State
from .levels import LevelSystem
from .system import ShellSystem
from .trace import constriction_value

__all__ = ["CriticalWidth", "critical_width", "min_slope"]

NARROW = 5e-3  # half-width of the fine mesh's bracket around the coarse mesh's root


@dataclass(eq=False)
class CriticalWidth(ResultBase):
    """The critical width ``w`` with the cusp's ``k`` and ``d`` (best estimates; module
    docstring) and their error bars in ``error`` (``value2``: w's, ``value``: k's,
    ``d``: d's; method ``"richardson-2"``, or ``"none"`` without the estimate); the
    n mesh's values in ``*_mesh`` and the coarse mesh's in ``coarse`` (w, k, d);
    ``evaluations``: the (w, min slope, k, d) tried on n; ``options``: the call's
    (bracket, k_stop, xtol, error_estimate, local)."""

    kind = "criticalwidth"
    version = 1
    codecs = {"error": Codec(lambda e, r: {"w": e.value2, "k": e.value, "d": e.d,
                                           "method": e.method, "order": e.order},
                             lambda e, kw, name: ErrorEstimate(
                                 method=str(e.get("method", "none")), value2=_num(e.get("w")),
                                 value=_num(e.get("k")), d=_num(e.get("d")),
                                 order=_int(e.get("order", ORDER), "order"))),
              "coarse": numbers(),
              "evaluations": Codec(lambda v, r: [list(e) for e in v],
                                   lambda v, kw, name: [tuple(_num(x) for x in row) for row in v])}
    derived = ("error_estimate",)

    scene: object
    model: object
    w: float
    k: float
    d: float
    n: int
    error: ErrorEstimate = field(default_factory=ErrorEstimate)
    evaluations: list = field(default_factory=list)  # (w, min slope, k, d) tried
    seconds: float = 0.0
    w_mesh: float = math.nan
    k_mesh: float = math.nan
    d_mesh: float = math.nan
    coarse: dict = field(default_factory=dict)  # the coarse mesh's w, k, d
    params: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    @property
    def error_estimate(self) -> dict:
        """The error bars as a dict (method, order; with the estimate w, k, d, coarse and
        mesh: the values of each mesh)."""
        out = {"method": "richardson-nested", "order": self.error.order}
        if self.error.method != "none":
            out.update(w=self.error.value2, k=self.error.value, d=self.error.d,
                       coarse=dict(self.coarse),
                       mesh={"w": self.w_mesh, "k": self.k_mesh, "d": self.d_mesh})
        return out

    summary = ResultBase.to_dict


def _slope(system: ShellSystem, st, tau) -> float:
    """sin of the angle of the curve in the (d, k) plane: dk / sqrt(dk^2 + dd^2).

    Bounded, negative exactly where k decreases along the branch (between folds), and
    equal to dk/dd to first order near the cusp, where dk/dd is small."""
    x = system.x_of(st)
    tx = system.kkt.x_from(tau[:-1], np.zeros(len(system.xfix)))  # fixed unknowns do not move
    dd = float(system.disc.layout.d_gradient(system.nodes, x) @ tx)
    dk = float(tau[-1])
    return dk / math.hypot(dk, dd)


@dataclass
class _Probe:
    """g(w) and where it is attained: k, d and the state (x, lam on ``system``'s mesh),
    the seed of a local search at a nearby width."""

    w: float
    g: float
    k: float
    d: float
    system: ShellSystem | None = None
    x: np.ndarray | None = None
    lam: np.ndarray | None = None
    local: bool = False


def _system_at(sc, md, w, n, params, derived) -> ShellSystem:
    """The continuation system in k at width w, based at k = 0 like the global way's,
    so that its multipliers have the same scaling (the stiffness at its base point)."""
    p = sc.resolve(params or {}, w=w, k=0.0)
    return ShellSystem(sc, md, "k", p, n, derived=derived)


def min_slope(scene, model, w: float, n: int = DEFAULT_N, k_stop: float = 12.0,
              params: dict | None = None) -> tuple[float, float, float]:
    """(g, k, d): the smallest slope measure along the branch from k = 0 for bend width
    w (module docstring, the global way) and where it is attained."""
    pr = _global_min_slope(get_scene(scene), get_model(model), w, n, k_stop, params)
    return pr.g, pr.k, pr.d


def _global_min_slope(sc, md, w: float, n: int, k_stop: float, params) -> _Probe:
    p = sc.resolve(params or {}, w=w, k=0.0)
    derived = sc.derived([*(params or {}), "w", "k"])
    stop = k_stop
    if md.eta_limit is not None:
        lim = constriction_value(sc, p, "k", 0.0, k_stop, md.eta_limit - 1e-3, derived)
        stop = lim if lim is not None else k_stop
    system = _system_at(sc, md, w, n, params, derived)
    cont = Continuer(system, mu_scale=stop)
    st0 = system.start(cont, 0.0)
    fol = cont.follow(st0, 1.0, 0.0, stop, step=0.01, max_step=0.03, min_step=1e-9,
                      max_points=5000, max_angle=10.0)
    if fol.reason != "reached":
        raise SolverError(f"trace at w={w:g} ended early: {fol.reason}")
    states, taus = fol.states, fol.tangents
    slopes = np.array([_slope(system, s, t) for s, t in zip(states, taus)])
    i = int(np.argmin(slopes))

    def probe(g, st):
        pt, (x, lam) = system.point(st, None, eigenvalues=False)
        return _Probe(w, float(g), pt.value, pt.d, system, x, lam)

    if i == 0 or i == len(states) - 1:  # monotone up to the end of the range: no cusp
        pt, _ = system.point(states[i], None, eigenvalues=False)  # inside, and no seed
        return _Probe(w, float(slopes[i]), pt.value, pt.d)
    # refine: march from state i-1 past state i+1 in small arclength steps, then take
    # the vertex of the parabola through the three smallest slopes (error O(step^3))
    W = cont.W

    def arclen(a, b):
        return float(np.sqrt((a.w - b.w) @ (W * (a.w - b.w))))

    total = arclen(states[i - 1], states[i]) + arclen(states[i], states[i + 1])
    ds = total / 40
    st, tau = states[i - 1], taus[i - 1]
    sig, march = 0.0, [(0.0, slopes[i - 1], st)]
    while sig < total and ds > total * 1e-6:
        new = cont.correct(st.w + ds * tau, st.w, tau, ds)
        if new is None:
            ds *= 0.5
            continue
        tau = cont.tangent(new, tau)
        st, sig = new, sig + ds
        march.append((sig, _slope(system, st, tau), st))
    if len(march) < 5:
        raise SolverError(f"corrector failed refining the minimum slope at w={w:g}")
    j = int(np.argmin([m[1] for m in march]))
    j = min(max(j, 1), len(march) - 2)
    x3 = np.array([march[j + q][0] for q in (-1, 0, 1)])
    y3 = np.array([march[j + q][1] for q in (-1, 0, 1)])
    c2, c1, c0 = np.polyfit(x3 - x3[1], y3, 2)
    gmin = c0 - c1**2 / (4 * c2) if c2 > 0 else float(y3.min())
    return probe(gmin, march[j][2])


_LOCAL_DELTAS = (0.02, 0.004, 0.0008)  # half-widths in d of the local vertex rounds
_LOCAL_REACH = 0.2  # farthest in d a local search may move from its seed


def _local_min_slope(sc, md, w: float, n: int, params, seed: _Probe) -> _Probe | None:
    """g(w) by the local way (module docstring) from the seed of a nearby width; None
    if a solve fails or the minimum is not where the seed says (then the global way)."""
    derived = sc.derived([*(params or {}), "w", "k"])
    system = _system_at(sc, md, w, n, params, derived)
    lv = LevelSystem(system, fine=seed.system)
    w0 = lv.restrict(seed.x, seed.lam)
    cache: dict[float, tuple] = {}

    def at(d, start):
        if d not in cache:
            st = lv.at_d(start.w if isinstance(start, State) else start, seed.k, d)
            if st is None:
                return None
            dk = lv.d_slope(st)
            cache[d] = (dk / math.hypot(1.0, dk), st)  # sine of the angle
        return cache[d]

    d0, start = seed.d, w0
    for delta in _LOCAL_DELTAS:
        vals = [at(d, start) for d in (d0 - delta, d0, d0 + delta)]
        if any(v is None for v in vals):
            return None
        gm, g0, gp = (v[0] for v in vals)
        curv = gm - 2 * g0 + gp
        if not curv > 0:  # not a minimum of the slope
            return None
        d0 = d0 - delta * (gp - gm) / (2 * curv)
        if abs(d0 - seed.d) > _LOCAL_REACH:
            return None
        start = vals[1][1]
    best = at(d0, start)
    if best is None:
        return None
    g, st = best
    pt, (x, lam) = system.point(st, None, eigenvalues=False)
    return _Probe(w, g, pt.value, pt.d, system, x, lam, local=True)


def _root(scene, model, n, bracket, k_stop, params, xtol, log, bar, seed=None,
          local=True):
    """w* on [lo, hi] by Brent's method on g (module docstring): the global way at the
    ends (unless ``seed``, a probe near the bracket, starts the local searches) and
    the local way inside, seeded by the nearest width done so far (the next nearest
    where that fails)."""
    from scipy.optimize import brentq

    cache: dict[float, _Probe] = {}
    seeds = [seed] if seed is not None else []

    def g(w):
        if w not in cache:
            pr = None
            for near in sorted(seeds, key=lambda q: abs(q.w - w)) if local else ():
                pr = _stepped(scene, model, w, n, params, near, seeds)
                if pr is not None:
                    break
            if pr is None:
                pr = _global_min_slope(scene, model, w, n, k_stop, params)
            cache[w] = pr
            if pr.system is not None:
                seeds.append(pr)
            log.append((w, pr.g, pr.k, pr.d))
            bar.update(len(log), f"w = {w:.6f}, min slope = {pr.g:.3e}")
        return cache[w].g

    lo, hi = bracket
    glo, ghi = g(lo), g(hi)
    if glo <= 0 or ghi >= 0:
        raise SolverError(f"no sign change of the minimum slope on [{lo:g}, {hi:g}] "
                          f"(values {glo:.3g}, {ghi:.3g}): the critical width is not "
                          f"bracketed; give another bracket")
    w_star = brentq(g, lo, hi, xtol=xtol)
    g(w_star)
    return cache[w_star]


_STEP_DEPTH = 2  # halvings of the distance in w a local search may take from its seed


def _stepped(sc, md, w, n, params, seed: _Probe, seeds: list, depth: int = _STEP_DEPTH):
    """The local way at w from seed, or through the middle width first (recursively, up
    to ``depth`` halvings of the distance) where the direct search fails; the probes
    of the middle widths join ``seeds``.  None if that fails too."""
    pr = _local_min_slope(sc, md, w, n, params, seed)
    if pr is not None or depth == 0:
        return pr
    mid = _stepped(sc, md, 0.5 * (seed.w + w), n, params, seed, seeds, depth - 1)
    if mid is None:
        return None
    seeds.append(mid)
    return _stepped(sc, md, w, n, params, mid, seeds, depth - 1)


def _check_before_searching(sc, n, bracket, params, error_estimate) -> None:
    """Everything the search would refuse only after minutes of tracing: w and k given
    (the search varies them), n/2 of the error estimate too small, a mesh (n, and n/2 of
    the estimate) that does not resolve the steps at the bracket's widths."""
    for key in params or {}:
        if sc.aliases.get(key, (key,))[0] in ("w", "k"):
            raise InputError(f"parameter {key} conflicts with the critical-width search, "
                             f"which varies w and k")
    if error_estimate:
        try:
            check_n(n // 2)
        except InputError:
            raise InputError(f"the error estimate repeats the search on n/2 = {n // 2} "
                             f"intervals: use n >= 32, or no error estimate") from None
    levels = ((n, 1),) + (((n // 2, 2),) if error_estimate else ())
    for w in bracket:
        p = sc.resolve(params, w=w, k=0.0)
        for m, factor in levels:
            check_resolution(sc, p, make_mesh(sc, p, m), factor=factor,
                             remesh=lambda q, p=p, f=factor: make_mesh(sc, p, q // f))


def critical_width(scene="volvox", model=DEFAULT_MODEL, *, n: int = DEFAULT_N,
                   params: dict | None = None, options=None,
                   bracket: tuple[float, float] = (0.4, 0.8), k_stop: float = 12.0,
                   xtol: float = 1e-5, error_estimate: bool = True,
                   progress: bool | None = None, local: bool = True) -> CriticalWidth:
    """The bend width at which the (k, d) curve first becomes multivalued (the cusp),
    with its k and d; see the module docstring for the method and the error estimate
    (``local=False``: every trial width by the global way, whole traces).  ``scene``,
    ``n``, ``params``: as for :func:`casshell.solve`; ``model`` defaults to
    ``"large-bending"`` (as every analysis); ``bracket``: the widths bracketing the
    critical one; ``k_stop``: where the traces stop in k; ``xtol``: the tolerance in w;
    ``error_estimate``: repeat on the coarser meshes for the error bars; ``progress``: a
    bar (None: in a terminal or notebook); ``options``: the keywords from ``bracket``
    on (but ``progress``) as one mapping."""
    bracket, k_stop, xtol, error_estimate, local = merged_options("critical_width", options, {
        "bracket": bracket, "k_stop": k_stop, "xtol": xtol, "error_estimate": error_estimate,
        "local": local}, {"bracket": (0.4, 0.8), "k_stop": 12.0, "xtol": 1e-5,
                          "error_estimate": True, "local": True}).values()
    n = check_n(n)
    sc, md = get_scene(scene), get_model(model)
    if "w" not in sc.names or "k" not in sc.names:
        raise InputError(f"scene {sc.name!r} has no bend width w and curvature k")
    try:
        lo, hi = (float(b) for b in bracket)
    except (TypeError, ValueError):
        raise InputError(f"bracket must be two numbers (lo, hi), not {bracket!r}") from None
    if not (0 < lo < hi < math.inf):
        raise InputError(f"bracket must satisfy 0 < lo < hi, not {bracket!r}")
    _check_before_searching(sc, n, (lo, hi), params, error_estimate)
    t0 = time.perf_counter()
    log: list = []
    with Progress(f"critical width ({md.name})", 0, 30, progress) as bar:
        err = ErrorEstimate(order=ORDER)
        fine_values = {}
        if error_estimate:
            # the nested coarse mesh first (cheaper): its root narrows the fine search
            # and its minimum-slope state seeds it
            rc = _root(sc, md, n // 2, bracket, k_stop, params, xtol, [], bar, local=local)
            wc, kc, dc = rc.w, rc.k, rc.d
            near = (max(lo, wc - NARROW), min(hi, wc + NARROW))
            try:
                rf = _root(sc, md, n, near, k_stop, params, xtol, log, bar,
                           seed=rc if local else None, local=local)
            except SolverError:  # the fine root is not that near: search the whole bracket
                rf = _root(sc, md, n, bracket, k_stop, params, xtol, log, bar, local=local)
            f = 2**ORDER - 1
            # the best estimates are the Richardson values (error bars |fine - coarse|/3,
            # as extrapolate() gives for two levels); the n-mesh values are kept
            err = ErrorEstimate(method="richardson-2", order=ORDER, value2=abs(rf.w - wc) / f,
                                value=abs(rf.k - kc) / f, d=abs(rf.d - dc) / f)
            fine_values = {"w_mesh": rf.w, "k_mesh": rf.k, "d_mesh": rf.d,
                           "coarse": {"w": wc, "k": kc, "d": dc}}
            w_star, k, d = (richardson(a, b) for a, b in ((rf.w, wc), (rf.k, kc), (rf.d, dc)))
        else:
            rf = _root(sc, md, n, bracket, k_stop, params, xtol, log, bar, local=local)
            w_star, k, d = rf.w, rf.k, rf.d
            fine_values = {"w_mesh": rf.w, "k_mesh": rf.k, "d_mesh": rf.d}
    return CriticalWidth(scene=sc, model=md, w=w_star, k=k, d=d, n=n, error=err,
                         evaluations=[tuple(e) for e in log],
                         seconds=time.perf_counter() - t0, **fine_values,
                         params=dict(params or {}), versions=versions(),
                         options={"bracket": [lo, hi], "k_stop": float(k_stop),
                                  "xtol": float(xtol), "error_estimate": bool(error_estimate),
                                  "local": bool(local)})
