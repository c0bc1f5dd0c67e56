"""Accuracy against wall time: the plain second-order minimiser and its extrapolations.

Volvox at (kb=-2, w=0.2) and (kb=-8.5, w=0.5), classical and large-bending models, n from
100 to 3200 (--quick: to 800).  For every (point, model, n), each route is timed after
one untimed call that builds the discretisations and compiles what it needs (so one-time
costs are excluded), as the median wall time of ``repeats`` cold solves (undeformed
initial guess), each a whole ``casshell.solve()`` call (validation, meshing, solves,
post-processing, contact check):

* ``plain``: ``solve(..., n, error_estimate=False)``: one solve on ``n``; its
  ``energy``/``d`` are second order.
* ``richardson``: ``solve(..., n)``: the nested solves on ``n/4``, ``n/2`` and ``n``;
  its two-level ``error.richardson_energy``/``_d`` (fourth order in the classical model).
* ``extrapolated`` (the default result): the same call's ``energy``/``d``, three levels
  (Romberg) on the default pole-graded mesh (``error.method == "romberg-3"``).
* ``ungraded``: the same on a mesh without pole grading (``MeshSpec(pole_grading=1)``),
  where the large-bending pole singularity limits the order.

Errors are taken against a reference: ``"bvp"`` (default) the Euler-Lagrange solution of
:func:`casshell.verify.bvp.solve_el` at ``bvp_tol`` (computed in the same run; relative
accuracy ~1e-11), or ``"minimiser"`` the extrapolated minimiser on the finest ``n``.
Both are recorded, with their difference, and the errors against both are in the JSON.
Observed orders come from successive errors, ``log(e_{i-1}/e_i) / log(n_i/n_{i-1})``.

Run:  python benchmarks/accuracy.py [--quick] [--reference bvp|minimiser] [--repeats N]
      [--ns N [N ...]] [--out DIR] [--json]
(the same as ``casshell bench accuracy [options]``).  Writes DIR/accuracy.json and
DIR/accuracy_<point>.png (DIR: benchmarks/results beside this script).

The functions (:func:`accuracy`, :func:`format_tables`, :func:`time_to_target`,
:func:`json_clean`, :func:`machine_info`, :func:`write_results`) are importable with
this folder on ``sys.path``; the other benchmarks share ``machine_info`` and
``write_results``.
"""
from __future__ import annotations

import argparse
import enum
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

_ROOT = str(Path(__file__).resolve().parents[1])
if _ROOT not in sys.path:  # run from a source checkout: use its casshell
    sys.path.insert(0, _ROOT)

__all__ = ["accuracy", "format_tables", "time_to_target", "json_clean", "machine_info",
           "write_results", "main", "POINTS", "MODELS", "ROUTES", "NS", "QUICK_NS", "RESULTS"]

RESULTS = Path(__file__).resolve().parent / "results"
POINTS: dict[str, dict[str, float]] = {
    "kb-2_w0.2": {"k": 2.0, "w": 0.2},
    "kb-8.5_w0.5": {"k": 8.5, "w": 0.5},
}
MODELS = ("classical", "large-bending")
NS = (100, 200, 400, 800, 1600, 3200)
QUICK_NS = (100, 200, 400, 800)
ROUTES = ("plain", "richardson", "extrapolated", "ungraded")


# ------------------------------------------------------------------------ shared helpers
def write_results(result: dict, path, t_start: float) -> Path:
    """Finish a benchmark's result (total seconds, load at the end) and write it as
    strict JSON, creating the folder."""
    result["seconds"] = time.perf_counter() - t_start
    result["machine"]["loadavg_end"] = list(os.getloadavg())
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_clean(result), indent=1, allow_nan=False))
    return path


def json_clean(obj):
    """NaN/inf to None, numpy scalars and arrays to Python, enums to their values:
    strict JSON."""
    if isinstance(obj, Mapping):
        return {str(k): json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, enum.Enum):
        return json_clean(obj.value)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.ndarray):
        return json_clean(obj.tolist())
    return obj


def machine_info() -> dict:
    import casadi
    import scipy

    return {"python": platform.python_version(), "platform": platform.platform(),
            "cpus": os.cpu_count(), "casadi": casadi.__version__, "scipy": scipy.__version__,
            "numpy": np.__version__, "loadavg": list(os.getloadavg())}


# ------------------------------------------------------------------------ measurements
def _bvp_reference(scene, model, params, tol):
    """E, d of the Euler-Lagrange solution (direct, or by continuation in k from 0)."""
    from casshell.errors import SolverError
    from casshell.verify.bvp import continue_el, solve_el

    t0 = time.perf_counter()
    try:
        r = solve_el(scene, model, params, tol=tol)
        how = "direct"
    except SolverError:
        r = continue_el(scene, model, params, name="k", start=0.0, tol=tol)
        how = "continuation in k from 0"
    return {"energy": r.energy, "d": r.d, "nodes": r.nodes, "tol": tol,
            "pole_method": r.settings.get("pole_method"), "route": how,
            "seconds": time.perf_counter() - t0}


def _build_seconds(sc, md, n, nested):
    """Build time of the discretisations one ``solve()`` on n uses (n; with the nested
    estimate also n/2 and, where the Newton cascade starts there, n/4), IPOPT's NLP
    graph included where it was built."""
    from casshell.discrete.boxscheme import get_discretisation

    ns = [n]
    if nested:
        ns.append(n // 2)
        if (n // 2) % 2 == 0 and n // 4 >= 16:
            ns.append(n // 4)
    total = 0.0
    for m in ns:
        disc = get_discretisation(sc, md, m)
        total += disc.build_seconds
        nlp = disc.__dict__.get("nlp")  # the IPOPT NLP, if it was ever needed
        if nlp is not None:
            total += nlp.build_seconds
    return total


def _time_route(scene, model, n, params, route, repeats):
    """Build (untimed call), then ``repeats`` timed cold solves; None if the route is
    not available at this n (InputError, e.g. the nested coarse mesh is too coarse)."""
    from casshell import solve
    from casshell.discrete.mesh import MeshSpec
    from casshell.errors import InputError
    from casshell.problem.models import get_model
    from casshell.problem.scenes import get_scene

    ee = route != "plain"
    mesh = MeshSpec(pole_grading=1) if route == "ungraded" else MeshSpec()
    t0 = time.perf_counter()
    try:
        solve(scene, model, n=n, error_estimate=ee, mesh=mesh, contact=False,
              params=params)
    except InputError as exc:
        return {"available": False, "reason": str(exc)}
    first_wall = time.perf_counter() - t0
    sc, md = get_scene(scene), get_model(model)
    build = _build_seconds(sc, md, n, ee)
    sols, walls = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sols.append(solve(scene, model, n=n, error_estimate=ee, mesh=mesh, contact=False,
                          params=params))
        walls.append(time.perf_counter() - t0)
    s = sols[-1]
    contact = _contact_seconds(s, sc)  # coarse solves skip the contact check
    out = {"available": True, "converged": all(x.converged for x in sols),
           "status": str(s.status), "iterations": s.iterations,
           "solve_seconds": statistics.median(x.solve_seconds for x in sols),
           "solve_seconds_all": [x.solve_seconds for x in sols],
           "solve_seconds_min": min(x.solve_seconds for x in sols),
           "wall_seconds": statistics.median(walls),
           "first_call_wall_seconds": first_wall, "build_seconds": build,
           "contact_check_seconds": contact,
           "fine_energy": s.energy_mesh, "fine_d": s.d_mesh}
    if ee:
        err = s.error
        extrapolated = err.method != "none"
        if route == "richardson":
            energy, d, method = err.richardson_energy, err.richardson_d, "richardson"
        else:  # the reported best values, if the nested solves gave an extrapolation
            energy = s.energy if extrapolated else math.nan
            d = s.d if extrapolated else math.nan
            method = err.method
        coarse = err.levels[1] if len(err.levels) > 1 else (None, math.nan, math.nan)
        out.update(energy=energy, d=d, extrapolation=method,
                   estimated_error_energy=err.energy if route != "richardson" else math.nan,
                   estimated_error_d=err.d if route != "richardson" else math.nan,
                   estimated_error_fine_d=err.d_mesh,
                   coarse_energy=coarse[1], coarse_d=coarse[2])
    else:
        out.update(energy=s.energy_mesh, d=s.d_mesh)
    return out


def _contact_seconds(sol, scene):
    """Time of the self-contact check that ``solve()`` runs on the finest solution
    (inside ``solve_seconds``), re-run here on the result."""
    from casshell.geometry import contact_check, deformed_thickness
    from casshell.problem.scene import POLE

    g = scene.evaluate(sol.s, sol.params)
    h = deformed_thickness(sol.params["t"], g["f0s"], g["f0phi"])
    t0 = time.perf_counter()
    contact_check(sol.rt, sol.zt, h, tuple(end == POLE for end in scene.ends))
    return time.perf_counter() - t0


def _orders(ns, errs):
    out = [math.nan]
    for i in range(1, len(ns)):
        a, b = errs[i - 1], errs[i]
        ok = a is not None and b is not None and a > 0 and b > 0 and \
            math.isfinite(a) and math.isfinite(b)
        out.append(math.log(a / b) / math.log(ns[i] / ns[i - 1]) if ok else math.nan)
    return out


def time_to_target(times, errs, target):
    """(first measured time with err <= target, its index, log-log interpolated crossing
    time) along a route, or (nan, None, nan) if never reached."""
    pts = [(t, e) for t, e in zip(times, errs)
           if t is not None and e is not None and math.isfinite(t) and math.isfinite(e)]
    for i, (t, e) in enumerate(pts):
        if e <= target:
            cross = t
            if i > 0 and e > 0:
                t0, e0 = pts[i - 1]
                if e0 > target and t0 < t:
                    f = math.log(e0 / target) / math.log(e0 / e)
                    cross = math.exp(math.log(t0) + f * (math.log(t) - math.log(t0)))
            idx = times.index(t)
            return t, idx, cross
    return math.nan, None, math.nan


def _projection(ns, times, errs, target):
    """Where a route that has not reached ``target`` would, from its last two points:
    n from the observed order of the error, time from the observed growth of the time
    with n (a projection, not a measurement)."""
    pts = [(n, t, e) for n, t, e in zip(ns, times, errs)
           if e is not None and math.isfinite(e) and e > 0]
    if len(pts) < 2 or pts[-1][2] <= target:
        return {}
    (n0, t0, e0), (n1, t1, e1) = pts[-2:]
    if not (e1 < e0 and t1 > t0):
        return {}
    p = math.log(e0 / e1) / math.log(n1 / n0)
    a = math.log(t1 / t0) / math.log(n1 / n0)
    n_need = n1 * (e1 / target) ** (1 / p)
    return {"projected_n": n_need, "projected_seconds": t1 * (n_need / n1) ** a,
            "projection_order": p, "projection_time_exponent": a}


def _plot(point, pres, models, path, reference, target):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    colours = {"classical": "C0", "large-bending": "C3"}
    styles = {"plain": ("o", "-"), "richardson": ("^", ":"), "extrapolated": ("s", "--"),
              "ungraded": ("x", "-.")}
    for model in models:
        mres = pres["models"][model]
        for route in ROUTES:
            rows = [r for r in mres["runs"] if r[route]["available"]]
            t = [r[route]["wall_seconds"] for r in rows]
            for ax, key in zip(axes, ("rel_error_energy", "error_d")):
                e = [r[route]["vs_" + reference][key] for r in rows]
                keep = [(a, b, r["n"]) for a, b, r in zip(t, e, rows)
                        if b is not None and math.isfinite(b) and b > 0]
                if not keep:
                    continue
                mk, ls = styles[route]
                ax.loglog([k[0] for k in keep], [k[1] for k in keep], marker=mk, ls=ls,
                          color=colours.get(model), label=f"{model}, {route}")
                for a, b, n in keep:
                    ax.annotate(str(n), (a, b), fontsize=6, xytext=(3, 2),
                                textcoords="offset points", color=colours.get(model))
    axes[0].set_ylabel("relative error in E")
    axes[1].set_ylabel("error in d")
    axes[1].axhline(target, color="k", lw=0.6, ls=":")
    for ax in axes:  # times labelled at 1, 2, 5 x 10^k (all minor labels would collide)
        ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v * 1e3:g} ms"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("wall time of a solve() call (median; one-time build excluded)")
        ax.grid(True, which="both", lw=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    k, w = pres["params"]["k"], pres["params"]["w"]
    fig.suptitle(f"volvox kb={-k:g}, w={w:g}: error vs time (reference: {reference}; labels: n)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def accuracy(points: Mapping[str, Mapping[str, float]] | Sequence[str] = POINTS,
             models: Sequence[str] = MODELS, ns: Sequence[int] | None = None,
             out_dir: str | os.PathLike | None = RESULTS, quick: bool = False,
             repeats: int = 3, reference: str = "bvp", bvp_tol: float = 1e-10,
             target_d: float = 1e-6, plot: bool = True, verbose: bool = True) -> dict:
    """Run the accuracy benchmark; returns (and writes to ``out_dir/accuracy.json``) a dict.

    ``points`` maps a label to scene parameters (or names keys of :data:`POINTS`);
    ``quick`` uses ``ns`` up to 800 unless ``ns`` is given.  ``reference`` is ``"bvp"``
    or ``"minimiser"`` (see the module docstring).  ``out_dir=None`` writes nothing.
    """
    if reference not in ("bvp", "minimiser"):
        raise ValueError("reference must be 'bvp' or 'minimiser'")
    if not isinstance(points, Mapping):
        points = {p: POINTS[p] for p in points}
    ns = tuple(sorted(ns if ns is not None else (QUICK_NS if quick else NS)))
    say = print if verbose else (lambda *a, **k: None)
    t_start = time.perf_counter()
    result = {"benchmark": "accuracy", "scene": "volvox", "ns": list(ns), "repeats": repeats,
              "reference": reference, "bvp_tol": bvp_tol, "target_d": target_d,
              "quick": quick, "machine": machine_info(), "points": {}}
    for label, params in points.items():
        params = dict(params)
        pres = {"params": params, "models": {}}
        for model in models:
            say(f"[accuracy] {label} {model}: BVP reference (tol {bvp_tol:g}) ...", flush=True)
            bvp = _bvp_reference("volvox", model, params, bvp_tol)
            runs = []
            for n in ns:
                row = {"n": n}
                for route in ROUTES:
                    row[route] = _time_route("volvox", model, n, params, route, repeats)
                runs.append(row)
                ex, pl = row["extrapolated"], row["plain"]
                say(f"  n={n:5d} plain {pl.get('wall_seconds', math.nan):7.4f}s "
                    f"d={pl.get('d', math.nan):.12f} | extrap "
                    f"{ex.get('wall_seconds', math.nan):7.4f}s d={ex.get('d', math.nan):.12f}",
                    flush=True)
            finest = [r for r in runs if r["extrapolated"]["available"]
                      and math.isfinite(r["extrapolated"]["d"])]
            if finest:
                f = finest[-1]
                mref = {"n": f["n"], "energy": f["extrapolated"]["energy"],
                        "d": f["extrapolated"]["d"]}
            else:  # no extrapolated run at any n: no minimiser reference
                mref = {"n": None, "energy": math.nan, "d": math.nan}
            refs = {"bvp": bvp, "minimiser": mref}
            for r in runs:
                for route in ROUTES:
                    rr = r[route]
                    if not rr["available"]:
                        continue
                    for name, ref in refs.items():
                        self_ref = name == "minimiser" and route == "extrapolated" \
                            and r["n"] == mref["n"]
                        eE = abs(rr["energy"] - ref["energy"])
                        ed = abs(rr["d"] - ref["d"])
                        rr["vs_" + name] = {
                            "error_energy": math.nan if self_ref else eE,
                            "rel_error_energy": math.nan if self_ref else eE / abs(ref["energy"]),
                            "error_d": math.nan if self_ref else ed}
            orders = {}
            to_target = {}
            for route in ROUTES:
                rows = [r for r in runs if r[route]["available"]]
                rn = [r["n"] for r in rows]
                orders[route] = {"n": rn}
                for name in refs:
                    for key in ("error_energy", "error_d"):
                        errs = [r[route]["vs_" + name][key] for r in rows]
                        orders[route][f"{key}_vs_{name}"] = _orders(rn, errs)
                    times = [r[route]["wall_seconds"] for r in rows]
                    errs = [r[route]["vs_" + name]["error_d"] for r in rows]
                    t, i, cross = time_to_target(times, errs, target_d)
                    to_target.setdefault(route, {})[name] = {
                        "first_n": rn[i] if i is not None else None, "first_seconds": t,
                        "interpolated_seconds": cross, **_projection(rn, times, errs, target_d)}
            best = {}
            for name in refs:
                cand = [(to_target[rt][name]["first_seconds"], rt) for rt in ROUTES
                        if math.isfinite(to_target[rt][name]["first_seconds"])]
                if cand:
                    t, rt = min(cand)
                    best[name] = {"route": rt, "n": to_target[rt][name]["first_n"], "seconds": t}
                else:
                    best[name] = {"route": None, "n": None, "seconds": math.nan}
            pres["models"][model] = {
                "bvp_reference": bvp, "minimiser_reference": mref,
                "minimiser_minus_bvp": {"energy": mref["energy"] - bvp["energy"],
                                        "rel_energy": (mref["energy"] - bvp["energy"]) / bvp["energy"],
                                        "d": mref["d"] - bvp["d"]},
                "runs": runs, "observed_orders": orders, "time_to_target_d": to_target,
                "fastest_to_target_d": best}
        result["points"][label] = pres
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        if plot:
            result["plots"] = {}
            for label, pres in result["points"].items():
                png = out / f"accuracy_{label}.png"
                _plot(label, pres, models, png, reference, target_d)
                result["plots"][label] = str(png)
        result["json"] = str(write_results(result, out / "accuracy.json", t_start))
    else:
        result["seconds"] = time.perf_counter() - t_start
    return result


def format_tables(result: dict) -> str:
    """Plain-text tables of an :func:`accuracy` result."""
    ref = result["reference"]
    lines = []
    for label, pres in result["points"].items():
        for model, m in pres["models"].items():
            b, mr, diff = m["bvp_reference"], m["minimiser_reference"], m["minimiser_minus_bvp"]
            lines.append(f"\n== volvox {label}, {model} ==")
            lines.append(f"BVP (tol {b['tol']:g}, {b['route']}, {b['seconds']:.1f}s): "
                         f"E={b['energy']:.12e} d={b['d']:.13f}")
            lines.append(f"minimiser extrapolated n={mr['n']}: E={mr['energy']:.12e} "
                         f"d={mr['d']:.13f}  minus BVP: rel dE={diff['rel_energy']:.1e} "
                         f"dd={diff['d']:.1e}")
            lines.append(f"errors vs {ref} reference; p = observed order")
            lines.append(f"{'n':>5} | " + " | ".join(
                f"{route[:10] + ' t[s]':>15} {'relerr E':>9} {'p':>5} {'err d':>9} {'p':>5}"
                for route in ROUTES))
            ords = m["observed_orders"]
            for r in m["runs"]:
                cells = [f"{r['n']:5d}"]
                for route in ROUTES:
                    rr = r[route]
                    w = 15
                    if not rr["available"]:
                        cells.append(f"{'n/a':>{w}} {'':>9} {'':>5} {'':>9} {'':>5}")
                        continue
                    o = ords[route]
                    i = o["n"].index(r["n"])
                    pE = o[f"error_energy_vs_{ref}"][i]
                    pd = o[f"error_d_vs_{ref}"][i]
                    v = rr["vs_" + ref]
                    cells.append(f"{rr['wall_seconds']:{w}.4f} {_e(v['rel_error_energy'])} "
                                 f"{_f(pE)} {_e(v['error_d'])} {_f(pd)}")
                lines.append(" | ".join(cells))
            last = m["runs"][-1]
            lines.append("contact check inside the call at n=%d: plain %.4fs of %.4fs, "
                         "extrapolated %.4fs of %.4fs" % (
                             last["n"], last["plain"].get("contact_check_seconds", math.nan),
                             last["plain"].get("wall_seconds", math.nan),
                             last["extrapolated"].get("contact_check_seconds", math.nan),
                             last["extrapolated"].get("wall_seconds", math.nan)))
            tt = m["time_to_target_d"]
            for route in ROUTES:
                q = tt[route][ref]
                if q["first_n"] is not None:
                    lines.append(f"d error <= {result['target_d']:g}, {route}: first at "
                                 f"n={q['first_n']} in {q['first_seconds']:.4f}s (log-log "
                                 f"crossing ~{q['interpolated_seconds']:.4f}s)")
                elif "projected_n" in q:
                    lines.append(f"d error <= {result['target_d']:g}, {route}: not reached; "
                                 f"projected n~{q['projected_n']:.0f}, ~{q['projected_seconds']:.2f}s"
                                 f" (order {q['projection_order']:.2f}, time ~ n^"
                                 f"{q['projection_time_exponent']:.2f})")
                else:
                    lines.append(f"d error <= {result['target_d']:g}, {route}: not reached")
            bst = m["fastest_to_target_d"][ref]
            lines.append(f"fastest to d error <= {result['target_d']:g}: {bst['route']} "
                         f"(n={bst['n']}, {bst['seconds']:.4f}s)")
    return "\n".join(lines)


def _e(x):
    return f"{x:9.2e}" if x is not None and math.isfinite(x) else f"{'-':>9}"


def _f(x):
    return f"{x:5.2f}" if x is not None and math.isfinite(x) else f"{'-':>5}"


# ------------------------------------------------------------------------ command line
class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors: one line on stderr, exit status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    ap = _Parser(prog="accuracy.py", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n up to 800 only")
    ap.add_argument("--out", default=str(RESULTS),
                    help="folder for the JSON and the plots (default: %(default)s)")
    ap.add_argument("--reference", choices=("bvp", "minimiser"), default="bvp",
                    help="what the errors are taken against (default: bvp)")
    ap.add_argument("--repeats", type=int, default=3, help="timed solves per point (median)")
    ap.add_argument("--ns", type=int, nargs="+", default=None, metavar="N",
                    help="mesh sizes (even, >= 16; default: 100 ... 3200, --quick: to 800)")
    ap.add_argument("--points", nargs="+", default=None, metavar="LABEL",
                    help=f"points to run (default all: {' '.join(POINTS)})")
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=MODELS,
                    help="energy models (default both)")
    ap.add_argument("--bvp-tol", type=float, default=1e-10,
                    help="tolerance of the BVP reference (default 1e-10)")
    ap.add_argument("--json", action="store_true", help="print the result as strict JSON")
    args = ap.parse_args(argv)
    if args.points is not None and not set(args.points) <= set(POINTS):
        ap.error(f"--points takes labels of {' '.join(POINTS)}, not {' '.join(args.points)}")
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, not {args.repeats}")
    if args.ns is not None and any(n < 16 or n % 2 for n in args.ns):
        ap.error(f"--ns takes even mesh sizes >= 16, not {' '.join(map(str, args.ns))}")
    res = accuracy(points=POINTS if args.points is None else args.points, models=args.models,
                   ns=args.ns, out_dir=args.out, quick=args.quick, repeats=args.repeats,
                   reference=args.reference, bvp_tol=args.bvp_tol, verbose=not args.json)
    if args.json:
        print(json.dumps(json_clean(res), allow_nan=False))
    else:
        print(format_tables(res))
        print(f"\ntotal {res['seconds']:.1f}s; wrote {res['json']} and "
              + ", ".join(res.get("plots", {}).values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
