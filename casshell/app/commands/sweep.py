"""``casshell sweep``: trace over a grid of parameters on Dask (resumable; netCDF out)."""
from __future__ import annotations

from ...errors import InputError
from ...files import check_writable
from ...problem.models import MODELS
from ...sweeps.grid import parse_range
from ...sweeps.runner import sweep
from ...viz.branches import check_image_path
from .common import number, numbers, parse_set


def arguments(p) -> None:
    p.add_argument("scene", help="scene name (see 'casshell scenes')")
    p.add_argument("--model", default="large-bending", choices=tuple(MODELS) + ("both",),
                   help="energy model, or both (default large-bending)")
    p.add_argument("--over", action="append", default=[], metavar="NAME=START:STOP:STEP",
                   help="a swept parameter (inclusive grid, or NAME=V1,V2,...); repeatable")
    p.add_argument("--trace", default="k=0:12", metavar="NAME=START:STOP[:STEP]",
                   help="the traced parameter, its range and output step (default 0.25)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="fix a scene parameter (repeatable)")
    p.add_argument("--n", type=int, default=400, help="mesh intervals of each trace")
    p.add_argument("--levels", type=int, default=None, choices=(1, 2, 3),
                   help="nested meshes of each trace (default 3: extrapolated)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:port); default a local cluster")
    p.add_argument("--workers", type=int, default=None,
                   help="local cluster: worker processes (default: the cores)")
    p.add_argument("--out", required=True, help="the netCDF file to write")
    p.add_argument("--store", help="checkpoint store folder (default OUT.tasks)")
    p.add_argument("--retry-failed", action="store_true", help="run failed tasks again")
    p.add_argument("--plot", help="also write the phase diagram to this image file")


def run(args) -> int:
    if args.plot is not None:  # (before the sweep, which may take hours)
        check_image_path(args.plot)
        check_writable(args.plot)
    over = {}
    for item in args.over:
        name, values = parse_range(item, "--over")
        if name in over:
            raise InputError(f"--over {name} is given twice")
        over[name] = values
    if not over:
        raise InputError("give at least one --over NAME=START:STOP:STEP")
    param, spec = args.trace.split("=", 1) if "=" in args.trace else (None, None)
    parts = spec.split(":") if spec else []
    if not param or len(parts) not in (2, 3):
        raise InputError(f"--trace {args.trace!r} must look like k=0:12 or k=0:12:0.25")
    start, stop = number(parts[0], "--trace start"), number(parts[1], "--trace stop")
    step = number(parts[2], "--trace step") if len(parts) == 3 else None
    params = numbers(parse_set(args.set))
    sw = sweep(args.scene, args.model, param.strip(), start, stop, over=over, step=step,
               params=params, n=args.n, out=args.out, store=args.store,
               scheduler=args.scheduler, workers=args.workers, progress=None,
               retry_failed=args.retry_failed,
               options={} if args.levels is None else {"levels": args.levels})
    q = sw.summary
    print(f"sweep: {q['tasks']} traces: {q['done']} done, {q['resumed']} resumed from "
          f"{q['store']}, {q['failed']} failed in this run ({q['failed_total']} stored as "
          f"failed), {q['seconds']:.1f} s")
    if q["lost"]:
        print(f"  {q['lost']} traces lost (not stored; rerun to run them): "
              f"{q['lost_reasons'][0]}")
    if q["failed_total"]:
        ds = sw.dataset
        bad = [str(v) for v in ds["status"].values.ravel() if str(v).startswith("failed")]
        for reason in sorted(set(bad))[:5]:
            print(f"  {reason}")
    print(f"  wrote {args.out}")
    if args.plot:
        from ...viz.phase import plot_phase

        plot_phase(sw.dataset, path=args.plot)
        print(f"  wrote {args.plot}")
    return 1 if q["failed_total"] or q["lost"] else 0
