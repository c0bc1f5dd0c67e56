"""``casshell solve``: one equilibrium: extrapolated energy and d with error bars."""
from __future__ import annotations

from ...solvers import cascade
from ...files import check_writable
from ...results import to_json
from .common import contact_options, fmt, parse_set, shell_options


def arguments(p) -> None:
    shell_options(p)
    p.add_argument("--solver", default="newton", choices=("newton", "ipopt"),
                   help="Newton on the KKT equations (IPOPT where it fails), or IPOPT alone")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="save the whole solution as JSON to this file")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="one mesh only: plain second-order values, no error bars")
    contact_options(p, "the sheet may not pass through itself or the axis (continuation "
                       "in k from 0 with contact; error bar from n/2); the file holds the "
                       "thickness and the contact pressure")
    p.add_argument("--plot", help="draw the shape (and with --contact the contact pressure) "
                                  "to this image file (.png, .pdf, .svg)")


def _with_contact(*args):
    """The solve with contact (casshell.solve's), loaded only when one is needed: a
    continuation, which loads scipy; a contact-free solve does not."""
    from ...continuation.solvecontact import solve_with_contact

    return solve_with_contact(*args)


def run(args) -> int:
    check_writable(args.out)
    check_writable(args.plot)
    if args.plot:
        from ...viz.branches import check_image_path

        check_image_path(args.plot)
    sol = cascade.solve(args.scene, model=args.model, n=args.n, params=parse_set(args.set),
                        error_estimate=not args.no_error_estimate, solver=args.solver,
                        contact=args.contact, _with_contact=_with_contact)
    if args.out:
        sol.save(args.out)
    if args.plot:
        from ...viz import save
        from ...viz.contact import contact_figure
        from ...viz.shapes import shape_figure

        save(contact_figure(sol) if sol.contact is not None else shape_figure(sol), args.plot)
    if args.json:
        print(to_json(sol.summary()))
    else:
        _print_solution(sol)
        if args.out:
            print(f"  saved to {args.out}")
    return 0 if sol.converged else 1


def _print_solution(sol) -> None:
    s = sol.summary()
    err = s["error"]
    print(f"scene {s['scene']}  model {s['model']}  n = {s['n']}")
    print("params  " + "  ".join(f"{k}={v:g}" for k, v in s["params"].items()))
    print(f"  converged      {s['converged']}  ({sol.status}, {s['iterations']} iterations)")
    print(f"  energy E       {fmt(s['energy'], err['energy'])}   [{err['method']}]")
    print(f"    on the mesh  {fmt(s['energy_mesh'], err['energy_mesh'])}")
    for part in ("stretch", "couple", "bend"):
        print(f"    {part:<12} {s['energy_split_mesh'][part]:.10g}")
    print(f"  displacement d {fmt(s['d'], err['d'])}")
    print(f"    on the mesh  {fmt(s['d_mesh'], err['d_mesh'])}")
    nneg = s["n_negative"]
    print("  stability      " + ("stable (a minimum)" if nneg == 0 else "undetermined" if nneg < 0
                                 else f"unstable ({nneg} negative eigenvalues of the reduced Hessian)"))
    print(f"  max |eta|      {s['max_abs_eta']:.6g}")
    if sol.contact is not None:
        c = sol.contact
        width = c.get("pressure_width")
        print(f"  contact        {c['in_contact']} node(s) in contact, total ring force "
              f"{c['force']:.6g}, largest pressure {float(max(c['pressure'], default=0.0)):.6g}"
              + ("" if width is None else f" (smoothed over {width:g} in s)"))
        print(f"  min gap        {s['min_gap']:.3g} (the shape's own check; self-intersects: "
              f"{s['self_intersects']})")
    print(f"  solve time     {s['seconds'] * 1e3:.1f} ms")
    if s["message"]:
        print(f"  note: {s['message']}")
