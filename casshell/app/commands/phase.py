"""``casshell phase``: phase diagram of a sweep file (coexisting equilibria, folds, Maxwell
points)."""
from __future__ import annotations

from ...sweeps.runner import load_sweep
from ...viz.phase import plot_phase


def arguments(p) -> None:
    p.add_argument("file", help="a netCDF file written by casshell sweep")
    p.add_argument("--x", default=None, help="the swept parameter on the horizontal axis")
    p.add_argument("--out", required=True, help="image file (.png, .pdf, .svg)")


def run(args) -> int:
    sw = load_sweep(args.file)
    plot_phase(sw.dataset, x=args.x, path=args.out)
    print(f"wrote {args.out}")
    return 0
