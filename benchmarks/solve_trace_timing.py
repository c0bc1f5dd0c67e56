"""Wall time of whole solve() and trace() calls at default settings, in one process.

Volvox at (k=2, w=0.2) and (k=8.5, w=0.5), both models: median of ``--repeats`` cold
solves (undeformed start) at n = 400 after one untimed call that builds and compiles
what it needs; the branch w = 0.5, k = 0..8 traced at n = 400 (median of three), its
points and time per point.  The same script measures any checkout: run it with
``PYTHONPATH=<checkout>`` to compare two trees in one session.

Run:  python benchmarks/solve_trace_timing.py [--repeats 7] [--out FILE]
"""
import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import casshell

try:  # the API of this checkout
    from casshell import trace
except ImportError:  # older trees
    from casshell.continuation import trace

POINTS = {"k2_w0.2": {"k": 2.0, "w": 0.2}, "k8.5_w0.5": {"k": 8.5, "w": 0.5}}
MODELS = ("classical", "large-bending")


def median_time(fn, repeats):
    fn()  # build and compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=None, help="write the figures as JSON to this file")
    args = ap.parse_args(argv)
    res = {"casshell": casshell.__file__, "version": casshell.__version__,
           "python": sys.version.split()[0], "machine": platform.machine(), "solve_ms": {},
           "trace": {}}
    for name, p in POINTS.items():
        for model in MODELS:
            t = median_time(lambda: casshell.solve("volvox", model, n=400, contact=False, params=p), args.repeats)
            res["solve_ms"][f"{name}/{model}"] = 1e3 * t
            print(f"solve {name:<10} {model:<14} {1e3 * t:7.2f} ms")
    for model in MODELS:
        holder = {}

        def run():
            holder["br"] = trace("volvox", model, "k", 0.0, 8.0, n=400,
                                 params={"w": 0.5}, progress=False, contact=False)

        t = median_time(run, 3)
        npts = len(holder["br"].points)
        res["trace"][model] = {"seconds": t, "points": npts, "ms_per_point": 1e3 * t / npts}
        print(f"trace w=0.5 k=0..8 {model:<14} {t:6.3f} s, {npts} points, "
              f"{1e3 * t / npts:.1f} ms per point")
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
