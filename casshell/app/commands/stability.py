"""``casshell stability``: stability against non-axisymmetric modes m of an equilibrium, or
along a branch in k (--trace)."""
from __future__ import annotations

from ...azimuthal.modes import stability, stability_along
from ...continuation import trace as tracing
from ...results import to_json
from ...solvers import cascade
from .common import decimal, fmt, parse_set, shell_options


def arguments(p) -> None:
    shell_options(p)
    p.add_argument("--modes", type=int, default=5, metavar="M", help="modes m = 0 ... M (default 5)")
    p.add_argument("--trace", type=decimal, nargs=2, metavar=("K0", "K1"),
                   help="trace the branch from k = K0 to K1 (one mesh) and examine every point")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    modes = args.modes  # (m = 0 ... M)
    params = parse_set(args.set)
    if args.trace is not None:
        k0, k1 = args.trace
        br = tracing.trace(args.scene, args.model, "k", k0, k1, n=args.n, params=params, levels=1,
                           contact=False)
        res = stability_along(br, modes)
        if args.json:
            print(to_json(res.to_dict()))
            return 0
        print(f"{br.scene.name}, {br.model.name}, k = {k0:g} ... {k1:g}, n = {br.n}: modes "
              f"m = 0 ... {args.modes} at {len(res.points)} points ({res.seconds:.1f} s); "
              f"mode 0 has the axisymmetric inertia everywhere: {res.m0_matches}")
        print(f"  {'k':>9} {'d':>9} {'axisym':>6}  " + " ".join(f"{'m=' + str(m):>10}" for m in res.modes))
        step = max(1, len(res.points) // 30)
        for i, r in enumerate(res.points):
            if i % step == 0 or i == len(res.points) - 1:
                cells = (" ".join(f"{r['lowest'][m]:+10.4f}" + ("*" if r["negative"][m] else " ")
                                  for m in res.modes) if r["negative"] is not None
                         else "not examined (no equilibrium of the modes' discretisation nearby)")
                print(f"  {r['value']:9.5f} {r['d']:9.5f} {r['n_negative']:6d}  {cells}")
        f = res.first
        print(f"  (* : negative eigenvalues; {res.unexamined} of {len(res.points)} points not "
              f"examined)")
        print("  no mode m >= 1 goes unstable" if f is None else
              f"  first unstable mode m >= 1: m = {f['m']} at k = {f.get('value', f['value_point']):.6g}"
              f", d = {f.get('d', f['d_point']):.6g}")
        return 0
    sol = cascade.solve(args.scene, args.model, n=args.n, params=params, contact=False)
    st = stability(sol, modes=modes)
    if args.json:  # with the equilibrium examined (its scalar results)
        print(to_json({"equilibrium": sol.summary(), **st.to_dict()}))
        return 0 if sol.converged else 1
    axi = ("stable" if sol.n_negative == 0 else "undetermined" if sol.n_negative < 0
           else f"{sol.n_negative} negative eigenvalue(s)")
    print(f"{st.scene.name}, {st.model.name}, n = {st.n}: the equilibrium that solve() reaches "
          f"from the undeformed shape: d = {fmt(sol.d, sol.error.d)}, E = "
          f"{fmt(sol.energy, sol.error.energy)}, axisymmetrically {axi}")
    if sol.other_equilibria:
        print("  (other equilibria exist at these parameters: d = "
              + ", ".join(f"{o['d']:.5f}" for o in sol.other_equilibria)
              + "; 'casshell equilibria' finds them all)")
    print(f"  axisymmetric inertia {st.n_negative_axisymmetric}; modes m = 0 ... {args.modes} "
          f"({st.seconds:.1f} s)")
    for sp in st.modes:
        rigid = "  rigid motions " + ", ".join(f"{k} {v:.1e}" for k, v in sp.rigid.items()) \
            if sp.rigid else ""
        print(f"  m = {sp.m}: {sp.n_negative} negative; smallest eigenvalues "
              + " ".join(f"{v:+.6f}" for v in sp.eigenvalues[:5]) + rigid)
    print("  stable against every mode examined" if st.stable else
          f"  unstable; critical mode m = {st.critical_m}" if st.critical_m is not None else
          "  stability undetermined (an inertia could not be computed)")
    return 0 if sol.converged else 1
