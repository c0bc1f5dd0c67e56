"""Accuracy against wall time: the plain second-order minimiser and its extrapolations.

Volvox at (kb=-2, w=0.2) and (kb=-8.5, w=0.5), classical and large-bending models, n from
100 to 3200 (--quick: to 800).  Errors against the Euler-Lagrange BVP solved in the same
run (tol 1e-10); see casshell/bench.py for the routes and the method.  The same as
``casshell bench accuracy``.

Run:  python benchmarks/accuracy.py [--quick] [--reference bvp|minimiser] [--out DIR]
Writes DIR/accuracy.json and DIR/accuracy_<point>.png (DIR: benchmarks/results).
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from casshell.cli import main  # noqa: E402

if __name__ == "__main__":
    argv = sys.argv[1:]
    if "--out" not in argv:
        argv += ["--out", str(Path(__file__).resolve().parent / "results")]
    sys.exit(main(["bench", "accuracy", *argv]))
