"""Deflation against the traced branch and against the Euler-Lagrange BVP.

At (w, k) = (0.8, 5) and (0.9, 3), both models, n = 400 with three nested meshes:
``casshell.equilibria`` (deflation from the undeformed shape alone) against
``equilibria_at`` on the branch traced from k = 0 (same meshes: the mesh values and the
extrapolated ones) and against the independent Euler-Lagrange solutions of Appendix B
(``casshell.verify.solve_el``: solve_bvp on the Appendix-B equations at the same k,
from each found shape as initial guess, tol 1e-9), with the starts, deflated runs, Newton iterations and seconds the search
needed.

Run:  python benchmarks/equilibria.py [--n N] [--no-el] [--out FILE]
Writes benchmarks/results/equilibria.json.
"""
import argparse
import sys
import time
from pathlib import Path

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import casshell  # noqa: E402
from accuracy import machine_info, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
CASES = (("classical", 0.8, 5.0), ("classical", 0.9, 3.0),
         ("large-bending", 0.8, 5.0), ("large-bending", 0.9, 3.0))


def case(model: str, w: float, k: float, n: int, el: bool) -> dict:
    found = casshell.equilibria("volvox", model, n=n, params={"w": w, "k": k})
    t = time.perf_counter()
    br = casshell.trace("volvox", model, "k", 0.0, 12.0, n=n,
                        params={"w": w}, contact=False, progress=False)
    traced = sorted(casshell.equilibria_at(br, k), key=lambda e: e.d)
    trace_seconds = time.perf_counter() - t
    refs = []
    if el:  # each equilibrium by solve_bvp at k, from deflation's shape (a guess only)
        from casshell.discrete.boxscheme import get_discretisation
        from casshell.verify import solve_el

        lay = get_discretisation(found.scene, found.model, n).layout
        nodes = casshell.continuation.system.ShellSystem(found.scene, found.model, "t",
                                                         found.params, n).nodes
        for x, _ in found.states:
            u = lay.split(x)
            guess = {"s": nodes, "rt": u.rt, "psit": u.psit, "fs": u.fs,
                     "sm": 0.5 * (nodes[1:] + nodes[:-1])}
            try:
                refs.append(solve_el("volvox", model, {"t": 0.15, "w": w, "k": k}, guess=guess,
                                     tol=1e-9))
            except casshell.SolverError as exc:
                print("  EL failed:", exc)
                refs.append(None)
    rows = []
    for i, f in enumerate(found):
        e = next((q for q in traced if abs(q.d_mesh - f.d_mesh) < 1e-6), None)
        r = refs[i] if i < len(refs) else None
        rows.append({
            "d": f.d, "error_d": f.error.d, "energy": f.energy, "error_energy": f.error.energy,
            "n_negative": f.n_negative, "start": f.start, "self_intersects": f.self_intersects,
            "trace_found": e is not None,
            "mesh_diff_d": abs(f.d_mesh - e.d_mesh) if e else None,
            "mesh_diff_energy": abs(f.energy_mesh - e.energy_mesh) if e else None,
            "extrapolated_diff_d": abs(f.d - e.d) if e else None,
            "extrapolated_diff_energy": abs(f.energy - e.energy) if e else None,
            "el_d": r.d if r else None, "el_energy": r.energy if r else None,
            "el_diff_d": abs(f.d - r.d) if r else None,
            "el_diff_energy": abs(f.energy - r.energy) if r else None})
    out = {"found": len(found), "traced": len(traced),
           "every_traced_found": all(any(abs(q.d_mesh - f.d_mesh) < 1e-8 for f in found)
                                     for q in traced),
           "starts": found.starts, "solves": found.solves, "iterations": found.iterations,
           "seconds": found.seconds, "trace_seconds": trace_seconds, "equilibria": rows}
    print(f"{model} w={w:g} k={k:g}: {len(found)} found (trace: {len(traced)}), "
          f"{found.starts} starts, {found.solves} runs, {found.iterations} iterations, "
          f"{found.seconds:.1f} s (trace and equilibria_at {trace_seconds:.1f} s)")
    for q in rows:
        print(f"  d = {q['d']:.9f} ± {q['error_d']:.1e}  E = {q['energy']:.10f}  "
              f"n_neg {q['n_negative']}  vs trace: mesh {q['mesh_diff_d']:.1e}, extrapolated "
              f"{q['extrapolated_diff_d']:.1e}"
              + (f"; vs EL: d {q['el_diff_d']:.1e}, E {q['el_diff_energy']:.1e}" if q["el_d"] is not None else ""))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--no-el", action="store_true", help="skip the Euler-Lagrange references")
    ap.add_argument("--out", default=str(RESULTS / "equilibria.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = {"machine": machine_info(), "n": args.n,
           "cases": {f"{m} w={w:g} k={k:g}": case(m, w, k, args.n, not args.no_el)
                     for m, w, k in CASES}}
    print("wrote", write_results(res, args.out, t0))


if __name__ == "__main__":
    main()
