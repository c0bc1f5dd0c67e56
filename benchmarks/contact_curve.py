"""Do the points of a trace with contact lie on the branch?  Each point's distance to a
dense trace of the old code, in error bars.

contact_cost.py compares d at the same k on the same piece between folds, each code's
points interpolated by a cubic spline in k: beside a fold (where d(k) is vertical) and
at the start of contact (a corner of the branch) that measures the spline, not the
points, and points placed elsewhere by the step control change it.  Here the reference
is the old code's trace with contact with steps of 0.004 (a fifth of the default's
largest), a cubic spline in the arclength of (k / 8, d) through its points, and each
point (k, d) of the default trace (contact on n and n/2: its error bars) of this code and
of the old code is measured by its distance to that curve in units of its error bars,

    min over the curve of  sqrt(((k - k_c) / bar_k)^2 + ((d - d_c) / bar_d)^2),

bar_k the smallest error bar of the folds' k, bar_d the point's error bar of d; points
without an error bar (where the n/2 trace does not reach them, beside the corner of the
first contact) are measured with the median bar of the trace and reported apart, with
their distances in k and d.  Classical Volvox, k = 0 .. 8, w = 0.8 and
0.9.  Saves benchmarks/results/contact_curve.json.  Run from the repository root:

    python benchmarks/contact_curve.py [--old /work/main] [--widths 0.8,0.9]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT = os.path.join(HERE, "results", "contact_curve.json")
DENSE = 0.004  # the reference's largest (and first) step


def worker(w: float, dense: bool) -> dict:
    """The points and folds of one trace (the default one, or with contact and dense
    steps), in the process of the code measured."""
    import casshell

    warnings.simplefilter("ignore")
    kw = {"contact": True, "levels": 1, "max_step": DENSE, "step": DENSE} if dense else {}
    br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, params={"w": w}, progress=False,
                        **kw)
    return {"points": [[p.value, p.d, p.error.d] for p in br.points],
            "folds": [[f.value, f.d, f.error.value, f.error.d] for f in br.folds],
            "casshell": os.path.dirname(casshell.__file__)}


def _run(tree: str, w: float, dense: bool) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", str(w)] + (["--dense"] if dense else [])
    out = subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=tree), capture_output=True,
                         text=True, check=True, cwd="/")
    return json.loads(out.stdout)


def distances(trace: dict, ref: dict, samples: int = 400000) -> list:
    """(distance in error bars, k, d, dk, dd) of each point of ``trace`` to the curve of
    ``ref``'s points (module docstring), largest first."""
    from scipy.interpolate import CubicSpline

    pts = np.array([p[:2] for p in ref["points"]])
    step = np.hypot(np.diff(pts[:, 0]) / 8, np.diff(pts[:, 1]))
    pts = pts[np.concatenate([[True], step > 1e-12])]
    s = np.concatenate([[0], np.cumsum(np.hypot(np.diff(pts[:, 0]) / 8, np.diff(pts[:, 1])))])
    u = np.linspace(0, s[-1], samples)
    K, D = CubicSpline(s, pts[:, 0])(u), CubicSpline(s, pts[:, 1])(u)
    bar_k = min(f[2] for f in trace["folds"])
    bars = [p[2] for p in trace["points"] if p[2] and np.isfinite(p[2]) and p[2] > 0]
    out, apart = [], []
    for k, d, e in trace["points"]:
        own = bool(e and np.isfinite(e) and e > 0)
        dist = np.hypot((K - k) / bar_k, (D - d) / (e if own else float(np.median(bars))))
        i = int(np.argmin(dist))
        (out if own else apart).append((float(dist[i]), k, d, float(K[i] - k), float(D[i] - d)))
    return sorted(out, reverse=True), sorted(apart, reverse=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--worker", type=float)
    ap.add_argument("--dense", action="store_true")
    ap.add_argument("--old", default="/work/main")
    ap.add_argument("--widths", default="0.8,0.9")
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args()
    if a.worker is not None:
        print(json.dumps(worker(a.worker, a.dense)))
        return
    result = {"what": __doc__.split("\n\n")[0], "old_tree": a.old, "reference_step": DENSE,
              "widths": {}}
    for w in [float(x) for x in a.widths.split(",")]:
        ref = _run(a.old, w, True)
        row = {"reference_points": len(ref["points"])}
        for code, tree in (("new", ROOT), ("old", a.old)):
            tr = _run(tree, w, False)
            dist, apart = distances(tr, ref)
            keys = ("bars", "k", "d", "dk", "dd")
            row[code] = {"points": len(tr["points"]), "folds": tr["folds"],
                         "largest": [dict(zip(keys, x)) for x in dist[:5]],
                         "without_bar": len(apart),
                         "largest_without_bar": [dict(zip(keys, x)) for x in apart[:5]]}
            far = max(apart, key=lambda x: max(abs(x[3]), abs(x[4])), default=None)
            print(f"w = {w:g} {code}: {len(tr['points'])} points, largest distance to the dense "
                  f"old curve {dist[0][0]:.3f} error bars (k = {dist[0][1]:.5f}, dk "
                  f"{dist[0][3]:.1e}, dd {dist[0][4]:.1e}); {len(apart)} points without a bar: "
                  + (f"largest |dk| {max(abs(x[3]) for x in apart):.1e}, |dd| "
                     f"{max(abs(x[4]) for x in apart):.1e}" if far else "none"), flush=True)
        result["widths"][f"{w:g}"] = row
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(result, fh, indent=1)


if __name__ == "__main__":
    main()
