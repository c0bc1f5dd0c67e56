"""``casshell reproduce``: rebuild the paper's Volvox results (section IV, Fig. 3) and a
report."""
from __future__ import annotations

from ..reproduce import reproduce


def arguments(p) -> None:
    p.add_argument("--out", default="casshell-out", help="output folder")
    p.add_argument("--quick", action="store_true",
                   help="coarse meshes and fewer cases: rougher numbers, for a first look")
    p.add_argument("--jobs", type=int, choices=(1, 2), default=None,
                   help="processes: 2 runs the landscape, modes and 3D stages beside the "
                        "paper's (default: 2 on a machine of two or more cores)")


def run(args) -> int:
    res = reproduce(args.out, quick=args.quick, progress=None, jobs=args.jobs)
    print(f"wrote {res['report'][0]} and {res['report'][1]} ({res['wall_seconds']:.0f} s)")
    for s in res["statements"]:
        print(f"  [{s['verdict']}] {s['statement']}")
    return 0
