"""``casshell folds``: the fold curve in two parameters and its cusp."""
from __future__ import annotations

from ...continuation.foldcurve import cusp_curve, fold_curve
from ...continuation.maxwell import maxwell_curve
from ...errors import InputError
from ...files import check_writable
from ...results import to_json, write_json
from ...sweeps.grid import parse_range
from .common import decimal, fmt, numbers, parse_set, shell_options


def arguments(p) -> None:
    shell_options(p)  # (--model: large-bending by default, as every analysis)
    p.add_argument("--param", default="k", help="the parameter the branches are traced in")
    p.add_argument("--param2", default="w", help="the second parameter")
    p.add_argument("--through", type=decimal, default=0.8,
                   help="start at the two folds of the branch at this value of param2")
    p.add_argument("--lo", type=decimal, default=None, help="lowest param2 to follow")
    p.add_argument("--hi", type=decimal, default=0.9, help="highest param2 to follow")
    p.add_argument("--step", type=decimal, default=0.1, help="largest step along the curve")
    p.add_argument("--levels", type=int, default=3, choices=(1, 2, 3),
                   help="nested meshes (3: extrapolated with error bars)")
    p.add_argument("--maxwell", action="store_true",
                   help="also the Maxwell curve (equal energies of the two stable states)")
    p.add_argument("--param3", help="also the cusp as this third parameter varies (e.g. t)")
    p.add_argument("--values", help="values of --param3: START:STOP:STEP or V1,V2,...")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="write the curves as JSON to this file")


def run(args) -> int:
    params = numbers(parse_set(args.set))
    check_writable(args.out)  # (before any computing, as the values below)
    if args.param3:
        if not args.values:
            raise InputError("--param3 needs --values START:STOP:STEP or V1,V2,...")
        _, values = parse_range(f"{args.param3}={args.values}", "--values")
    fc = fold_curve(args.scene, args.model, args.param, args.param2, through=args.through,
                    lo=args.lo, hi=args.hi, step=args.step, n=args.n, levels=args.levels,
                    params=params)
    data = fc.summary()
    mc = cc = None
    if args.maxwell:
        mc = maxwell_curve(args.scene, args.model, args.param, args.param2,
                           through=args.through, lo=args.lo, hi=args.hi, n=args.n,
                           levels=args.levels, params=params)
        data["maxwell"] = mc.summary()
    if args.param3:
        cc = cusp_curve(args.scene, args.model, args.param, args.param2, args.param3,
                        values, through=args.through, n=args.n, levels=args.levels,
                        params=params)
        data["cusps"] = cc.summary()
    if args.out is not None:
        write_json(args.out, data)
    if args.json:
        print(to_json(data))
        return 0
    c = fc.cusp
    print(f"fold curve ({fc.model.name}, {args.param} over {args.param2}, n = {fc.n}, "
          f"{fc.levels} meshes): {len(fc.points)} points in {fc.pieces} piece(s), "
          f"{fc.seconds:.1f} s")
    if c is not None:
        e = c.error
        print(f"  cusp at {args.param2} = {fmt(c.value2, e.get('value2'))}, {args.param} = "
              f"{fmt(c.value, e.get('value'))}, d = {fmt(c.d, e.get('d'))}")
    else:
        print("  no cusp in the range")
    for p in fc.points:
        print(f"  [{p.piece}] d = {p.d:.6f}  {args.param} = {fmt(p.value, p.error.get('value'))}  "
              f"{args.param2} = {fmt(p.value2, p.error.get('value2'))}")
    for e in fc.ends:
        print(f"  piece {e['piece']} ends ({e['reason']}) at {args.param2} = {e['value2']:.6f}, "
              f"d = {e['d']:.6f}")
    if mc is not None:
        print(f"Maxwell curve: {len(mc.points)} points, {mc.seconds:.1f} s; ends: "
              + ", ".join(f"{e['side']} {e['reason']} at {args.param2} = {e[args.param2]:.6f}"
                          for e in mc.ends))
        for p in mc.points:
            print(f"  {args.param2} = {p.value2:.6f}  {args.param} = "
                  f"{fmt(p.value, p.error.get('value'))}  E = {p.energy:.8g}  "
                  f"d = {p.d_low:.5f} | {p.d_high:.5f}")
    if cc is not None:
        print(f"cusp in {args.param3}: {cc.seconds:.1f} s; ends: "
              + ", ".join(f"{e['side']} {e['reason']}" for e in cc.ends))
        for v, q in zip(cc.values, cc.cusps):
            print(f"  {args.param3} = {v:g}  " + ("not found" if q is None else
                  f"{args.param2} = {fmt(q.value2, q.error.get('value2'))}  "
                  f"{args.param} = {fmt(q.value, q.error.get('value'))}"))
    if args.out:
        print(f"  wrote {args.out}")
    return 0
