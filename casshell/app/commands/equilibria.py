"""``casshell equilibria``: all the equilibria at given parameters (deflation), with
stability and error bars."""
from __future__ import annotations

from ...continuation.deflation import equilibria
from ...continuation.profile import energy_profile
from ...files import check_writable
from ...results import to_json
from .common import parse_set, shell_options


def arguments(p) -> None:
    shell_options(p)
    p.add_argument("--levels", type=int, default=3, choices=(1, 2, 3),
                   help="nested meshes n, n/2, n/4 extrapolated (default 3; 1: one mesh)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--profile", metavar="IMAGE",
                   help="draw the energy along d through the equilibria, with the barriers "
                        "(.png, .pdf, .svg)")


def run(args) -> int:
    if args.profile:
        from ...viz.branches import check_image_path

        check_writable(args.profile)
        check_image_path(args.profile)
    res = equilibria(args.scene, model=args.model, n=args.n, params=parse_set(args.set),
                     levels=args.levels)
    if args.profile:
        from ...viz import save
        from ...viz.landscape import landscape_figure

        save(landscape_figure(energy_profile(args.scene, args.model, n=args.n,
                                             params=parse_set(args.set), found=res)),
             args.profile)
    if args.json:
        print(to_json(res.to_dict()))
        return 0 if len(res) else 1
    print(f"{res.scene.name}, {res.model.name}, n = {res.n} ({res.levels} "
          f"{'mesh' if res.levels == 1 else 'meshes'}): "
          f"{len(res)} equilibria found by deflation ({res.starts} starts, {res.solves} "
          f"deflated Newton runs, {res.iterations} iterations, {res.seconds:.2f} s)")
    for e in res:
        flags = ("stable" if e.stable else "stability undetermined" if e.n_negative < 0
                 else f"unstable ({e.n_negative} negative)") + (
            "  <- lowest energy" if e.lowest else "") + (
            "  passes through itself" if e.self_intersects or e.interpenetrates else "")
        print(f"  d = {e.d:.8f} ± {e.error.d:.1e}  E = {e.energy:.10f} ± {e.error.energy:.1e}"
              f"  {flags}")
    for b in res.barriers():
        print(f"  barrier from d = {b['from_d']:.6f} to the saddle at d = {b['saddle_d']:.6f}: "
              f"{b['barrier']:.6e} ± {b['error']:.1e}")
    if args.profile:
        print(f"  energy profile: {args.profile}")
    if res.unexplored:
        print(f"  the search stopped with {res.unexplored} starts left (not complete)")
    return 0 if len(res) else 1
