"""Do the fit's 95 % intervals cover the true parameters?  And what does a fit cost?

Synthetic targets: shapes solved at known parameters (both models; (k, w) and
(k, w, fp) free at three points), their Hermite midline on a fine mesh (n = 1600)
sampled at 30 to 200 points unevenly (a random density along the sheet), offset
along the axis, with Gaussian noise of 1e-3 and 1e-2 in r and z; ``--draws`` noise
draws each (seeded).  Each is fitted at n = 400 (``--n``) from a start 5-10 % off,
with the noise estimated from the residual (no sigma given), from the one equilibrium
a solve reaches (``branches="none"``, no lowest-energy check: the fit alone).  The
coverage of each parameter (the fraction of draws whose 95 % interval holds the true
value) is reported with its binomial standard error; a noise-free target at each
point is fitted too (its parameters' error against the truth, and against the
discretisation error bar).  The cost: the fits' median seconds, solves and
iterations, against one extrapolated ``casshell.solve`` at the true parameters
(median of 5, the same process, interleaved).

Saves benchmarks/results/fit_coverage.json.  Run from the repository root:

    python benchmarks/fit_coverage.py [--draws 50] [--n 400] [--quick]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import casshell  # noqa: E402
from casshell.fitting.shape import ShapeModel  # noqa: E402
from casshell.problem.models import get_model  # noqa: E402
from casshell.problem.scenes import get_scene  # noqa: E402

CASES = [  # (model, free, true values)
    ("classical", ("k", "w"), (5.0, 0.6)),
    ("large-bending", ("k", "w"), (5.0, 0.6)),
    ("classical", ("k", "w"), (3.0, 0.4)),
    ("large-bending", ("k", "w"), (6.5, 0.5)),
    ("classical", ("k", "w", "fp"), (4.0, 0.5, 0.85)),
    ("large-bending", ("k", "w", "fp"), (4.0, 0.5, 0.85)),
]
NOISES = (1e-3, 1e-2)


def midline(model, free, true, n=1600):
    """The midline at the true parameters, Richardson-extrapolated from n and n/2 (nested
    meshes: the nodal positions, angles and segment lengths, error O(h^4)), as a Hermite
    curve on the n/2 nodes: a target closer to the continuum than the fits' meshes."""
    from casshell.fitting.curve import Midline
    sc = get_scene("volvox")
    fine = ShapeModel.for_values(sc, get_model(model), free, {}, np.array(true), n)
    a = fine.solve(np.array(true))
    coarse = fine.coarse()
    b = fine.moved(a, coarse)
    rf, zf, pf, ff = fine.midline_parts(a)
    rc, zc, pc, fc = coarse.midline_parts(b)
    Lf = np.diff(fine.nodes) * ff
    Lf = Lf[0::2] + Lf[1::2]
    Lc = np.diff(coarse.nodes) * fc
    ex = lambda f, c: (4 * f - c) / 3  # noqa: E731
    return Midline(ex(rf[::2], rc), ex(zf[::2], zc), ex(pf[::2], pc), ex(Lf, Lc))


def sample(mid, rng, m, noise, offset):
    """m points of the midline at an uneven density, offset, with noise."""
    dens = rng.gamma(0.7, size=mid.segments) + 0.05  # uneven: some parts dense, some sparse
    j = rng.choice(mid.segments, size=m, p=dens / dens.sum())
    P = mid.at(j, rng.random(m))
    P[:, 1] += offset
    return P + noise * rng.standard_normal(P.shape)


def one_fit(model, free, P, start, n):
    t = time.perf_counter()
    r = casshell.fit("volvox", model, P, free, start=dict(zip(free, start)), n=n,
                     branches="none", lowest=False)
    return r.best, time.perf_counter() - t


def pooled(out: dict) -> dict:
    """The coverage over every parameter, case and noise level: (fraction, intervals,
    binomial standard error)."""
    hits = total = 0
    for c in out["cases"]:
        for v in c["noises"].values():
            for cov in v["coverage"].values():
                hits += round(cov * v["fits"])
                total += v["fits"]
    p = hits / total if total else math.nan
    return {"coverage": p, "intervals": total,
            "std": math.sqrt(p * (1 - p) / total) if total else math.nan}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=50)
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--quick", action="store_true", help="two cases, 10 draws")
    ap.add_argument("--cases", help="comma-separated indices of CASES (default all)")
    ap.add_argument("--out", default=str(HERE / "results" / "fit_coverage.json"))
    args = ap.parse_args(argv)
    cases = CASES[:2] if args.quick else CASES
    if args.cases:
        cases = [CASES[int(i)] for i in args.cases.split(",")]
    draws = 10 if args.quick else args.draws
    out = {"benchmark": "fit_coverage", "n": args.n, "draws": draws, "cases": [],
           "machine": {"cpus": os.cpu_count(), "loadavg": os.getloadavg()}}
    t_all = time.perf_counter()
    for ci, (model, free, true) in enumerate(cases):
        mid = midline(model, free, true)
        rng = np.random.default_rng(1000 + ci)
        start = [v * (1 + 0.05 * (1 + (i % 2))) for i, v in enumerate(true)]
        # noise-free: the parameters back to the error bar, at n and at 2n
        P0 = sample(mid, rng, 120, 0.0, 0.3)
        b0, sec0 = one_fit(model, free, P0, start, args.n)
        b1, _ = one_fit(model, free, P0, start, 2 * args.n)
        exact = {k: {"value": b0.values[k], "error_vs_true": abs(b0.values[k] - v),
                     "mesh_error_bar": b0.error[k], "value_mesh": b0.values_mesh[k],
                     "error_vs_true_2n": abs(b1.values[k] - v), "mesh_error_bar_2n": b1.error[k]}
                 for k, v in zip(free, true)}
        case = {"model": model, "free": list(free), "true": list(true), "noise_free": exact,
                "noise_free_seconds": sec0, "noise_free_solves": b0.solves, "noises": {}}
        # one extrapolated solve at the truth, interleaved with the fits below
        solve_times = []
        for noise in NOISES:
            hits = {k: 0 for k in free}
            secs, solves, its, failed, undetermined = [], [], [], 0, 0
            for dnum in range(draws):
                m = int(rng.integers(30, 201))
                P = sample(mid, rng, m, noise, float(rng.uniform(-0.5, 0.5)))
                try:
                    b, sec = one_fit(model, free, P, start, args.n)
                except casshell.CasshellError:
                    failed += 1
                    continue
                if dnum % 10 == 0:
                    t = time.perf_counter()
                    casshell.solve("volvox", model, n=args.n, params=dict(zip(free, true)),
                                   contact=False)
                    solve_times.append(time.perf_counter() - t)
                secs.append(sec)
                solves.append(b.solves)
                its.append(b.iterations)
                undetermined += bool(b.undetermined)
                for k, v in zip(free, true):
                    iv = b.intervals[k]
                    hits[k] += iv is not None and iv[0] <= v <= iv[1]
            done = draws - failed
            cov = {k: hits[k] / done if done else math.nan for k in free}
            case["noises"][str(noise)] = {
                "coverage": cov,
                "coverage_std": {k: math.sqrt(c * (1 - c) / done) if done else math.nan
                                 for k, c in cov.items()},
                "fits": done, "failed": failed, "undetermined": undetermined,
                "median_seconds": statistics.median(secs) if secs else math.nan,
                "median_solves": statistics.median(solves) if solves else math.nan,
                "median_iterations": statistics.median(its) if its else math.nan}
            print(f"{model} {free} {true} noise {noise:g}: coverage "
                  + ", ".join(f"{k} {c:.2f}" for k, c in cov.items())
                  + f" ({done} fits, {failed} failed); median {case['noises'][str(noise)]['median_seconds']:.3f} s",
                  flush=True)
        solve = statistics.median(solve_times) if solve_times else math.nan
        case["solve_seconds"] = solve
        for v in case["noises"].values():
            v["fit_in_solves"] = v["median_seconds"] / solve
        print("  noise-free: " + ", ".join(
            f"{k}: |error| {e['error_vs_true']:.2e} (bar {e['mesh_error_bar']:.1e}; at 2n "
            f"{e['error_vs_true_2n']:.1e}, bar {e['mesh_error_bar_2n']:.1e})"
            for k, e in exact.items()) + f"; one solve {solve:.4f} s", flush=True)
        out["cases"].append(case)
    out["seconds"] = time.perf_counter() - t_all
    out["pooled"] = pooled(out)
    print(f"pooled coverage {out['pooled']['coverage']:.3f} +- {out['pooled']['std']:.3f} "
          f"({out['pooled']['intervals']} intervals)")
    (HERE / "results").mkdir(exist_ok=True)
    path = Path(args.out)
    path.write_text(json.dumps(out, indent=1))
    print("wrote", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
