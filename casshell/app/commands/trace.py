"""``casshell trace``: follow equilibria in one parameter: folds, stability, Maxwell
points."""
from __future__ import annotations

import sys

from ...continuation import events
from ...continuation import trace as tracing
from ...continuation.analysis import lowest_path, maxwell_points
from ...errors import InputError
from ...files import check_writable
from ...results import to_json
from .common import contact_options, decimal, fmt, parse_set, shell_options


def arguments(p) -> None:
    shell_options(p, scene_help="scene name (see 'casshell scenes'), or - with --from")
    p.set_defaults(model=None, n=None)  # default: large-bending, 400, or those of --from
    p.add_argument("--param", default="k", help="continuation parameter")
    p.add_argument("--start", type=decimal, default=None,
                   help="first value of the parameter (default 0, or that of --from)")
    p.add_argument("--from", dest="start_from", metavar="FILE",
                   help="start from a saved solution or branch (casshell solve/trace --out)")
    p.add_argument("--index", type=int, default=-1, help="with a branch --from: which point")
    p.add_argument("--levels", type=int, default=None, choices=(1, 2, 3),
                   help="nested meshes n, n/2, n/4 extrapolated (default 3; 1: one mesh)")
    p.add_argument("--stop-at-d", type=decimal, default=None, metavar="D",
                   help="stop where d reaches D")
    p.add_argument("--max-folds", type=int, default=None, metavar="N", help="stop after N folds")
    p.add_argument("--stop-on-contact", action="store_true",
                   help="stop at the first shape that passes through itself (no contact)")
    p.add_argument("--stop-at-eta", type=decimal, default=None, metavar="E",
                   help="stop where max|eta| reaches E")
    contact_options(p, "the sheet may not pass through itself or the axis (one mesh, or "
                       "two with --levels 2)")
    p.add_argument("--stop", type=decimal, default=12.0, help="last value of the parameter")
    p.add_argument("--method", default="arclength", choices=("arclength", "natural"),
                   help="pseudo-arclength continuation (round folds) or steps at fixed parameter values (stop at a fold)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="write the branch (JSON, readable by Branch.load) to this file")
    p.add_argument("--plot", help="write the (parameter, d) diagram to this image file (.png, .pdf, .svg)")


def run(args) -> int:
    params = parse_set(args.set)
    if args.param in params:
        raise InputError(f"--set {args.param}=... conflicts with --param {args.param}")
    check_writable(args.out)
    check_writable(args.plot)
    if args.plot:
        from ...viz.branches import check_image_path

        check_image_path(args.plot)
    stop_when = []
    if args.stop_at_d is not None:
        stop_when.append(events.d_reaches(args.stop_at_d))
    if args.max_folds is not None:
        stop_when.append(events.after_folds(args.max_folds))
    if args.stop_on_contact:
        if args.contact:
            raise InputError("--stop-on-contact stops a contact-free trace where it first "
                             "passes through itself; with --contact nothing does")
        stop_when.append(events.self_intersects())
    if args.stop_at_eta is not None:
        stop_when.append(events.eta_reaches(args.stop_at_eta))
    origin = {}
    if args.start_from:
        origin = dict(start_from=args.start_from, index=args.index)
        scene = None if args.scene == "-" else args.scene
        model = args.model  # None unless given: the file's
    else:
        if args.scene == "-":
            raise InputError("give a scene name, or --from FILE")
        scene, model = args.scene, args.model or "large-bending"
    br = tracing.trace(scene, model, args.param, args.start, args.stop, n=args.n,
                       params=params or None, method=args.method, progress=None if not args.json else False,
                       levels=1 if args.contact and args.levels is None else args.levels,
                       stop_when=stop_when, contact=False if args.stop_on_contact else args.contact,
                       **origin)
    maxwell = maxwell_points(br) if br.folds else []
    lowest = lowest_path(br)
    key = br.param
    extra = {"maxwell": [m.to_dict(key) for m in maxwell],
             "lowest": [{key: q["value"], "d": q["d"], "energy": q["energy"]} for q in lowest]}
    if args.out:
        br.save(args.out, states=True, extra=extra)
    if args.plot:
        from ...viz import branches as plots

        plots.save(plots.bifurcation_diagram([br], maxwell=maxwell), args.plot)
    status = 0 if br.complete else 1
    if not br.complete:
        print(f"casshell: trace stopped before {key} = {args.stop:g}: {br.stopped}", file=sys.stderr)
    if args.json:
        print(to_json({**br.summary(), **extra}))
        return status
    print(f"trace {br.scene.name} ({br.model.name}), {key} from {br.points[0].value:g} to "
          f"{args.stop:g}, n = {br.n} ({len(br.levels) + 1} nested meshes), {len(br.points)} "
          f"points in {br.seconds:.1f} s: {br.stopped}")
    print(f"  {key:>10} {'d':>12} {'energy':>14}  stable  n_neg")
    step = max(1, len(br.points) // 30)
    for i, p in enumerate(br.points):
        if i % step == 0 or i == len(br.points) - 1:
            print(f"  {p.value:10.5f} {p.d:12.7f} {p.energy:14.8g}  {str(p.stable):>6}  {p.n_negative:5d}")
    for f in br.folds:
        print(f"  fold     {key} = {fmt(f.value, f.error.value)}  d = {fmt(f.d, f.error.d)}"
              f"  E = {f.energy:.8g}")
    for b in br.bifurcations:
        kind = "meets a crossing branch" if b.turns else "a branch crosses"
        print(f"  bifurcation {key} = {fmt(b.value, b.error.value)}  d = {fmt(b.d, b.error.d)}"
              f"  n_neg {b.n_negative[0]} -> {b.n_negative[1]}: {kind} (casshell.switch_branch)")
    for m in maxwell:
        print(f"  maxwell  {key} = {fmt(m.value, m.error.value)}  E = {m.energy:.8g}  "
              f"d: {m.d_from:.5f} -> {m.d_to:.5f}")
    if not br.folds:
        print("  single-valued: no folds")
    for target in (args.out, args.plot):
        if target:
            print(f"  wrote {target}")
    return status
