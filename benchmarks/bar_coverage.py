"""How tight are the error bars?  The extrapolated values at n against those at 4n.

At seeded random points (Volvox, both models, k and w drawn away from the constriction
limit), ``casshell.solve`` on n = 400 (three nested levels, Romberg) is compared with the
same on n = 1600, whose own error bar is far smaller: the observed error of the n = 400
value is |X_400 - X_1600|, against its error bar |R3 - R2| (the two-level value's error,
an upper estimate).  Printed and saved per point: the ratio error / bar (at most 1 where
the bar covers), and a sharper estimate with its ratio: the error of R3 taken as
|R3 - R2|^2 / |X_n - R2| (the next term of the expansion in h^2 assumed to fall by the
same factor as the last two, |R3 - R2| / |X_n - R2|, the observed one).

Run:  python benchmarks/bar_coverage.py [--points 10] [--n 400]
Writes benchmarks/results/bar_coverage.json.
"""
import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import casshell  # noqa: E402
from accuracy import machine_info, write_results  # noqa: E402
from casshell.solvers.extrapolation import richardson  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def sharper(err, key: str) -> float:
    """|R3 - R2|^2 / |X_n - R2| for the quantity ``key`` ("energy" or "d") of an
    ErrorEstimate of three levels (NaN without three)."""
    lv = err.levels
    if len(lv) < 3:
        return float("nan")
    j = 1 if key == "energy" else 2
    x_n, x_2 = lv[0][j], lv[1][j]
    r2 = richardson(x_n, x_2)
    e2 = getattr(err, key)
    e1 = abs(x_n - r2)
    return e2 * e2 / e1 if e1 > 0 else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=10)
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(RESULTS / "bar_coverage.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    rows = []
    while len(rows) < args.points:
        model = ("classical", "large-bending")[len(rows) % 2]
        k, w = float(rng.uniform(0.5, 8.0)), float(rng.uniform(0.2, 0.9))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", casshell.CasshellWarning)
            try:
                a = casshell.solve("volvox", model, n=args.n,
                                   params={"k": k, "w": w}, contact=False)
                b = casshell.solve("volvox", model, n=4 * args.n,
                                   params={"k": k, "w": w}, contact=False)
            except casshell.InputError:  # (past the constriction limit: draw again)
                continue
        if not (a.converged and b.converged) or a.error.method != "romberg-3" \
                or abs(a.d - b.d) > 0.05:  # (another equilibrium on one of the meshes)
            continue
        row = {"model": model, "k": k, "w": w, "d": a.d, "energy": a.energy}
        for key in ("d", "energy"):
            err = abs(getattr(a, key) - getattr(b, key))
            bar, sharp = getattr(a.error, key), sharper(a.error, key)
            row[key] = {"value": getattr(a, key), "reference": getattr(b, key),
                        "reference_bar": getattr(b.error, key), "error": err, "bar": bar,
                        "ratio": err / bar if bar > 0 else float("inf"),
                        "sharper": sharp, "ratio_sharper": err / sharp if sharp > 0 else float("inf")}
        rows.append(row)
        print(f"{model:14s} k = {k:6.3f} w = {w:5.3f}: d error/bar {row['d']['ratio']:8.3g} "
              f"(sharper {row['d']['ratio_sharper']:8.3g}); E error/bar "
              f"{row['energy']['ratio']:8.3g} (sharper {row['energy']['ratio_sharper']:8.3g})",
              flush=True)
    summary = {}
    for key in ("d", "energy"):
        r = np.array([q[key]["ratio"] for q in rows])
        s = np.array([q[key]["ratio_sharper"] for q in rows])
        summary[key] = {"ratio_min": float(r.min()), "ratio_max": float(r.max()),
                        "covered": int(np.sum(r <= 1)), "sharper_ratio_min": float(s.min()),
                        "sharper_ratio_max": float(s.max()), "sharper_covered": int(np.sum(s <= 1))}
        print(f"{key}: error/bar from {r.min():.3g} to {r.max():.3g} ({np.sum(r <= 1)} of "
              f"{len(r)} covered); sharper estimate: {s.min():.3g} to {s.max():.3g} "
              f"({np.sum(s <= 1)} covered)")
    res = {"benchmark": "bar_coverage", "machine": machine_info(), "n": args.n,
           "reference_n": 4 * args.n, "seed": args.seed, "points": rows, "summary": summary}
    path = write_results(res, args.out, t0)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
