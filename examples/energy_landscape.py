"""Energy landscape: E against k for all coexisting equilibria of the Volvox scene.

Traces one width with pseudo-arclength continuation (stable and unstable parts), then
lists, at a few values of k inside the fold interval, every equilibrium with its energy
and stability, and plots E - E_lowest against k.

Run:  python examples/energy_landscape.py [--w 0.7] [--model classical] [--n 400] [--quick]
"""
import argparse

from casshell import trace
from casshell import viz as plots
from casshell.continuation import analysis


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--w", type=float, default=0.7)
    ap.add_argument("--model", default="classical")
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--quick", action="store_true", help="coarse mesh (n = 100)")
    ap.add_argument("--out", default="energy_landscape.png")
    args = ap.parse_args(argv)
    n = 100 if args.quick else args.n
    # contact-free, as in the paper (the default, contact=None, would trace the branch again
    # with contact where its shapes pass through themselves)
    br = trace("volvox", args.model, "k", 0.0, 12.0, n=n,
               params={"w": args.w}, progress=not args.quick,
               contact=False)
    print(f"{args.model}, w = {args.w}: {len(br.points)} points, folds at k = "
          + ", ".join(f"{f.value:.5f}" for f in br.folds))
    if len(br.folds) >= 2:
        lo, hi = sorted((br.folds[0].value, br.folds[1].value))
        for k in (lo + 0.25 * (hi - lo), 0.5 * (lo + hi), lo + 0.75 * (hi - lo)):
            for e in analysis.equilibria_at(br, k):
                print(f"  k = {k:.4f}: d = {e.d:.5f}  E = {e.energy:.8f}  "
                      f"{'stable' if e.stable else 'unstable'}{'  <- lowest' if e.lowest else ''}")
        for m in analysis.maxwell_points(br):
            print(f"  Maxwell point k = {m.value:.6f}: d {m.d_from:.4f} -> {m.d_to:.4f}")
    fig = plots.energy_diagram([br], maxwell=analysis.maxwell_points(br) if br.folds else None,
                               relative_to="lowest")
    print("wrote", plots.save(fig, args.out))
    return br


if __name__ == "__main__":
    main()
