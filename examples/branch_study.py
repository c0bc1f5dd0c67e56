"""Branches of the Volvox scene for the widths of the paper's Fig. 5g, both models.

For each model and w in {0.3, 0.5, 0.6, 0.7, 0.8, 0.9}: the full (k, d) curve with its
unstable parts (k from 0 to 12, or to the constriction limit for the large-bending
model), the folds, the Maxwell points, the lowest-energy path, and a check of the
paper's statement that the equilibrium with the lowest d has the lowest energy.
Writes one JSON file and the bifurcation diagram.

Run:  python examples/branch_study.py [--n 400] [--out DIR]
"""
import argparse
import json
import time
from pathlib import Path

from casshell import trace
from casshell import viz as plots
from casshell.continuation import analysis

WIDTHS = (0.3, 0.5, 0.6, 0.7, 0.8, 0.9)
MODELS = ("classical", "large-bending")


def study(n: int, widths=WIDTHS, models=MODELS, progress=True):
    """Traces and their analysis: {model: {w: {...}}} and the branches."""
    out, branches = {}, []
    for model in models:
        out[model] = {}
        for w in widths:
            t0 = time.perf_counter()
            br = trace("volvox", model, "k", 0.0, 12.0, n=n, params={"w": w}, progress=progress,
                       contact=False)  # the paper's contact-free branches
            mx = analysis.maxwell_points(br) if br.folds else []
            checks = analysis.lowest_d_has_lowest_energy(br)
            fails = [c["value"] for c in checks if not c["holds"]]
            out[model][str(w)] = {
                "single_valued": not br.folds,
                "folds": [{"k": f.value, "d": f.d, "energy": f.energy} for f in br.folds],
                "maxwell": [{"k": m.value, "energy": m.energy, "d_from": m.d_from,
                             "d_to": m.d_to} for m in mx],
                "lowest_d_lowest_energy": {
                    "coexisting_values": len(checks), "holds": len(checks) - len(fails),
                    "fails_for_k_in": [min(fails), max(fails)] if fails else None},
                "unphysical_points": sum(p.self_intersects or p.interpenetrates for p in br.points),
                "points": len(br.points), "stopped": br.stopped,
                "seconds": time.perf_counter() - t0,
            }
            branches.append((br, mx))
    return out, branches


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--out", default="casshell-out/branch-study")
    args = ap.parse_args()
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    result, branches = study(args.n)
    (out_dir / "branches.json").write_text(json.dumps({"n": args.n, "result": result}, indent=1))
    mx = [m for _, ms in branches for m in ms]
    fig = plots.bifurcation_diagram([b for b, _ in branches], maxwell=mx,
                                    constriction=2 * 0.8**2 / 0.15, highlight=0.6)
    plots.save(fig, out_dir / "bifurcation.png")
    for model, rows in result.items():
        for w, r in rows.items():
            folds = ", ".join(f"({f['k']:.5f}, {f['d']:.4f})" for f in r["folds"]) or "none"
            mxs = ", ".join(f"{m['k']:.5f}" for m in r["maxwell"]) or "-"
            print(f"{model:14s} w={w}: folds {folds}; Maxwell {mxs}; "
                  f"lowest-d rule {r['lowest_d_lowest_energy']}; {r['seconds']:.1f} s")
    print(f"wrote {out_dir}")


if __name__ == "__main__":
    main()
