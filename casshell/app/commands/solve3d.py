"""``casshell solve3d``: the 3D incompressible neo-Hookean body: d and energy with error
bars and stability, against the shell theories."""
from __future__ import annotations

from ...errors import InputError
from ...files import check_writable
from ...results import to_json
from ...solid import compare_shells, solve3d, trace3d
from .common import decimal, parse_set


def arguments(p) -> None:
    p.add_argument("scene", help="scene name (see 'casshell scenes'; closed shells)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a scene parameter (repeatable)")
    p.add_argument("--ns", type=int, default=256, help="Q2 elements along the midline (even)")
    p.add_argument("--nz", type=int, default=8, help="Q2 elements across the thickness (even)")
    p.add_argument("--faces", default="intrinsic", choices=("intrinsic", "undeformed"),
                   help="faces at zeta0 = +-h0/2 (the paper's) or at zeta = +-t/2")
    p.add_argument("--pressure", default="P1disc", choices=("P1disc", "Q1"),
                   help="pressure space: Q2/P1 discontinuous or Taylor-Hood Q2/Q1")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="one mesh only, no error bars")
    p.add_argument("--compare", action="store_true",
                   help="also solve both shell theories and give their differences")
    p.add_argument("--trace", type=decimal, nargs=3, metavar=("K0", "K1", "STEP"),
                   help="follow k from K0 to K1 on one mesh: stability onset and creasing")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="save the result as JSON to this file")


def run(args) -> int:
    params = parse_set(args.set)
    if args.out:
        check_writable(args.out)
    if args.trace is not None:
        if "k" in params:
            raise InputError("--trace follows k: do not --set it too")
        k0, k1, step = args.trace
        tr = trace3d(args.scene, "large-bending", "k", k0, k1, step, n=args.ns, params=params,
                     nz=args.nz, faces=args.faces, pressure=args.pressure, progress=None)
        if args.out:
            tr.save(args.out)
        if args.json:
            print(to_json(tr.to_dict()))
            return 0
        print(f"{tr.scene.name}, 3D, k = {k0:g} ... {k1:g}, {tr.ns} x {tr.nz} elements "
              f"({tr.seconds:.1f} s; {tr.stopped})")
        print(f"  {'k':>8} {'d':>10} {'energy':>12} {'negative':>8} {'face stretch':>12}  where")
        for q in tr.points:
            print(f"  {q['value']:8.4f} {q['d']:10.6f} {q['energy']:12.8f} {q['n_negative']:8d} "
                  f"{q['face_stretch']:12.4f}  {q['face']} face, s = {q['face_s']:.3f}")
        for f in tr.folds:
            print(f"  fold at k = {f['value']:.5f}, d = {f['d']:.5f} (smallest stretch "
                  f"{f['smallest_stretch']:.4f})")
        o, c = tr.onset, tr.crease
        neg = [q["n_negative"] for q in tr.points]
        if o is not None:
            where = (f" (mode at s = {o['mode']['s']:.3f}, xi = {o['mode']['xi']:+.2f})"
                     if o["mode"].get("s") is not None else "")
            print(f"  discrete inertia: the reduced Hessian first has a negative eigenvalue at "
                  f"k = {o['value']:.4f}" + ("" if o["located"] else " (not located to tol)")
                  + where + "; mixed elements have spurious mesh-scale modes at large "
                  "compression (docs/model.md, 7f): check it on other meshes")
        elif neg and neg[0] > 0:
            print("  discrete inertia: negative eigenvalues already at the first point")
        elif any(v < 0 for v in neg):
            print("  discrete inertia: undetermined at some points")
        else:
            print("  discrete inertia: zero at every point")
        print("  no face reaches the creasing stretch" if c is None else
              f"  a face is below the creasing stretch {c['threshold']:g} already at the first "
              f"point" if c.get("at_start") else
              f"  a face reaches the creasing stretch {c['threshold']:g} at k = {c['value']:.4f}, "
              f"d = {c['d']:.4f} ({c['face']} face, s = {c['face_s']:.3f})")
        return 0
    res = solve3d(args.scene, params=params, n=args.ns, nz=args.nz, faces=args.faces,
                  pressure=args.pressure, error_estimate=not args.no_error_estimate)
    cmp = compare_shells(res) if args.compare else None
    if args.out:
        res.save(args.out)
    if args.json:
        out = {"d": res.d, "energy": res.energy, "error": res.error, "stable": res.stable,
               "n_negative": res.n_negative, "mesh": {"ns": res.ns, "nz": res.nz,
                                                      "faces": res.faces, "pressure": res.pressure},
               "smallest_stretch": res.smallest_stretch, "levels": res.levels,
               "params": res.params, "seconds": res.seconds}
        if cmp is not None:
            out["shells"] = cmp
        print(to_json(out))
        return 0
    print(f"{res.scene.name}, 3D incompressible neo-Hookean, {res.ns} x {res.nz} Q2 elements "
          f"({res.faces} faces, {res.pressure} pressure; {res.seconds:.1f} s)")
    print(f"  d       {res.d:.8f} +- {res.error['d']:.1e}")
    print(f"  energy  {res.energy:.10f} +- {res.error['energy']:.1e}")
    print("  discrete inertia " + ("0 (a minimum of the discrete problem)" if res.n_negative == 0
                                   else "undetermined" if res.n_negative < 0 else
                                   f"{res.n_negative} negative eigenvalues (mixed elements have "
                                   "spurious mesh-scale modes at large compression: "
                                   "docs/model.md, 7f)"))
    print(f"  smallest principal stretch {res.smallest_stretch:.4f}")
    if cmp is not None:
        for model in ("classical", "large-bending"):
            q = cmp[model]
            print(f"  {model:13s} d {q['d']:.8f} ({q['d_minus_3d']:+.2e} +- {q['d_bar']:.1e}), "
                  f"energy {q['energy']:.10f} ({q['energy_minus_3d']:+.2e} +- {q['energy_bar']:.1e}), "
                  f"midlines {q['midline_distance']:.1e} apart")
    return 0
