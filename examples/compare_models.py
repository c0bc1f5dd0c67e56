"""Compare the classical and the large-bending model on one shape.

Solves the Volvox scene with both energies at the same parameters, prints E and its
split, d and the error estimates side by side, and draws the two shapes with their
thickness and the es, Ks profiles (paper Fig. 5).

Run:  python examples/compare_models.py [--kb -8.5] [--w 0.5] [--n 400] [--quick]
"""
import argparse

import casshell
from casshell import viz as plots


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kb", type=float, default=-8.5)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--quick", action="store_true", help="coarse mesh (n = 200)")
    ap.add_argument("--out", default="compare_models.png")
    args = ap.parse_args(argv)
    n = 200 if args.quick else args.n
    sols = [casshell.solve("volvox", m, n=n, params={"kb": args.kb, "w": args.w})
            for m in ("large-bending", "classical")]
    print(f"{'':14s} {'E':>14s} {'stretch':>12s} {'couple':>12s} {'bend':>12s} {'d':>10s}")
    for s in sols:
        sp, e = s.energy_split_mesh, s.error  # split on the mesh; E, d extrapolated
        print(f"{s.model.name:14s} {s.energy:14.8f} {sp['stretch']:12.6g} {sp['couple']:12.6g} "
              f"{sp['bend']:12.6g} {s.d:10.6f}  (± {e.energy:.1e}, ± {e.d:.1e})")
    fig = plots.figure5([(None, sols)])
    print("wrote", plots.save(fig, args.out))
    return sols


if __name__ == "__main__":
    main()
