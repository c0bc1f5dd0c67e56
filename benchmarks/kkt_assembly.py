"""The KKT assembly without scipy: casshell.discrete.kkt.Gather against the scipy CSR
products it replaced, on the same system, interleaved in one process.

``KKTSystem.evaluate`` maps the per-cell kernel outputs to F, J's nonzeros and dF/dmu
by fixed 0/1 linear maps.  They were scipy CSR matrices; they are :class:`Gather`
objects now (so that a solve does not load scipy, 0.3 s of the command line's start).
This script builds the CSR matrices of the same maps, checks that both give the same
values to the bit, and times ``evaluate`` (with and without dF/dmu) with each.

Run:  python benchmarks/kkt_assembly.py [--n 400] [--repeats 9]
Writes benchmarks/results/kkt_assembly.json (--out to change).
"""
import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import scipy.sparse as sps  # noqa: E402

import casshell  # noqa: E402
from casshell.discrete.boxscheme import get_discretisation  # noqa: E402
from casshell.discrete.kkt import get_kkt  # noqa: E402
from casshell.discrete.mesh import make_mesh  # noqa: E402
from casshell.problem.models import get_model  # noqa: E402
from casshell.problem.scenes import get_scene  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def _csr(g, ncols):
    return sps.csr_matrix((np.ones(len(g.rows)), (g.rows, g.cols)), shape=(g.size, ncols))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--out", type=Path, default=RESULTS / "kkt_assembly.json")
    args = ap.parse_args()
    sc, md = get_scene("volvox"), get_model("large-bending")
    sol = casshell.solve("volvox", n=args.n, error_estimate=False, contact=False)
    disc = get_discretisation(sc, md, args.n)
    nodes = make_mesh(sc, sol.params, args.n)
    pv = sc.vector(sol.params)
    K = get_kkt(disc, "k", nodes)
    z = np.random.default_rng(1).standard_normal(K.z.N) * 0.1
    lbx, _ = disc.bounds(nodes)
    xfix = lbx[K.fix_idx]
    geo, dgeo = K.data(nodes, pv)
    u, lam = K._local(z, xfix)
    width = {"full": K.cells(u, lam[None], geo, dgeo, 1.3).size,
             "fixed": K.cells_fixed(u, lam[None], geo, 1.3).size,
             "residual": K.cells_residual(u, lam[None], geo, 1.3).size}
    new = (K._to_J, dict(K._to_F), K._to_Fmu)
    old = (_csr(K._to_J, K._head), {k: _csr(v, width[k]) for k, v in K._to_F.items()},
           _csr(K._to_Fmu, width["full"]))

    def use(maps):
        K._to_J, K._to_F, K._to_Fmu = maps

    same = True
    for d in (dgeo, None):
        use(old)
        a = K.evaluate(z, geo, d, 1.3, xfix)
        use(new)
        b = K.evaluate(z, geo, d, 1.3, xfix)
        same &= np.array_equal(a.F, b.F) and np.array_equal(a.data, b.data)
        same &= (a.Fmu is None and b.Fmu is None) or np.array_equal(a.Fmu, b.Fmu)
    times = {"csr": [], "gather": []}
    for _ in range(args.repeats):
        for name, maps in (("csr", old), ("gather", new)):
            use(maps)
            t0 = time.perf_counter()
            for _ in range(args.calls):
                K.evaluate(z, geo, dgeo, 1.3, xfix)
                K.evaluate(z, geo, None, 1.3, xfix)
            times[name].append((time.perf_counter() - t0) / args.calls * 1e6)
    med = {k: statistics.median(v) for k, v in times.items()}
    out = {"n": args.n, "identical_to_the_bit": bool(same),
           "median_us_per_full_plus_fixed_evaluation": med,
           "ratio_gather_to_csr": med["gather"] / med["csr"], "times_us": times}
    print(f"n = {args.n}: identical {same}; evaluate (full + fixed) csr {med['csr']:.1f} us, "
          f"gather {med['gather']:.1f} us (ratio {out['ratio_gather_to_csr']:.3f})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
