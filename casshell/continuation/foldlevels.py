"""The fold curve on nested meshes: :func:`fold_curve` (the walk of
:mod:`casshell.continuation.foldwalk` on the finest mesh, each point and the cusp
solved again on the coarser meshes at the same c and extrapolated) and
:func:`cusp_of`; the module :mod:`casshell.continuation.foldcurve` describes the method.
"""
from __future__ import annotations

import math
import time
import warnings

from ..discrete.mesh import check_resolution, coarsen, make_mesh
from ..errors import CasshellWarning, InputError, SolverError
from ..problem.arguments import DEFAULT_MODEL, merged_options
from ..progress import Progress
from ..results import ErrorEstimate, versions
from ..solvers.cascade import DEFAULT_N
from ..solvers.extrapolation import extrapolate
from .curves import Cusp, FoldCurve, FoldCurvePoint
from .family import Probe, ShellFamily, checked_curve_input
from .foldwalk import _COARSE_TOL, _cusp_near, _extremum, _fold_at, _march, _piece

__all__ = ["fold_curve", "cusp_of"]


def _point(levels: list[Probe], cls=FoldCurvePoint) -> FoldCurvePoint:
    fine = levels[0]
    k, ek, method = extrapolate([p.k for p in levels])
    w, ew, _ = extrapolate([p.v2 for p in levels])
    e, ee, _ = extrapolate([p.energy for p in levels])
    d, ed, _ = extrapolate([p.d for p in levels])  # the same d, except at the cusp
    return cls(d=d, value=k, value2=w, energy=e,
               error=ErrorEstimate.bars(method, value=ek, value2=ew, energy=ee, d=ed),
               value_mesh=fine.k, value2_mesh=fine.v2)


def fold_curve(scene="volvox", model=DEFAULT_MODEL, param: str = "k", param2: str = "w", *,
               n: int = DEFAULT_N, params: dict | None = None, options=None,
               through: float = 0.8, lo: float | None = None, hi: float = 0.9,
               step: float = 0.1, levels: int = 3, stop: float = 12.0,
               others: bool = True, progress: bool | None = None) -> FoldCurve:
    """The fold curves of the branches in ``param`` over ``param2`` (the method: the
    docstring of :mod:`casshell.continuation.foldcurve`), followed by the continuation
    core while param2 stays in [lo, hi] (lo default 0), steps of at most ``step`` in
    the (branch coordinate, param2) plane (finer where needed), on ``levels`` nested
    meshes (3: extrapolated with error bars).  Piece 0 starts at the first two folds of
    the branch at ``param2 = through`` and runs through the cusp between them; with
    ``others``, every fold of the branch at ``param2 = hi`` not on piece 0 starts a
    further piece (a fold curve that reaches the branch from a part of the solution set
    not connected to it at ``through``).  A side passes the turning points of param2
    and ends at param2 = lo or hi (a last fold found at that value), where the solves
    become singular (a branch point), or where it cannot be followed: ``ends`` says
    which.  ``model`` defaults to ``"large-bending"`` (as every analysis); ``n``: the
    finest mesh's intervals; ``params``: the other scene parameters; ``stop``: where the
    starting traces stop in ``param``; ``options``: the keywords from ``through`` on (but
    ``progress``) as one mapping; ``progress``: a bar over the meshes (None: in a
    terminal or notebook; False: none; a callable).  Contact-free."""
    through, lo, hi, step, levels, stop, others = merged_options("fold_curve", options, dict(
        through=through, lo=lo, hi=hi, step=step, levels=levels, stop=stop, others=others),
        dict(through=0.8, lo=None, hi=0.9, step=0.1, levels=3, stop=12.0, others=True)).values()
    t0 = time.perf_counter()
    n, sc, md, params, lo, through, hi, step = checked_curve_input(
        "fold curve", scene, model, param, param2, n, levels, params, lo, through, hi, step)
    p0 = sc.resolve(params, **{param2: through, param: 0.0})
    nodes = make_mesh(sc, p0, n)
    coarse = []
    for j in range(1, levels):  # the coarse meshes must exist and resolve the scene
        if (len(nodes) - 1) % 2 or (len(nodes) - 1) // 2 < 16:
            raise InputError(f"{levels} nested meshes need n divisible by {2**(levels - 1)} "
                             f"with n/{2**(levels - 1)} >= 16 (n = {n}); or fewer levels")
        nodes = coarsen(nodes)
        coarse.append((j, nodes))
    for j, nodes_j in reversed(coarse):  # the coarsest first: its advice is the binding one
        try:  # (the advice names the n to ask for: factor 2**j)
            check_resolution(sc, p0, nodes_j, factor=2**j,
                             remesh=lambda m, f=2**j: make_mesh(sc, p0, m)[::f])
        except InputError as exc:
            raise InputError(f"level {j + 1} of {levels} (n/{2**j}) does not resolve the "
                             f"scene: {exc}; or fewer levels") from None
    with Progress(f"fold curve ({md.name}, {param} over {param2})", 0, levels + 1, progress) as bar:
        fams = [ShellFamily(sc, md, param, param2, params, n, j) for j in range(levels)]
        seeds = fams[0].first_folds(float(through), stop)
        located = []  # the cusps the continuation located on piece 0 (its folds in param2)
        main, between, main_ends = _march(fams[0], seeds, lo, float(hi), float(step),
                                          cusps=located)
        pieces, ends = [main], [dict(e, piece=0) for e in main_ends]
        bar.update(1, f"the curve through the cusp: {len(main)} points")
        if others and hi > through:
            for f in fams[0].folds_of(hi, stop):
                if any(_on_piece(piece, f) for piece in pieces):
                    continue
                pts, why = _piece(fams[0], f, lo, float(hi), float(step))
                ends += [dict(e, piece=len(pieces)) for e in why]
                pieces.append(pts)
        inside = [c for c in located if between[0] < c.d < between[1]]
        # the cusp: the continuation's fold of piece 0 in param2 between the seeds, refined
        # by parabola vertices through folds 1e-3 either side in d (the located one's d is
        # off by ~1e-6: J is a forward difference); else the extremum of the points
        cusp_fine = _cusp_near(fams[0], inside[0], inside[0].d, inside[0].v2, 1e-3) \
            if len(inside) == 1 else None
        if cusp_fine is None:
            cusp_fine = _extremum(fams[0], main, between=between)
        if cusp_fine is not None:  # a point of the curve too: brackets on either side of it
            for i, (a, b) in enumerate(zip(main[:-1], main[1:])):
                if a.coord == b.coord == "d" and min(a.d, b.d) < cusp_fine.d < max(a.d, b.d):
                    main.insert(i + 1, cusp_fine)
                    break
        bar.update(2, f"{len(pieces)} piece(s) on the finest mesh")
        per_point = [[p] for p in main]
        where = [0] * len(main) + [i for i, pc in enumerate(pieces[1:], 1) for _ in pc]
        per_point += [[p] for pc in pieces[1:] for p in pc]
        cusps = [cusp_fine] if cusp_fine is not None else []
        for j, fam in enumerate(fams[1:], start=1):  # coarser meshes at the same c, each
            shifts, rate = [], math.nan             # from the finer mesh's point, param2
            for i, chain in enumerate(per_point):   # moved by the mesh shift extrapolated
                if i and where[i] != where[i - 1]:  # from the last two points
                    shifts, rate = [], math.nan
                if len(chain) == j:
                    prev = chain[-1]
                    c = prev.at(prev.coord)
                    shift = 2 * shifts[-1] - shifts[-2] if len(shifts) >= 2 else \
                        (shifts[-1] if shifts else 0.0)
                    if math.isfinite(prev.rate_v2):  # the finer mesh's, at the same point
                        rate = prev.rate_v2
                    q = _fold_at(fam, c, prev.v2 + shift, prev.v2 + shift + 1e-6, prev, rate,
                                 prev.coord, tol=_COARSE_TOL)
                    if q is None and shift:
                        q = _fold_at(fam, c, prev.v2, prev.v2 + 1e-4, prev, coord=prev.coord,
                                     tol=_COARSE_TOL)
                    if q is not None:
                        chain.append(q)
                        shifts.append(q.v2 - prev.v2)
                        rate = q.rate
                else:
                    shifts, rate = [], math.nan
            bar.update(2 + j, f"mesh {j + 1} of {levels}")
            if len(cusps) == j:
                pts_c = [c[j] for c, i in zip(per_point, where) if len(c) > j and i == 0]
                cc = _extremum(fam, pts_c, between=between) if len(pts_c) >= 3 else None
                if cc is not None:
                    cusps.append(cc)
    points = [_point(chain) for chain in per_point]
    for p, i in zip(points, where):
        p.piece = i
    cusp = _point(cusps, Cusp) if cusps else None
    short = sum(len(chain) < levels for chain in per_point)
    if short or (cusp is not None and len(cusps) < levels):
        warnings.warn(f"fold curve: {short} of {len(points)} points"
                      f"{' and the cusp' if cusp is not None and len(cusps) < levels else ''}"
                      f" solved on fewer than {levels} meshes (their error bars come from "
                      f"fewer levels)", CasshellWarning, stacklevel=2)
    out = FoldCurve(sc, md, param, param2, params, n, points, cusp,
                    time.perf_counter() - t0, levels, ends, versions(),
                    {"through": through, "lo": lo, "hi": hi, "step": step, "stop": float(stop),
                     "others": bool(others)})
    out._fine, out._family, out._cusps, out._fold_at = pieces, fams[0], cusps, _fold_at
    return out


def _on_piece(piece: list[Probe], f: Probe, tol: float = 0.02) -> bool:
    """Whether the fold f (at param2 = f.v2) lies on a computed piece: between two of its
    consecutive points that bracket f.v2, within tol in d and in param."""
    for a, b in zip(piece[:-1], piece[1:]):
        if (a.v2 - f.v2) * (b.v2 - f.v2) > 0 or a.v2 == b.v2:
            continue
        s = (f.v2 - a.v2) / (b.v2 - a.v2)
        if abs(a.d + s * (b.d - a.d) - f.d) < tol and abs(a.k + s * (b.k - a.k) - f.k) < 10 * tol:
            return True
    return False


def cusp_of(scene="volvox", model="classical", param: str = "k", param2: str = "w", *,
            through: float = 0.8, n: int = DEFAULT_N, levels: int = 3,
            params: dict | None = None, step: float = 0.1) -> Cusp:
    """The cusp of the fold curve alone (its march stops once past the cusp)."""
    fc = fold_curve(scene, model, param, param2, through=through, hi=through, n=n,
                    levels=levels, params=params, step=step, others=False)
    if fc.cusp is None:
        raise SolverError("the fold curve has no cusp in its range")
    return fc.cusp
