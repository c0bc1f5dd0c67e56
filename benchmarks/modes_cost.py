"""The cost of non-axisymmetric stability against the core operation it examines.

One state (Volvox, classical, k = 5, w = 0.8, n = 400 by default): ``casshell.stability``
with modes m = 0 ... 5 (8 eigenvalues each) against one extrapolated ``casshell.solve`` at
the same point, measured in one process, interleaved, several repetitions (the machine
is shared: ratios within one run, medians, of wall time and of the process's CPU time,
which contention inflates less).  With ``--old REV`` the stability of the
git revision REV's ``casshell/azimuthal/modes.py`` (the dense route) is timed too,
interleaved with the others, and the largest relative change of any eigenvalue and of
``n_negative`` between the two is reported.

With ``--branch-every E`` (and ``--old``) also ``stability_along`` on the classical w = 0.9
branch (n = 200) at every E-th point by both, and the largest change of any result.

Run:  python benchmarks/modes_cost.py [--n 400] [--repeat 5] [--old main] [--old-repeat 2]
                                      [--branch-every 5]
Writes benchmarks/results/modes_cost.json.
"""
import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import numpy as np  # noqa: E402

import casshell  # noqa: E402
from accuracy import machine_info  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = Path(__file__).resolve().parents[1]


def old_stability(rev: str):
    """``stability`` of revision ``rev``'s single-module implementation (imported as a
    module of the package, so that its relative imports resolve)."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:casshell/azimuthal/modes.py"],
                         capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / "old_modes.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("casshell.azimuthal._old_modes", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod.stability


def old_module(rev: str):
    """Revision ``rev``'s single-module implementation (see :func:`old_stability`)."""
    old_stability(rev)
    return sys.modules["casshell.azimuthal._old_modes"]


def branch_change(rev: str, w: float, n: int, every: int, modes) -> dict:
    """``stability_along`` on the classical Volvox branch from k = 0 (width w, n
    intervals), every ``every``-th point, by revision ``rev`` and by this code: the
    largest change of any mode's smallest eigenvalue (absolute and relative) and of
    n_negative, and the first instability of each."""
    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=n, params={"w": w}, levels=1,
                        contact=False, progress=False)
    t_old, old = timed(lambda: old_module(rev).stability_along(br, modes, every=every,
                                                               progress=False))[::2]
    t_new, new = timed(lambda: casshell.stability_along(br, modes, every=every,
                                                        progress=False))[::2]
    rel = ab = 0.0
    neg = 0
    for a, b in zip(old.points, new.points):
        if a["lowest"] is None or b["lowest"] is None:
            continue
        for m in a["lowest"]:
            d = abs(a["lowest"][m] - b["lowest"][m])
            ab, rel = max(ab, d), max(rel, d / abs(a["lowest"][m]))
            neg += a["negative"][m] != b["negative"][m]
    return {"w": w, "n": n, "every": every, "points": len(new.points),
            "largest_absolute_change": ab, "largest_relative_change": rel,
            "n_negative_differences": neg, "first_old": old.first, "first_new": new.first,
            "seconds_old": t_old, "seconds_new": t_new}


def timed(f):
    """(wall seconds, CPU seconds of this process, result)."""
    t, c = time.perf_counter(), time.process_time()
    out = f()
    return time.perf_counter() - t, time.process_time() - c, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--k", type=float, default=5.0)
    ap.add_argument("--w", type=float, default=0.8)
    ap.add_argument("--model", default="classical")
    ap.add_argument("--modes", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--old", default=None, help="git revision of the previous implementation")
    ap.add_argument("--old-repeat", type=int, default=2)
    ap.add_argument("--branch-every", type=int, default=0,
                    help="with --old: also compare stability_along on the classical w = 0.9 "
                         "branch (n = 200) at every this-many points")
    ap.add_argument("--out", default=str(RESULTS / "modes_cost.json"))
    args = ap.parse_args(argv)
    point = dict(k=args.k, w=args.w)
    modes = range(0, args.modes + 1)  # (a form the older revisions take too)

    def solve():
        return casshell.solve("volvox", args.model, n=args.n, params=point)

    sol = solve()
    st = casshell.stability(sol, modes=modes)  # (warm: the compiled node functions loaded)
    old = old_stability(args.old) if args.old else None
    if old is not None:
        st_old = old(sol, modes)
    rows = []
    for rep in range(args.repeat):
        row = {}
        for name, f in (("solve", solve),
                        ("stability", lambda: casshell.stability(sol, modes=modes))):
            row[name], row[name + "_cpu"], _ = timed(f)
        if old is not None and rep < args.old_repeat:
            row["stability_old"], row["stability_old_cpu"], _ = timed(lambda: old(sol, modes))
        rows.append(row)
        print(" ".join(f"{k} {v:.4f}s" for k, v in row.items() if not k.endswith("_cpu")),
              flush=True)
    med = {k: statistics.median(r[k] for r in rows)
           for k in ("solve", "stability", "solve_cpu", "stability_cpu")}
    out = {"machine": machine_info(), "scene": "volvox", "model": args.model, "params": point,
           "n": args.n, "modes": list(modes), "eigenvalues": 8, "repetitions": rows,
           "median_seconds": med, "ratio_stability_to_solve": med["stability"] / med["solve"],
           "ratio_cpu_stability_to_solve": med["stability_cpu"] / med["solve_cpu"],
           "ratio_of_minima": min(r["stability"] for r in rows) / min(r["solve"] for r in rows),
           "ratios_per_repetition": [r["stability"] / r["solve"] for r in rows]}
    print(f"median: solve {med['solve']:.4f} s, stability m = 0..{args.modes} "
          f"{med['stability']:.4f} s, ratio {out['ratio_stability_to_solve']:.1f} (wall); "
          f"CPU {med['solve_cpu']:.4f} s and {med['stability_cpu']:.4f} s, ratio "
          f"{out['ratio_cpu_stability_to_solve']:.1f}; ratio of the minima "
          f"{out['ratio_of_minima']:.1f}")
    if old is not None:
        olds = [r for r in rows if "stability_old" in r]
        med["stability_old"] = statistics.median(r["stability_old"] for r in olds)
        med["stability_old_cpu"] = statistics.median(r["stability_old_cpu"] for r in olds)
        out["old_revision"] = args.old
        out["ratio_old_stability_to_solve"] = med["stability_old"] / med["solve"]
        out["ratio_cpu_old_stability_to_solve"] = med["stability_old_cpu"] / med["solve_cpu"]
        out["speedup"] = med["stability_old"] / med["stability"]
        out["speedup_cpu"] = med["stability_old_cpu"] / med["stability_cpu"]
        change = max(float(np.max(np.abs(a.eigenvalues - b.eigenvalues) / np.abs(a.eigenvalues)))
                     for a, b in zip(st_old.modes, st.modes))
        out["largest_relative_eigenvalue_change"] = change
        out["n_negative_equal"] = all(a.n_negative == b.n_negative
                                      for a, b in zip(st_old.modes, st.modes))
        print(f"old: stability {med['stability_old']:.3f} s "
              f"(CPU {med['stability_old_cpu']:.3f} s), "
              f"ratio {out['ratio_old_stability_to_solve']:.0f} (CPU "
              f"{out['ratio_cpu_old_stability_to_solve']:.0f}); speed-up {out['speedup']:.0f} "
              f"(CPU {out['speedup_cpu']:.0f}); "
              f"largest eigenvalue change {change:.1e}, n_negative equal {out['n_negative_equal']}")
    if old is not None and args.branch_every:
        out["branch"] = branch_change(args.old, 0.9, 200, args.branch_every, modes)
        b = out["branch"]
        print(f"branch w = 0.9, n = 200, {b['points']} points: largest change of a smallest "
              f"eigenvalue {b['largest_absolute_change']:.1e} ({b['largest_relative_change']:.1e} "
              f"relative), n_negative differences {b['n_negative_differences']}; "
              f"{b['seconds_old']:.0f} s -> {b['seconds_new']:.1f} s")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1, default=lambda o: o.to_dict()))
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
