"""``casshell fit``: fit the theories' equilibria to a measured midline."""
from __future__ import annotations

from ...fitting.api import fit, fit_theories
from ...problem.models import MODELS
from ...results import to_json
from .common import DEFAULT_N, parse_set


def _assignments(text: str | None) -> dict[str, str]:
    if not text:
        return {}
    return parse_set([t for t in text.split(",") if t.strip()])


def arguments(p) -> None:
    p.add_argument("scene", help="scene name (see 'casshell scenes')")
    p.add_argument("--model", default="large-bending", choices=(*MODELS, "both"),
                   help="energy model, or 'both' to fit each and compare them")
    p.add_argument("--target", required=True,
                   help="the measured points: CSV (r,z[,weight], header optional) or JSON, "
                        "in units of the undeformed radius, or a saved casshell solution")
    p.add_argument("--free", action="append", required=True, metavar="NAME[,NAME]",
                   help="scene parameters to fit (repeatable or comma-separated)")
    p.add_argument("--start", metavar="NAME=VALUE,...", help="starting values of the free "
                   "parameters (not given: the scene's)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a scene parameter at a value (repeatable)")
    p.add_argument("--n", type=int, default=DEFAULT_N, help="mesh intervals (even, >= 16)")
    p.add_argument("--sigma", type=float, help="the points' uncertainty (absolute; not "
                   "given: estimated from the residual)")
    p.add_argument("--fit-scale", action="store_true", help="fit a scale factor too")
    p.add_argument("--half", default="auto", choices=("auto", "right", "left"),
                   help="which half of the section the points are on (auto: r < 0 mirrored)")
    p.add_argument("--branches", default="trace", choices=("trace", "deflation", "none"),
                   help="start from every equilibrium at the start on the traced branch, "
                        "found by deflation, or only from the solve's")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="save the result (casshell.fit / casshell.fitcomparison JSON)")
    p.add_argument("--plot", help="save a figure: target, fitted midlines, residuals")


def run(args) -> int:
    free = tuple(name.strip() for item in args.free for name in item.split(",") if name.strip())
    start = _assignments(args.start)
    kw = dict(start=start or None, n=args.n, params=parse_set(args.set), sigma=args.sigma,
              scale=args.fit_scale, half=args.half, branches=args.branches,
              progress=False if args.json else None)
    if args.model == "both":
        res = fit_theories(args.scene, target=args.target, free=free, **kw)
        fits = res.fits
    else:
        res = fit(args.scene, args.model, args.target, free, **kw)
        fits = [res]
    if args.out:
        res.save(args.out)
    if args.plot:
        from ...viz.fit import fit_figure
        fit_figure(fits, args.plot)
    if args.json:
        print(to_json(res.summary()))
        return 0
    for f in fits:
        print(f"{f.model.name}: {len(f.optima)} local optim{'um' if len(f.optima) == 1 else 'a'}"
              f", {f.seconds:.1f} s "
              f"(n = {f.n}; the fit is contact-free)")
        for i, o in enumerate(f.optima):
            print(f"  [{i}] {o.line()}")
            for nm in o.values:
                iv = o.intervals[nm]
                print(f"      {nm} = {o.values[nm]:.8g} +- {o.std[nm]:.3g} (95 %: "
                      + (f"[{iv[0]:.6g}, {iv[1]:.6g}]" if iv else "not determined")
                      + f"; mesh error {o.error[nm]:.2g})")
            nz = o.nuisance["z0"]
            print(f"      offset z0 = {nz['value']:.6g} +- {nz['std']:.3g}"
                  + (f", scale = {o.nuisance['scale']['value']:.6g} +- "
                     f"{o.nuisance['scale']['std']:.3g}" if "scale" in o.nuisance else ""))
            for u in o.undetermined:
                print(f"      not determined by the data: {u['combination']} "
                      f"(relative error {u['relative_error']:.3g})")
            print(f"      from {o.start['from']}; {o.solves} solves, {o.iterations} "
                  f"iterations, {o.seconds:.2f} s")
    if args.model == "both":
        print("theory comparison (lower AIC/BIC is better):")
        for row in res.table:
            print(f"  {row['model']:>14}: rms {row['rms']:.4g} ({row['rms_over_noise']:.3g} x "
                  f"the noise), AIC {row['aic']:.2f} (delta {row['delta_aic']:.2f}), BIC "
                  f"{row['bic']:.2f} (delta {row['delta_bic']:.2f})")
        print(f"  better: {res.better}")
    if args.out:
        print(f"saved {args.out}")
    if args.plot:
        print(f"figure {args.plot}")
    return 0
