"""``casshell critical-width``: bend width where the (k, d) curve becomes multivalued."""
from __future__ import annotations

from ...continuation import critical
from ...errors import InputError
from ...results import to_json
from .common import decimal, fmt, parse_set, shell_options


def arguments(p) -> None:
    shell_options(p)
    p.add_argument("--bracket", type=decimal, nargs=2, default=(0.4, 0.8), metavar=("LO", "HI"),
                   help="widths bracketing the critical one")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="skip the coarse-mesh repetition that gives the error estimate")


def run(args) -> int:
    params = parse_set(args.set)
    for name in ("w", "k"):
        if name in params:
            raise InputError(f"--set {name}=... conflicts with the critical-width search, which "
                             f"varies {name}")
    lo, hi = args.bracket
    cw = critical.critical_width(args.scene, args.model, n=args.n, bracket=(lo, hi), params=params,
                                 progress=None if not args.json else False, error_estimate=not args.no_error_estimate)
    data = cw.summary()
    if args.json:
        print(to_json({k: data[k] for k in ("model", "w", "k", "d", "n", "error_estimate",
                                             "seconds")}))
        return 0
    e = cw.error_estimate
    print(f"critical width ({data['model']}, n = {cw.n}): w = {fmt(cw.w, e.get('w'))}")
    print(f"  cusp at k = {fmt(cw.k, e.get('k'))}, d = {fmt(cw.d, e.get('d'))}")
    print(f"  {len(cw.evaluations)} traces, {cw.seconds:.1f} s")
    return 0
