"""What the movie and the rich display cost, against the trace they show.

In one process, interleaved over the repetitions: the trace (Volvox, w = 0.8, k from 0
to 8, one mesh of n intervals, contact-free), the movie of it (``casshell.animate``,
GIF, the default 1000 x 460 pixels, ``--frames`` frames; seconds per frame), and the
notebook figures (``_repr_png_``) and tables (``_repr_html_``) of the branch and of one
of its points as a Solution.  Then ``import casshell`` in fresh processes, this
checkout against another one (``--old``), interleaved: the display registry is
imported with the package and must not slow it.

Run:  python benchmarks/animate_cost.py [--n 64] [--frames 24] [--repeats 3] [--old /work/main]
Writes benchmarks/results/animate_cost.json (--out to change).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import casshell  # noqa: E402
from casshell.continuation.equilibrium import as_solution  # noqa: E402


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _import_time(checkout: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import casshell"], env=env, check=True)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--imports", type=int, default=30, help="fresh processes per checkout")
    ap.add_argument("--old", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "animate_cost.json")
    args = ap.parse_args()
    rows = {k: [] for k in ("trace", "animate", "branch_png", "solution_png", "branch_html",
                            "solution_html")}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            box = {}

            def trace():
                box["br"] = casshell.trace("volvox", "large-bending", "k", 0.0, 8.0, n=args.n,
                                           params={"w": 0.8}, levels=1, contact=False,
                                           progress=False)

            rows["trace"].append(_time(trace))
            br = box["br"]
            sol = as_solution(br, len(br.points) // 2)
            rows["animate"].append(_time(lambda: casshell.animate(
                br, Path(tmp) / "m.gif", frames=args.frames, progress=False)))
            rows["branch_png"].append(_time(br._repr_png_))
            rows["solution_png"].append(_time(sol._repr_png_))
            rows["branch_html"].append(_time(br._repr_html_))
            rows["solution_html"].append(_time(sol._repr_html_))
    med = {k: statistics.median(v) for k, v in rows.items()}
    out = {"n": args.n, "frames": args.frames, "repeats": args.repeats,
           "median_seconds": med, "seconds_per_frame": med["animate"] / args.frames,
           "animate_over_trace": med["animate"] / med["trace"], "all_seconds": rows}
    print(f"trace {med['trace']:.2f} s; animate {med['animate']:.2f} s "
          f"({out['seconds_per_frame']:.3f} s per frame, {out['animate_over_trace']:.1f}x the "
          f"trace); png: branch {med['branch_png']:.3f} s, solution {med['solution_png']:.3f} s; "
          f"html: {med['branch_html'] * 1e3:.2f} ms, {med['solution_html'] * 1e3:.2f} ms")
    if args.old is not None:
        new, old = [], []
        for _ in range(args.imports):
            new.append(_import_time(ROOT))
            old.append(_import_time(args.old))
        out["import_casshell"] = {"new": statistics.median(new), "old": statistics.median(old),
                                  "ratio": statistics.median(new) / statistics.median(old)}
        print(f"import casshell: new {out['import_casshell']['new'] * 1e3:.1f} ms, old "
              f"{out['import_casshell']['old'] * 1e3:.1f} ms "
              f"(ratio {out['import_casshell']['ratio']:.3f})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
