"""Non-axisymmetric stability along the Volvox branches (classical model).

For w = 0.5, 0.7, 0.9 the contact-free branch from k = 0 is traced on one mesh, and
every point's modes m = 0 ... M are examined (``casshell.stability``).  Per branch:
whether mode 0's inertia equals the trace's axisymmetric one at every point, and the
first point where a mode m >= 1 has a negative eigenvalue, with m and the k and d where
its smallest eigenvalue crosses zero (linear interpolation between the points either
side), on two meshes.

Run:  python benchmarks/azimuthal.py [--n 200 400] [--modes 5] [--widths 0.5 0.7 0.9]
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


def branch_study(w: float, n: int, modes: int, k_stop: float) -> dict:
    t0 = time.perf_counter()
    br = casshell.trace("volvox", "classical", "k", 0.0, k_stop, n=n, w=w, levels=1,
                        contact=False, progress=False)
    rows = []
    for i, p in enumerate(br.points):
        st = casshell.stability(br, range(0, modes + 1), index=i, eigenvalues=4)
        rows.append({"k": p.value_mesh, "d": p.d_mesh, "axisymmetric": p.n_negative,
                     "m0": st.modes[0].n_negative,
                     "lowest": {sp.m: float(sp.eigenvalues[2 if sp.m <= 1 else 0])
                                for sp in st.modes},
                     "negative": {sp.m: sp.n_negative for sp in st.modes},
                     "crossing": bool(p.self_intersects or p.interpenetrates)})
    first = None
    for i, r in enumerate(rows):
        bad = [m for m, c in r["negative"].items() if m >= 1 and c > 0]
        if bad:
            m = min(bad, key=lambda q: r["lowest"][q])
            out = {"index": i, "m": m, "k_point": r["k"], "d_point": r["d"]}
            if i > 0:  # where its eigenvalue crosses zero, between the points either side
                a, b = rows[i - 1]["lowest"][m], r["lowest"][m]
                u = a / (a - b) if a != b else 0.0
                out["k"] = rows[i - 1]["k"] + u * (r["k"] - rows[i - 1]["k"])
                out["d"] = rows[i - 1]["d"] + u * (r["d"] - rows[i - 1]["d"])
                out["crossing_shape"] = r["crossing"]
            first = out
            break
    return {"w": w, "n": n, "points": len(rows), "folds": [f.value for f in br.folds],
            "m0_matches": all(r["m0"] == r["axisymmetric"] for r in rows),
            "m0_mismatches": [(r["k"], r["axisymmetric"], r["m0"]) for r in rows
                              if r["m0"] != r["axisymmetric"]],
            "first_unstable_m_ge_1": first, "rows": rows,
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[200, 400])
    ap.add_argument("--modes", type=int, default=5)
    ap.add_argument("--widths", type=float, nargs="+", default=[0.5, 0.7, 0.9])
    ap.add_argument("--k-stop", type=float, default=12.0)
    ap.add_argument("--out", default=str(RESULTS / "azimuthal.json"))
    args = ap.parse_args(argv)
    out = {"machine": machine_info(), "modes": args.modes, "studies": []}
    for w in args.widths:
        for n in args.n:
            r = branch_study(w, n, args.modes, args.k_stop)
            out["studies"].append(r)
            f = r["first_unstable_m_ge_1"]
            print(f"w={w:g} n={n}: {r['points']} points, folds {np.round(r['folds'], 4).tolist()}, "
                  f"mode 0 = axisymmetric inertia: {r['m0_matches']} {r['m0_mismatches'][:3]}; "
                  + (f"first m >= 1 unstable: m = {f['m']} at k = {f.get('k', f['k_point']):.4f}, "
                     f"d = {f.get('d', f['d_point']):.4f}" if f else "no mode m >= 1 unstable")
                  + f"  ({r['seconds']:.0f} s)", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
