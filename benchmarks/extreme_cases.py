"""Stiff and extreme cases: every case converges or fails with a clear message.

Matrix: thickness t in {0.01, 0.05, 0.15, 0.3}; the large-bending model at k = 0.99 and
0.999 of the constriction value k_c = 2 fp^2 / t (and the classical model at the same
k); smoothing widths delta in {0.005, 0.02, 0.05}; meshes n in {400, 1600, 6400}.
For each case: converged, status, iterations, solve time, error estimates of E and d,
the relative KKT residual, and the contact check.  A case that converges must pass
casshell's stationarity check (that is part of `converged`) and, checked here, the
independent numpy KKT check (casshell.verify.stationarity: below THRESHOLD, or, for the
stiffest cases, below 10 x its rounding floor, the change of the residual when the
solution is perturbed by 4 ulps); one that does not must say
why in `message`.  Where a case is solved on two meshes, the difference of the
extrapolated d must lie within the error estimates (no silently wrong estimate).

Run:  python benchmarks/extreme_cases.py [--quick] [--out PATH]
Writes benchmarks/results/extreme_cases.json (strict JSON; NaN written as null).
"""
import argparse
import itertools
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:  # this checkout's casshell; accuracy.py's helpers
        sys.path.insert(0, str(_p))

import casshell  # noqa: E402
from accuracy import json_clean  # noqa: E402
from casshell.errors import CasshellError  # noqa: E402
from casshell.verify import stationarity  # noqa: E402
from casshell.verify.stationarity import projected_gradient  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def cases(quick: bool):
    ts = (0.01, 0.05, 0.15, 0.3)
    fracs = (0.99, 0.999)
    deltas = (0.005, 0.02, 0.05)
    ns = (400, 1600) if quick else (400, 1600, 6400)
    for t, frac, delta, model in itertools.product(ts, fracs, deltas, ("large-bending", "classical")):
        for n in ns:
            if n == 6400 and not (delta == 0.02 and model == "large-bending"):
                continue
            if quick and n == 1600 and delta != 0.02:
                continue
            yield dict(model=model, n=n, t=t, k=frac * 2 * 0.8**2 / t, delta=delta, w=0.5,
                       frac=frac)


def run(case):
    kw = {k: case[k] for k in ("t", "k", "delta", "w")}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # they repeat sol.message, which is recorded
            warnings.simplefilter("ignore", getattr(casshell, "CasshellWarning", UserWarning))
            sol = casshell.solve("volvox", case["model"], n=case["n"], contact=False, params=kw)
    except CasshellError as exc:
        return {**case, "outcome": type(exc).__name__, "message": str(exc),
                "seconds": time.perf_counter() - t0}
    verified = None
    if sol.converged:  # an independent numpy KKT check of every converged answer
        t1 = time.perf_counter()
        chk = projected_gradient(sol)
        ok = bool(stationarity.passes(chk))
        floor = None
        if not ok:  # above THRESHOLD: is it the rounding floor of this (stiff) problem?
            floor = stationarity.rounding_floor(sol)
            ok = bool(stationarity.passes(chk, threshold=max(stationarity.THRESHOLD, 10 * floor)))
        verified = {"passes": ok, "relative": chk["relative"], "rounding_floor": floor,
                    "constraint": chk["constraint"], "seconds": time.perf_counter() - t1}
    return {**case, "outcome": "converged" if sol.converged else "not converged",
            "independent_check": verified,
            "status": str(sol.status), "iterations": sol.iterations,
            "solve_seconds": sol.solve_seconds, "energy": sol.energy, "d": sol.d,
            "energy_mesh": sol.energy_mesh, "d_mesh": sol.d_mesh,
            "error": _error(sol.error),
            "stationarity": sol.stationarity, "max_abs_eta": _max_abs(sol.eta),
            "self_intersects": sol.self_intersects, "interpenetrates": sol.interpenetrates,
            "message": sol.message, "seconds": time.perf_counter() - t0}


def _error(err) -> dict:
    """The error bars of a Solution (``sol.error``): of the reported E and d
    (``energy``, ``d``), of the plain values on the finest mesh (``energy_mesh``,
    ``d_mesh``), and the extrapolation used."""
    return {"method": err.method, "energy": err.energy, "d": err.d,
            "energy_mesh": err.energy_mesh, "d_mesh": err.d_mesh}


def _max_abs(a) -> float:
    return float(np.max(np.abs(a))) if len(a) else 0.0


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def _bar_d(err: dict) -> float:
    """The error bar of the reported d (that of the plain value if it has none)."""
    return err["d"] if _finite(err["d"]) else err["d_mesh"]


def _estimates_against_finer(rows):
    """For the same case on n and on the next finer mesh, both converged on the same
    equilibrium: is the difference of the extrapolated d within the error estimates?"""
    key = lambda r: (r["model"], r["t"], r["frac"], r["delta"])
    conv = [r for r in rows if r["outcome"] == "converged"
            and (r.get("error") or {}).get("method", "none") != "none"]
    out = []
    for r in conv:
        finer = [q for q in conv if key(q) == key(r) and q["n"] > r["n"]]
        if not finer:
            continue
        q = min(finer, key=lambda q: q["n"])
        est = _bar_d(r["error"]) + _bar_d(q["error"])
        diff = abs(r["d"] - q["d"])
        out.append({"case": key(r), "n": r["n"], "n_finer": q["n"], "difference": diff,
                    "estimates": est, "within": bool(diff <= 3 * est + 1e-10)})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="n = 400 everywhere, 1600 only for delta = 0.02, no 6400")
    ap.add_argument("--out", default=str(RESULTS / "extreme_cases.json"))
    args = ap.parse_args(argv)
    rows = _run_all(args.quick)
    report(rows, args.out)
    return 0


def _run_all(quick: bool) -> list:
    rows = []
    for case in cases(quick):
        r = run(case)
        rows.append(r)
        err = r.get("error", {}) or {}
        print(f"{r['model']:13s} n={r['n']:5d} t={r['t']:<5g} k={r['frac']:<6g}k_c delta={r['delta']:<6g} "
              f"{r['outcome']:14s} it={r.get('iterations', '-')!s:>4} "
              f"{1e3 * r.get('solve_seconds', r['seconds']):8.1f} ms  "
              f"errE={err.get('energy', float('nan')) or float('nan'):.1e} "
              f"errd={err.get('d', float('nan')) or float('nan'):.1e}  {r.get('message', '')[:70]}",
              flush=True)
    return rows


def report(rows: list, out) -> None:
    """Print the summary and write the JSON."""
    counts = {}
    for r in rows:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    silent = [r for r in rows if r["outcome"] == "not converged" and not r["message"]]
    wrong = [r for r in rows if r["outcome"] == "converged"
             and not r["independent_check"]["passes"]]
    honest = _estimates_against_finer(rows)
    print("counts:", counts, "| not converged without a message:", len(silent),
          "| converged but failing the independent check:", len(wrong))
    bad = [h for h in honest if not h["within"]]
    print(f"extrapolated d against the next finer mesh: {len(honest)} pairs, "
          f"{len(bad)} with |difference| > 3 x (estimate of both) + 1e-10")
    for h in bad:
        print("  ", h)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(json_clean({"counts": counts, "silent": len(silent),
                                          "converged_failing_check": len(wrong),
                                          "estimates_vs_finer": honest, "cases": rows}),
                              indent=1, default=str, allow_nan=False))
    print("wrote", out)


if __name__ == "__main__":
    sys.exit(main())
