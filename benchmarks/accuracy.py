"""Accuracy against wall time: plain second-order minimiser vs its Richardson extrapolation.

Volvox at (kb=-2, w=0.2) and (kb=-8.5, w=0.5), classical and large-bending models, n from
50 to 3200 (--quick: to 800).  Errors against the Euler-Lagrange BVP solved in the same
run (tol 1e-10); see casshell/bench.py for the method.

Run:  python benchmarks/accuracy.py [--quick] [--reference bvp|minimiser] [--out DIR]
Writes DIR/accuracy.json and DIR/accuracy_<point>.png (DIR: benchmarks/results).
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from casshell.bench import accuracy, format_tables  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n up to 800 only")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"))
    ap.add_argument("--reference", choices=("bvp", "minimiser"), default="bvp")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ns", type=int, nargs="*", default=None)
    args = ap.parse_args(argv)
    res = accuracy(ns=args.ns, out_dir=args.out, quick=args.quick, repeats=args.repeats,
                   reference=args.reference)
    print(format_tables(res))
    print(f"\ntotal {res['seconds']:.1f}s; wrote {res['json']} and "
          + ", ".join(res.get("plots", {}).values()))


if __name__ == "__main__":
    main()
