"""Non-axisymmetric stability along the Volvox branches, both models.

For w = 0.5, 0.7, 0.9 the contact-free branch from k = 0 is traced on one mesh, and
every point's modes m = 0 ... M are examined (``casshell.stability``).  Per branch:
whether mode 0's inertia equals the trace's axisymmetric one at every point, and the
first point where a mode m >= 1 has a negative eigenvalue, with m and the k and d where
its smallest eigenvalue crosses zero (linear interpolation between the points either
side), on two meshes.

Run:  python benchmarks/azimuthal.py [--n 200 400] [--modes 5] [--widths 0.5 0.7 0.9]
                                    [--models classical large-bending]
Writes benchmarks/results/azimuthal.json.
"""
import argparse
import json
import sys
import time
from pathlib import Path

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import numpy as np  # noqa: E402

import casshell  # noqa: E402
from accuracy import machine_info  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def branch_study(model: str, w: float, n: int, modes: int, k_stop: float) -> dict:
    t0 = time.perf_counter()
    br = casshell.trace("volvox", model, "k", 0.0, k_stop, n=n, params={"w": w}, levels=1,
                        contact=False, progress=False)
    res = casshell.stability_along(br, modes, progress=False)
    first = res.first
    if first is not None:
        p = br.points[first["index"]]
        first = {**first, "crossing_shape": bool(p.self_intersects or p.interpenetrates)}
    stable = [r for r in res.points if r["lowest"] is not None
              and all(v == 0 for v in r["negative"].values())]
    rigid = max((r["rigid"][m] / r["lowest"][m] for r in stable for m in r["rigid"]), default=None)
    return {"model": model, "w": w, "n": n, "points": len(res.points), "stopped": br.stopped,
            "rigid_relative_max_at_stable_points": rigid,
            "folds": [f.value for f in br.folds], "m0_matches": res.m0_matches,
            "m0_mismatches": res.m0_mismatches,
            "first_unstable_m_ge_1": first, "first_on_axisymmetrically_stable": res.first_on_stable,
            "unexamined": res.unexamined, "rows": res.points,
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[200, 400])
    ap.add_argument("--modes", type=int, default=5)
    ap.add_argument("--widths", type=float, nargs="+", default=[0.5, 0.7, 0.9])
    ap.add_argument("--models", nargs="+", default=["classical", "large-bending"])
    ap.add_argument("--k-stop", type=float, default=12.0)
    ap.add_argument("--out", default=str(RESULTS / "azimuthal.json"))
    args = ap.parse_args(argv)
    out = {"machine": machine_info(), "modes": args.modes, "studies": []}
    for model, w, n in [(md, w, n) for md in args.models for w in args.widths for n in args.n]:
        r = branch_study(model, w, n, args.modes, args.k_stop)
        out["studies"].append(r)
        f = r["first_unstable_m_ge_1"]
        print(f"{model} w={w:g} n={n}: {r['points']} points, folds {np.round(r['folds'], 4).tolist()}, "
              f"mode 0 = axisymmetric inertia: {r['m0_matches']} ({len(r['m0_mismatches'])} beside folds); "
              + (f"first m >= 1 unstable: m = {f['m']} at k = {f.get('value', f['value_point']):.4f}, "
                 f"d = {f.get('d', f['d_point']):.4f}" if f else "no mode m >= 1 unstable")
              + ("" if not r["first_on_axisymmetrically_stable"] else
                 f"; on an axisymmetrically stable point: m = {r['first_on_axisymmetrically_stable']['m']} "
                 f"at k = {r['first_on_axisymmetrically_stable'].get('value', r['first_on_axisymmetrically_stable']['value_point']):.4f}")
              + f", {r['unexamined']} not examined; rigid motions at most "
              f"{r['rigid_relative_max_at_stable_points'] or 0:.1e} of the smallest elastic "
              f"eigenvalue at stable points  ({r['seconds']:.0f} s)", flush=True)
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=1, default=lambda o: o.to_dict()))  # (records: their dicts)
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
