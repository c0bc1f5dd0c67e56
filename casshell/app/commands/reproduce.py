"""``casshell reproduce``: rebuild the paper's Volvox results (section IV, Fig. 3) and a
report."""
from __future__ import annotations

from ..reproduce import reproduce


def arguments(p) -> None:
    p.add_argument("--out", default="casshell-out", help="output folder")
    p.add_argument("--quick", action="store_true", help="coarse settings, under a minute")


def run(args) -> int:
    res = reproduce(args.out, quick=args.quick, progress=True)
    print(f"wrote {res['report'][0]} and {res['report'][1]} "
          f"({sum(res['timing_seconds'].values()):.0f} s)")
    for s in res["statements"]:
        print(f"  [{s['verdict']}] {s['statement']}")
    return 0
