"""The critical bend width: where the (k, d) curve first becomes multivalued.

Below the critical width the curve k(d) rises monotonically; above it, it has an S
(two folds).  At the cusp where the two folds are born the smallest slope dk/dd along
the curve is zero, and near the cusp (k - k_c ~ a (w - w*)(d - d_c) + b (d - d_c)^3)
that smallest slope is a smooth function of w crossing zero at w*.  So

    g(w) = min over the branch of tau_k / |(tau_k, grad d . tau_x)|

(the sine of the curve's angle in the (d, k) plane, = dk/dd near the cusp; tau the unit
tangent of the pseudo-arclength continuation, exact derivatives) is
computed for each trial width, the minimum refined by a march in small arclength
steps around it (vertex of a parabola), and w* is the root of g by Brent's method.
The cusp's k and d are those of
the minimum-slope point at w*.  The error estimate is Richardson's, from the same
computation on the nested coarse mesh, which runs first: its root narrows the fine
mesh's bracket to +-NARROW (the whole bracket again if the fine root is not there).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..app.progress import Progress
from ..discrete.mesh import check_resolution, make_mesh
from ..errors import InputError, SolverError
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..solvers.cascade import DEFAULT_N, check_n
from ..solvers.extrapolation import ORDER
from .core import Continuer
from .system import ShellSystem
from .trace import constriction_value

__all__ = ["CriticalWidth", "critical_width", "min_slope"]

NARROW = 5e-3  # half-width of the fine mesh's bracket around the coarse mesh's root


@dataclass
class CriticalWidth:
    """The critical width ``w`` with the cusp's ``k`` and ``d`` and their errors
    (``scene`` and ``model``: the objects searched)."""

    scene: object
    model: object
    w: float
    k: float
    d: float
    n: int
    error_estimate: dict = field(default_factory=dict)
    evaluations: list = field(default_factory=list)  # (w, min slope) pairs tried
    seconds: float = 0.0

    def summary(self) -> dict:
        return {"scene": self.scene.name, "model": self.model.name, "w": self.w, "k": self.k,
                "d": self.d, "n": self.n, "error_estimate": dict(self.error_estimate),
                "evaluations": [list(e) for e in self.evaluations], "seconds": self.seconds}


def _slope(system: ShellSystem, st, tau) -> float:
    """sin of the angle of the curve in the (d, k) plane: dk / sqrt(dk^2 + dd^2).

    Bounded, negative exactly where k decreases along the branch (between folds), and
    equal to dk/dd to first order near the cusp, where dk/dd is small."""
    x = system.x_of(st)
    tx = system.kkt.x_from(tau[:-1], np.zeros(len(system.xfix)))  # fixed unknowns do not move
    dd = float(system.disc.layout.d_gradient(system.nodes, x) @ tx)
    dk = float(tau[-1])
    return dk / math.hypot(dk, dd)


def min_slope(scene, model, w: float, n: int = DEFAULT_N, k_stop: float = 12.0,
              params: dict | None = None) -> tuple[float, float, float]:
    """(g, k, d): the smallest slope measure along the branch from k = 0 for bend width
    w (module docstring) and where it is attained."""
    sc, md = get_scene(scene), get_model(model)
    p = sc.resolve(params or {}, w=w, k=0.0)
    derived = sc.derived([*(params or {}), "w", "k"])
    stop = k_stop
    if md.eta_limit is not None:
        lim = constriction_value(sc, p, "k", 0.0, k_stop, md.eta_limit - 1e-3, derived)
        stop = lim if lim is not None else k_stop
    system = ShellSystem(sc, md, "k", p, n, derived=derived)
    cont = Continuer(system, mu_scale=stop)
    st0 = system.start(cont, 0.0)
    fol = cont.follow(st0, 1.0, 0.0, stop, step=0.01, max_step=0.03, min_step=1e-9,
                      max_points=5000, max_angle=10.0)
    if fol.reason != "reached":
        raise SolverError(f"trace at w={w:g} ended early: {fol.reason}")
    states, taus = fol.states, fol.tangents
    slopes = np.array([_slope(system, s, t) for s, t in zip(states, taus)])
    i = int(np.argmin(slopes))
    if i == 0 or i == len(states) - 1:  # monotone up to the end of the range: no cusp inside
        pt, _ = system.point(states[i], None, eigenvalues=False)
        return float(slopes[i]), pt.value, pt.d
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
    pt, _ = system.point(march[j][2], None, eigenvalues=False)
    return float(gmin), pt.value, pt.d


def _root(scene, model, n, bracket, k_stop, params, xtol, log, bar):
    from scipy.optimize import brentq

    cache: dict[float, tuple] = {}

    def g(w):
        if w not in cache:
            cache[w] = min_slope(scene, model, w, n, k_stop, params)
            log.append((w, *cache[w]))
            bar.update(len(log), f"w = {w:.6f}, min slope = {cache[w][0]:.3e}")
        return cache[w][0]

    lo, hi = bracket
    glo, ghi = g(lo), g(hi)
    if glo <= 0 or ghi >= 0:
        raise SolverError(f"no sign change of the minimum slope on [{lo:g}, {hi:g}] "
                          f"(values {glo:.3g}, {ghi:.3g}): the critical width is not "
                          f"bracketed; give another bracket")
    w_star = brentq(g, lo, hi, xtol=xtol)
    g(w_star)
    _, k, d = cache[w_star]
    return w_star, k, d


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


def critical_width(scene="volvox", model="classical", *, n: int = DEFAULT_N,
                   bracket: tuple[float, float] = (0.4, 0.8), k_stop: float = 12.0,
                   params: dict | None = None, xtol: float = 1e-5,
                   error_estimate: bool = True, progress: bool | None = None) -> CriticalWidth:
    """The bend width at which the (k, d) curve first becomes multivalued (the cusp),
    with its k and d; see the module docstring for the method and the error estimate."""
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
        err = {"method": "richardson-nested", "order": ORDER}
        if error_estimate:
            # the nested coarse mesh first (cheaper): its root narrows the fine search
            wc, kc, dc = _root(sc, md, n // 2, bracket, k_stop, params, xtol, [], bar)
            near = (max(lo, wc - NARROW), min(hi, wc + NARROW))
            try:
                w_star, k, d = _root(sc, md, n, near, k_stop, params, xtol, log, bar)
            except SolverError:  # the fine root is not that near: search the whole bracket
                w_star, k, d = _root(sc, md, n, bracket, k_stop, params, xtol, log, bar)
            f = 2**ORDER - 1
            err.update(w=abs(w_star - wc) / f, k=abs(k - kc) / f, d=abs(d - dc) / f,
                       coarse={"w": wc, "k": kc, "d": dc})
        else:
            w_star, k, d = _root(sc, md, n, bracket, k_stop, params, xtol, log, bar)
    return CriticalWidth(scene=sc, model=md, w=w_star, k=k, d=d, n=n,
                         error_estimate=err, evaluations=[tuple(e) for e in log],
                         seconds=time.perf_counter() - t0)
