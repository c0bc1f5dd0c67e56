"""Command line: ``casshell reproduce``, ``solve``, ``trace``, ``critical-width``, ``bench``,
``scenes``.

Every user mistake (unknown parameter, bad value, constriction, ...) prints one line
``casshell: error: ...`` and exits with status 2; ``--debug`` shows the traceback.
A solve that did not converge exits with status 1.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from .errors import CasshellError, InputError

__all__ = ["main"]


def _parse_set(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise InputError(f"--set expects NAME=VALUE, not {item!r}")
        out[key.strip()] = value.strip()
    return out


def _fmt(x: float, err: float | None = None) -> str:
    if err is None or not math.isfinite(err):
        return f"{x:.10g}"
    return f"{x:.10g}  (± {err:.1e})"


def _print_solution(sol) -> None:
    s = sol.summary()
    err = s["error_estimate"]
    print(f"scene {s['scene']}  model {s['model']}  n = {s['n']} ({s['mesh']} mesh)")
    print("params  " + "  ".join(f"{k}={v:g}" for k, v in s["params"].items()))
    print(f"  converged      {s['converged']}  ({s['status']}, {s['iterations']} iterations)")
    print(f"  energy E       {_fmt(s['energy'], err.get('energy'))}")
    for part in ("stretch", "couple", "bend"):
        print(f"    {part:<12} {s['energy_split'][part]:.10g}")
    print(f"  displacement d {_fmt(s['d'], err.get('d'))}")
    print(f"  max |eta|      {s['max_abs_eta']:.6g}")
    print(f"  solve time     {s['solve_seconds'] * 1e3:.1f} ms")
    if s["message"]:
        print(f"  note: {s['message']}")


def _cmd_solve(args) -> int:
    from .solving import solve

    params = _parse_set(args.set)
    sol = solve(args.scene, model=args.model, n=args.n, params=params,
                error_estimate=not args.no_error_estimate)
    if args.out:
        sol.save(args.out)
    if args.json:
        print(json.dumps(sol.summary(), allow_nan=True))
    else:
        _print_solution(sol)
        if args.out:
            print(f"  saved to {args.out}")
    return 0 if sol.converged else 1


def _trace_json(br, maxwell, lowest) -> dict:
    out = br.summary()
    key = br.param
    out["maxwell"] = [{key: m.value, "energy": m.energy, "d_from": m.d_from, "d_to": m.d_to}
                      for m in maxwell]
    out["lowest"] = [{key: q["value"], "d": q["d"], "energy": q["energy"]} for q in lowest]
    return out


def _cmd_trace(args) -> int:
    from .analysis import lowest_path, maxwell_points
    from .continuation import trace

    params = _parse_set(args.set)
    if args.param in params:
        raise InputError(f"--set {args.param}=... conflicts with --param {args.param}")
    br = trace(args.scene, args.model, args.param, args.start, args.stop, n=args.n,
               params=params, method=args.method, progress=not args.json)
    maxwell = maxwell_points(br) if br.folds else []
    lowest = lowest_path(br)
    data = _trace_json(br, maxwell, lowest)
    if args.out:
        from pathlib import Path

        Path(args.out).write_text(json.dumps(data, allow_nan=True))
    if args.plot:
        from . import plots

        plots.save(plots.bifurcation_diagram([br], maxwell=maxwell), args.plot)
    if args.json:
        print(json.dumps(data, allow_nan=True))
        return 0
    key = br.param
    print(f"trace {br.scene} ({br.model}), {key} from {args.start:g} to {args.stop:g}, "
          f"n = {br.n}, {len(br.points)} points in {br.seconds:.1f} s: {br.stopped}")
    print(f"  {key:>10} {'d':>12} {'energy':>14}  stable  n_neg")
    step = max(1, len(br.points) // 30)
    for i, p in enumerate(br.points):
        if i % step == 0 or i == len(br.points) - 1:
            print(f"  {p.value:10.5f} {p.d:12.7f} {p.energy:14.8g}  {str(p.stable):>6}  {p.n_negative:5d}")
    for f in br.folds:
        print(f"  fold     {key} = {f.value:.8f}  d = {f.d:.7f}  E = {f.energy:.8g}")
    for m in maxwell:
        print(f"  maxwell  {key} = {m.value:.8f}  E = {m.energy:.8g}  d: {m.d_from:.5f} -> {m.d_to:.5f}")
    if not br.folds:
        print("  single-valued: no folds")
    for target in (args.out, args.plot):
        if target:
            print(f"  wrote {target}")
    return 0


def _cmd_critical_width(args) -> int:
    from .critical import critical_width

    params = _parse_set(args.set)
    lo, hi = args.bracket
    cw = critical_width(args.scene, args.model, n=args.n, bracket=(lo, hi), params=params,
                        progress=not args.json, error_estimate=not args.no_error_estimate)
    data = cw.summary()
    if args.json:
        print(json.dumps({k: data[k] for k in ("model", "w", "k", "d", "n", "error_estimate",
                                                "seconds")}, allow_nan=True))
        return 0
    e = cw.error_estimate
    print(f"critical width ({cw.model}, n = {cw.n}): w = {_fmt(cw.w, e.get('w'))}")
    print(f"  cusp at k = {_fmt(cw.k, e.get('k'))}, d = {_fmt(cw.d, e.get('d'))}")
    print(f"  {len(cw.evaluations)} traces, {cw.seconds:.1f} s")
    return 0


def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    res = reproduce(args.out, quick=args.quick, progress=True)
    print(f"wrote {res['report'][0]} and {res['report'][1]} "
          f"({sum(res['timing_seconds'].values()):.0f} s)")
    for s in res["statements"]:
        print(f"  [{s['verdict']}] {s['statement']}")
    return 0


def _cmd_bench(args) -> int:
    from .bench import accuracy, format_tables

    if args.repeats < 1:
        raise InputError("--repeats must be >= 1")
    if args.ns is not None and any(n < 16 or n % 2 for n in args.ns):
        raise InputError("--ns takes even mesh sizes >= 16")
    res = accuracy(ns=args.ns, out_dir=args.out, quick=args.quick, repeats=args.repeats,
                   reference=args.reference, verbose=not args.json)
    if args.json:
        from .bench import json_clean
        print(json.dumps(json_clean(res), allow_nan=False))
    else:
        print(format_tables(res))
        print(f"\ntotal {res['seconds']:.1f}s; wrote {res['json']} and "
              + ", ".join(res.get("plots", {}).values()))
    return 0


def _cmd_scenes(args) -> int:
    from .scenes import SCENES

    for sc in SCENES.values():
        print(f"{sc.name}: {sc.description}  (ends: {sc.ends[0]}, {sc.ends[1]}; L = {sc.length:.6g})")
        for p in sc.params:
            default = "derived" if p.default is None else f"{p.default:g}"
            print(f"    {p.name:<6} = {default:<8} {p.doc}")
        for alias, (target, factor) in sc.aliases.items():
            print(f"    {alias:<6}   alias: {target} = {factor:g} * {alias}")
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, status 2
        raise InputError(message)


def build_parser() -> argparse.ArgumentParser:
    from .solving import DEFAULT_N

    parser = _Parser(prog="casshell", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("solve", help="one equilibrium with its error estimate and run time")
    p.add_argument("scene", help="scene name (see 'casshell scenes')")
    p.add_argument("--model", default="large-bending", help="classical | large-bending")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a scene parameter (repeatable)")
    p.add_argument("--n", type=int, default=DEFAULT_N, help="mesh intervals (even)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="save the whole solution as JSON to this file")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="skip the coarse-mesh solve that gives the error estimate")
    p.set_defaults(func=_cmd_solve)

    p = sub.add_parser("trace", help="follow equilibria in one parameter: folds, stability, Maxwell points")
    p.add_argument("scene")
    p.add_argument("--model", default="large-bending", help="classical | large-bending")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--param", default="k", help="continuation parameter (default k)")
    p.add_argument("--start", type=float, default=0.0)
    p.add_argument("--stop", type=float, default=12.0)
    p.add_argument("--n", type=int, default=DEFAULT_N, help="mesh intervals (even)")
    p.add_argument("--method", default="arclength", help="arclength | natural")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="write the JSON result to this file")
    p.add_argument("--plot", help="write the (parameter, d) diagram to this image file")
    p.set_defaults(func=_cmd_trace)

    p = sub.add_parser("critical-width", help="bend width where the (k, d) curve becomes multivalued")
    p.add_argument("scene")
    p.add_argument("--model", default="large-bending", help="classical | large-bending")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--n", type=int, default=DEFAULT_N, help="mesh intervals (even)")
    p.add_argument("--bracket", type=float, nargs=2, default=(0.4, 0.8), metavar=("LO", "HI"))
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="skip the coarse-mesh repetition that gives the error estimate")
    p.set_defaults(func=_cmd_critical_width)

    p = sub.add_parser("reproduce", help="rebuild the paper's Volvox results (section IV, Fig. 3) and a report")
    p.add_argument("--out", default="casshell-out", help="output folder (default casshell-out/)")
    p.add_argument("--quick", action="store_true", help="coarse settings, under a minute")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("bench", help="benchmarks: 'accuracy' (error against run time)")
    p.add_argument("which", choices=("accuracy",), help="which benchmark")
    p.add_argument("--quick", action="store_true", help="n up to 800 only")
    p.add_argument("--out", default="benchmarks/results", help="folder for JSON and plots")
    p.add_argument("--reference", choices=("bvp", "minimiser"), default="bvp")
    p.add_argument("--repeats", type=int, default=3, help="timed solves per point (median)")
    p.add_argument("--ns", type=int, nargs="*", default=None, help="mesh sizes")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("scenes", help="list the built-in scenes and their parameters")
    p.set_defaults(func=_cmd_scenes)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except CasshellError as exc:
        if debug:
            raise
        print(f"casshell: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("casshell: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
