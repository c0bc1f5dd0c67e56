"""``casshell animate``: trace a branch (shapes kept) and write the inversion as a movie:
the shapes frame by frame beside the (k, d) diagram (:func:`casshell.animate`)."""
from __future__ import annotations

from ...errors import InputError
from ...files import check_writable
from .common import contact_options, decimal, parse_set, shell_options


def arguments(p) -> None:
    shell_options(p)
    p.add_argument("--param", default="k", help="continuation parameter")
    p.add_argument("--start", type=decimal, default=0.0, help="first value of the parameter")
    p.add_argument("--stop", type=decimal, default=8.0, help="last value of the parameter")
    p.add_argument("--levels", type=int, default=1, choices=(1, 2, 3),
                   help="nested meshes traced (default 1: the movie shows one mesh's shapes)")
    contact_options(p, "the sheet may not pass through itself or the axis (the nodes in "
                       "contact are marked)")
    p.add_argument("--path", dest="path_kind", default="lowest",
                   choices=("lowest", "quasistatic"),
                   help="lowest: the lowest-energy state, jumping at Maxwell points; "
                        "quasistatic: k increasing on the stable parts, jumping at the folds")
    p.add_argument("--frames", type=int, default=None, help="frames in all (default 48)")
    p.add_argument("--fps", type=decimal, default=12.0, help="frames per second")
    p.add_argument("--out", required=True, help="the movie: .gif, or .mp4 (needs ffmpeg)")


def run(args) -> int:
    from ...api import trace
    from ...viz.animate import animate, movie_path

    params = parse_set(args.set)
    if args.param in params:
        raise InputError(f"--set {args.param}=... conflicts with --param {args.param}")
    if args.frames is not None and args.frames < 2:
        raise InputError(f"--frames must be at least 2, not {args.frames}")
    check_writable(args.out)
    movie_path(args.out)  # refused before the trace: a bad name, or .mp4 without ffmpeg
    br = trace(args.scene, args.model, args.param, args.start, args.stop, n=args.n,
               params=params or None, levels=args.levels, contact=args.contact,
               progress=None)
    out = animate(br, args.out, path_kind=args.path_kind, frames=args.frames, fps=args.fps,
                  progress=None)
    print(f"animate {br.scene.name} ({br.model.name}), {br.param} from "
          f"{br.points[0].value:g} to {br.points[-1].value:g}, n = {br.n}: {len(br.points)} "
          f"points, {len(br.folds)} folds, path {args.path_kind}")
    print(f"  wrote {out}")
    if not br.complete:
        print(f"  the trace stopped before {br.param} = {args.stop:g}: {br.stopped}")
        return 1
    return 0
