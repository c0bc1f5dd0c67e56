"""Command line: ``casshell reproduce``, ``solve``, ``trace``, ``equilibria``,
``stability``, ``solve3d``, ``critical-width``, ``folds``, ``sweep``, ``phase``, ``bench``,
``scenes``.

Every user mistake (unknown parameter, bad value, constriction, ...) prints one line
``casshell: error: ...`` and exits with status 2; ``--debug`` shows the traceback.
A solve that did not converge exits with status 1; an interrupt (Ctrl-C) with 130, a
closed output pipe (``casshell ... | head``) quietly with 141.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..errors import CasshellError, InputError
from ..files import check_writable

__all__ = ["main", "build_parser"]


def _parse_set(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise InputError(f"--set expects NAME=VALUE, not {item!r}")
        key = key.strip()
        if key in out:
            raise InputError(f"--set {key} is given twice ({out[key]} and {value.strip()})")
        out[key] = value.strip()
    return out


def _plus_minus() -> str:
    """The sign for error bars: "±" where the output's encoding has it, else "+/-"."""
    try:
        "±".encode(getattr(sys.stdout, "encoding", None) or "ascii")
        return "±"
    except (LookupError, UnicodeEncodeError):
        return "+/-"


def _fmt(x: float | None, err: float | None = None) -> str:
    if x is None:
        return "n/a"
    if err is None or not math.isfinite(err):
        return f"{x:.10g}"
    return f"{x:.10g}  ({_plus_minus()} {err:.1e})"


def _print_solution(sol) -> None:
    s = sol.summary()
    err = s["error"]
    print(f"scene {s['scene']}  model {s['model']}  n = {s['n']}")
    print("params  " + "  ".join(f"{k}={v:g}" for k, v in s["params"].items()))
    print(f"  converged      {s['converged']}  ({sol.status}, {s['iterations']} iterations)")
    print(f"  energy E       {_fmt(s['energy'], err['energy'])}   [{err['method']}]")
    print(f"    on the mesh  {_fmt(s['energy_mesh'], err['energy_mesh'])}")
    for part in ("stretch", "couple", "bend"):
        print(f"    {part:<12} {s['energy_split_mesh'][part]:.10g}")
    print(f"  displacement d {_fmt(s['d'], err['d'])}")
    print(f"    on the mesh  {_fmt(s['d_mesh'], err['d_mesh'])}")
    nneg = s["n_negative"]
    print("  stability      " + ("stable (a minimum)" if nneg == 0 else "undetermined" if nneg < 0
                                 else f"unstable ({nneg} negative eigenvalues of the reduced Hessian)"))
    print(f"  max |eta|      {s['max_abs_eta']:.6g}")
    if sol.contact is not None:
        c = sol.contact
        print(f"  contact        {c['in_contact']} node(s) in contact, total ring force "
              f"{c['force']:.6g}, largest pressure {float(max(c['pressure'], default=0.0)):.6g}")
        print(f"  min gap        {s['min_gap']:.3g} (the shape's own check; self-intersects: "
              f"{s['self_intersects']})")
    print(f"  solve time     {s['seconds'] * 1e3:.1f} ms")
    if s["message"]:
        print(f"  note: {s['message']}")


def _contact_options(p, help_on: str) -> None:
    """--contact / --no-contact; neither: the default of closed shells (contact only where
    the contact-free result passes through itself or the axis)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--contact", dest="contact", action="store_const", const=True, default=None,
                   help=help_on + " (default for closed shells: only where the contact-free "
                                  "result passes through itself or the axis)")
    g.add_argument("--no-contact", dest="contact", action="store_const", const=False,
                   help="no contact conditions, even where the sheet passes through itself")


def _cmd_solve(args) -> int:
    from ..results import to_json
    from ..solvers.cascade import solve

    check_writable(args.out)
    check_writable(args.plot)
    if args.plot:
        from ..viz.branches import check_image_path

        check_image_path(args.plot)
    sol = solve(args.scene, model=args.model, n=args.n, params=_parse_set(args.set),
                error_estimate=not args.no_error_estimate, solver=args.solver,
                contact=args.contact)
    if args.out:
        sol.save(args.out)
    if args.plot:
        from ..viz import save
        from ..viz.contact import contact_figure
        from ..viz.shapes import shape_figure

        save(contact_figure(sol) if sol.contact is not None else shape_figure(sol), args.plot)
    if args.json:
        print(to_json(sol.summary()))
    else:
        _print_solution(sol)
        if args.out:
            print(f"  saved to {args.out}")
    return 0 if sol.converged else 1


def _cmd_equilibria(args) -> int:
    from ..continuation.deflation import equilibria
    from ..results import to_json

    if args.profile:
        from ..viz.branches import check_image_path

        check_writable(args.profile)
        check_image_path(args.profile)
    res = equilibria(args.scene, model=args.model, n=args.n, params=_parse_set(args.set),
                     levels=args.levels)
    if args.profile:
        from ..continuation.profile import energy_profile
        from ..viz import save
        from ..viz.landscape import landscape_figure

        save(landscape_figure(energy_profile(args.scene, args.model, args.n,
                                             params=_parse_set(args.set), found=res)),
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


def _cmd_stability(args) -> int:
    from ..azimuthal.modes import stability, stability_along
    from ..results import to_json

    modes = range(0, args.modes + 1)
    params = _parse_set(args.set)
    if args.trace is not None:
        from ..continuation.trace import trace

        k0, k1 = args.trace
        br = trace(args.scene, args.model, "k", k0, k1, n=args.n, params=params, levels=1,
                   contact=False)
        res = stability_along(br, modes)
        if args.json:
            print(to_json(res.to_dict()))
            return 0
        print(f"{br.scene.name}, {br.model.name}, k = {k0:g} ... {k1:g}, n = {br.n}: modes "
              f"m = 0 ... {args.modes} at {len(res.points)} points ({res.seconds:.1f} s); "
              f"mode 0 has the axisymmetric inertia everywhere: {res.m0_matches}")
        print(f"  {'k':>9} {'d':>9} {'axisym':>6}  " + " ".join(f"{'m=' + str(m):>10}" for m in res.modes))
        step = max(1, len(res.points) // 30)
        for i, r in enumerate(res.points):
            if i % step == 0 or i == len(res.points) - 1:
                cells = (" ".join(f"{r['lowest'][m]:+10.4f}" + ("*" if r["negative"][m] else " ")
                                  for m in res.modes) if r["negative"] is not None
                         else "not examined (no equilibrium of the modes' discretisation nearby)")
                print(f"  {r['value']:9.5f} {r['d']:9.5f} {r['n_negative']:6d}  {cells}")
        f = res.first
        print(f"  (* : negative eigenvalues; {res.unexamined} of {len(res.points)} points not "
              f"examined)")
        print("  no mode m >= 1 goes unstable" if f is None else
              f"  first unstable mode m >= 1: m = {f['m']} at k = {f.get('value', f['value_point']):.6g}"
              f", d = {f.get('d', f['d_point']):.6g}")
        return 0
    from ..solvers.cascade import solve

    sol = solve(args.scene, args.model, n=args.n, params=params, contact=False)
    st = stability(sol, modes)
    if args.json:
        print(to_json(st.to_dict()))
        return 0 if sol.converged else 1
    print(f"{st.scene.name}, {st.model.name}, n = {st.n}: axisymmetric inertia "
          f"{st.n_negative_axisymmetric}; modes m = 0 ... {args.modes} ({st.seconds:.1f} s)")
    for sp in st.modes:
        rigid = "  rigid motions " + ", ".join(f"{k} {v:.1e}" for k, v in sp.rigid.items()) \
            if sp.rigid else ""
        print(f"  m = {sp.m}: {sp.n_negative} negative; smallest eigenvalues "
              + " ".join(f"{v:+.6f}" for v in sp.eigenvalues[:5]) + rigid)
    print("  stable against every mode examined" if st.stable else
          f"  unstable; critical mode m = {st.critical_m}" if st.critical_m is not None else
          "  stability undetermined (an inertia could not be computed)")
    return 0 if sol.converged else 1


def _cmd_solve3d(args) -> int:
    from ..results import to_json
    from ..solid import compare_shells, solve3d, trace3d

    params = _parse_set(args.set)
    if args.out:
        check_writable(args.out)
    if args.trace is not None:
        if "k" in params:
            raise InputError("--trace follows k: do not --set it too")
        k0, k1, step = args.trace
        tr = trace3d(args.scene, params, "k", k0, k1, step, ns=args.ns, nz=args.nz,
                     faces=args.faces, pressure=args.pressure, progress=None)
        if args.out:
            Path(args.out).write_text(to_json(tr.to_dict()))
        if args.json:
            print(to_json(tr.to_dict()))
            return 0
        print(f"{tr.scene.name}, 3D, k = {k0:g} ... {k1:g}, {tr.ns} x {tr.nz} elements "
              f"({tr.seconds:.1f} s; {tr.stopped})")
        print(f"  {'k':>8} {'d':>10} {'energy':>12} {'negative':>8} {'face stretch':>12}  where")
        for q in tr.points:
            print(f"  {q['value']:8.4f} {q['d']:10.6f} {q['energy']:12.8f} {q['n_negative']:8d} "
                  f"{q['face_stretch']:12.4f}  {q['face']} face, s = {q['face_s']:.3f}")
        for f in tr.folds:
            print(f"  fold at k = {f['value']:.5f}, d = {f['d']:.5f} (smallest stretch "
                  f"{f['smallest_stretch']:.4f})")
        o, c = tr.onset, tr.crease
        neg = [q["n_negative"] for q in tr.points]
        if o is not None:
            where = (f" (mode at s = {o['mode']['s']:.3f}, xi = {o['mode']['xi']:+.2f})"
                     if o["mode"].get("s") is not None else "")
            print(f"  discrete inertia: the reduced Hessian first has a negative eigenvalue at "
                  f"k = {o['value']:.4f}" + ("" if o["located"] else " (not located to tol)")
                  + where + "; mixed elements have spurious mesh-scale modes at large "
                  "compression (docs/model.md, 7f): check it on other meshes")
        elif neg and neg[0] > 0:
            print("  discrete inertia: negative eigenvalues already at the first point")
        elif any(v < 0 for v in neg):
            print("  discrete inertia: undetermined at some points")
        else:
            print("  discrete inertia: zero at every point")
        print("  no face reaches the creasing stretch" if c is None else
              f"  a face is below the creasing stretch {c['threshold']:g} already at the first "
              f"point" if c.get("at_start") else
              f"  a face reaches the creasing stretch {c['threshold']:g} at k = {c['value']:.4f}, "
              f"d = {c['d']:.4f} ({c['face']} face, s = {c['face_s']:.3f})")
        return 0
    res = solve3d(args.scene, params, ns=args.ns, nz=args.nz, faces=args.faces,
                  pressure=args.pressure, error_estimate=not args.no_error_estimate)
    cmp = compare_shells(res) if args.compare else None
    if args.out:
        res.save(args.out)
    if args.json:
        out = {"d": res.d, "energy": res.energy, "error": res.error, "stable": res.stable,
               "n_negative": res.n_negative, "mesh": {"ns": res.ns, "nz": res.nz,
                                                      "faces": res.faces, "pressure": res.pressure},
               "smallest_stretch": res.smallest_stretch, "levels": res.levels,
               "params": res.params, "seconds": res.seconds}
        if cmp is not None:
            out["shells"] = cmp
        print(to_json(out))
        return 0
    print(f"{res.scene.name}, 3D incompressible neo-Hookean, {res.ns} x {res.nz} Q2 elements "
          f"({res.faces} faces, {res.pressure} pressure; {res.seconds:.1f} s)")
    print(f"  d       {res.d:.8f} +- {res.error['d']:.1e}")
    print(f"  energy  {res.energy:.10f} +- {res.error['energy']:.1e}")
    print("  discrete inertia " + ("0 (a minimum of the discrete problem)" if res.n_negative == 0
                                   else "undetermined" if res.n_negative < 0 else
                                   f"{res.n_negative} negative eigenvalues (mixed elements have "
                                   "spurious mesh-scale modes at large compression: "
                                   "docs/model.md, 7f)"))
    print(f"  smallest principal stretch {res.smallest_stretch:.4f}")
    if cmp is not None:
        for model in ("classical", "large-bending"):
            q = cmp[model]
            print(f"  {model:13s} d {q['d']:.8f} ({q['d_minus_3d']:+.2e} +- {q['d_bar']:.1e}), "
                  f"energy {q['energy']:.10f} ({q['energy_minus_3d']:+.2e} +- {q['energy_bar']:.1e}), "
                  f"midlines {q['midline_distance']:.1e} apart")
    return 0


def _cmd_trace(args) -> int:
    from ..continuation.analysis import lowest_path, maxwell_points
    from ..continuation.trace import trace
    from ..results import to_json

    from ..continuation import events

    params = _parse_set(args.set)
    if args.param in params:
        raise InputError(f"--set {args.param}=... conflicts with --param {args.param}")
    check_writable(args.out)
    check_writable(args.plot)
    if args.plot:
        from ..viz.branches import check_image_path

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
    br = trace(scene, model, args.param, args.start, args.stop, n=args.n,
               params=params or None, method=args.method, progress=not args.json,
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
        from ..viz import branches as plots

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
        print(f"  fold     {key} = {_fmt(f.value, f.error.value)}  d = {_fmt(f.d, f.error.d)}"
              f"  E = {f.energy:.8g}")
    for b in br.bifurcations:
        kind = "meets a crossing branch" if b.turns else "a branch crosses"
        print(f"  bifurcation {key} = {_fmt(b.value, b.error.value)}  d = {_fmt(b.d, b.error.d)}"
              f"  n_neg {b.n_negative[0]} -> {b.n_negative[1]}: {kind} (casshell.switch_branch)")
    for m in maxwell:
        print(f"  maxwell  {key} = {_fmt(m.value, m.error.value)}  E = {m.energy:.8g}  "
              f"d: {m.d_from:.5f} -> {m.d_to:.5f}")
    if not br.folds:
        print("  single-valued: no folds")
    for target in (args.out, args.plot):
        if target:
            print(f"  wrote {target}")
    return status


def _cmd_critical_width(args) -> int:
    from ..continuation.critical import critical_width
    from ..results import to_json

    params = _parse_set(args.set)
    for name in ("w", "k"):
        if name in params:
            raise InputError(f"--set {name}=... conflicts with the critical-width search, which "
                             f"varies {name}")
    lo, hi = args.bracket
    cw = critical_width(args.scene, args.model, n=args.n, bracket=(lo, hi), params=params,
                        progress=not args.json, error_estimate=not args.no_error_estimate)
    data = cw.summary()
    if args.json:
        print(to_json({k: data[k] for k in ("model", "w", "k", "d", "n", "error_estimate",
                                             "seconds")}))
        return 0
    e = cw.error_estimate
    print(f"critical width ({data['model']}, n = {cw.n}): w = {_fmt(cw.w, e.get('w'))}")
    print(f"  cusp at k = {_fmt(cw.k, e.get('k'))}, d = {_fmt(cw.d, e.get('d'))}")
    print(f"  {len(cw.evaluations)} traces, {cw.seconds:.1f} s")
    return 0


def _numbers(items: dict[str, str]) -> dict[str, float]:
    out = {}
    for k, v in items.items():
        try:
            out[k] = float(v)
        except ValueError:
            raise InputError(f"--set {k}={v}: not a number") from None
    return out


def _cmd_folds(args) -> int:
    from ..continuation.foldcurve import cusp_curve, fold_curve
    from ..continuation.maxwell import maxwell_curve
    from ..results import to_json

    params = _numbers(_parse_set(args.set))
    fc = fold_curve(args.scene, args.model, args.param, args.param2, through=args.through,
                    lo=args.lo, hi=args.hi, step=args.step, n=args.n, levels=args.levels,
                    params=params)
    data = fc.summary()
    mc = cc = None
    if args.maxwell:
        mc = maxwell_curve(args.scene, args.model, args.param, args.param2,
                           through=args.through, lo=args.lo, hi=args.hi, n=args.n,
                           levels=args.levels, params=params)
        data["maxwell"] = mc.summary()
    if args.param3:
        if not args.values:
            raise InputError("--param3 needs --values START:STOP:STEP or V1,V2,...")
        from ..sweeps.grid import parse_range

        _, values = parse_range(f"{args.param3}={args.values}", "--values")
        cc = cusp_curve(args.scene, args.model, args.param, args.param2, args.param3,
                        values, through=args.through, n=args.n, levels=args.levels,
                        params=params)
        data["cusps"] = cc.summary()
    if args.out:
        from ..results import write_json

        write_json(args.out, data)
    if args.json:
        print(to_json(data))
        return 0
    c = fc.cusp
    print(f"fold curve ({fc.model.name}, {args.param} over {args.param2}, n = {fc.n}, "
          f"{fc.levels} meshes): {len(fc.points)} points in {fc.pieces} piece(s), "
          f"{fc.seconds:.1f} s")
    if c is not None:
        e = c.error
        print(f"  cusp at {args.param2} = {_fmt(c.value2, e.get('value2'))}, {args.param} = "
              f"{_fmt(c.value, e.get('value'))}, d = {_fmt(c.d, e.get('d'))}")
    else:
        print("  no cusp in the range")
    for p in fc.points:
        print(f"  [{p.piece}] d = {p.d:.6f}  {args.param} = {_fmt(p.value, p.error.get('value'))}  "
              f"{args.param2} = {_fmt(p.value2, p.error.get('value2'))}")
    for e in fc.ends:
        print(f"  piece {e['piece']} ends ({e['reason']}) at {args.param2} = {e['value2']:.6f}, "
              f"d = {e['d']:.6f}")
    if mc is not None:
        print(f"Maxwell curve: {len(mc.points)} points, {mc.seconds:.1f} s; ends: "
              + ", ".join(f"{e['side']} {e['reason']} at {args.param2} = {e[args.param2]:.6f}"
                          for e in mc.ends))
        for p in mc.points:
            print(f"  {args.param2} = {p.value2:.6f}  {args.param} = "
                  f"{_fmt(p.value, p.error.get('value'))}  E = {p.energy:.8g}  "
                  f"d = {p.d_low:.5f} | {p.d_high:.5f}")
    if cc is not None:
        print(f"cusp in {args.param3}: {cc.seconds:.1f} s; ends: "
              + ", ".join(f"{e['side']} {e['reason']}" for e in cc.ends))
        for v, q in zip(cc.values, cc.cusps):
            print(f"  {args.param3} = {v:g}  " + ("not found" if q is None else
                  f"{args.param2} = {_fmt(q.value2, q.error.get('value2'))}  "
                  f"{args.param} = {_fmt(q.value, q.error.get('value'))}"))
    if args.out:
        print(f"  wrote {args.out}")
    return 0


def _cmd_sweep(args) -> int:
    from ..sweeps.grid import parse_range
    from ..sweeps.runner import sweep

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
    try:
        start, stop = float(parts[0]), float(parts[1])
        step = float(parts[2]) if len(parts) == 3 else None
    except ValueError:
        raise InputError(f"--trace {args.trace!r}: start, stop and step must be numbers") from None
    params = _numbers(_parse_set(args.set))
    sw = sweep(args.scene, args.model, param.strip(), start, stop, over=over, step=step,
               params=params, n=args.n, out=args.out, store=args.store,
               scheduler=args.scheduler, workers=args.workers, progress=True,
               retry_failed=args.retry_failed,
               trace_options={} if args.levels is None else {"levels": args.levels})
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
        from ..viz.phase import plot_phase

        plot_phase(sw.dataset, path=args.plot)
        print(f"  wrote {args.plot}")
    return 1 if q["failed_total"] or q["lost"] else 0


def _cmd_phase(args) -> int:
    from ..sweeps.runner import load_sweep
    from ..viz.phase import plot_phase

    sw = load_sweep(args.file)
    plot_phase(sw.dataset, x=args.x, path=args.out)
    print(f"wrote {args.out}")
    return 0


def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    res = reproduce(args.out, quick=args.quick, progress=True)
    print(f"wrote {res['report'][0]} and {res['report'][1]} "
          f"({sum(res['timing_seconds'].values()):.0f} s)")
    for s in res["statements"]:
        print(f"  [{s['verdict']}] {s['statement']}")
    return 0


def benchmarks_folder() -> Path:
    """The source checkout's benchmarks/ folder (the benchmarks are not installed)."""
    root = Path(__file__).resolve().parents[2] / "benchmarks"
    if not (root / "accuracy.py").is_file():
        raise InputError("casshell bench runs the scripts of a source checkout's benchmarks/ "
                         "folder, which this installation does not have")
    return root


def _cmd_bench(args) -> int:
    import runpy

    script = benchmarks_folder() / f"{args.which}.py"
    old = sys.argv
    sys.argv = [str(script), *args.rest]
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            return int(exc.code or 0)
        print(f"casshell: error: {exc.code}", file=sys.stderr)
        return 1
    finally:
        sys.argv = old
    return 0


def _cmd_cache(args) -> int:
    from .. import jit
    from ..results import to_json

    if args.action == "clear":
        count = jit.cache_clear(all_directories=args.all)
        print(f"removed {count} compiled libraries")
        return 0
    info = jit.cache_info()
    if args.json:
        print(to_json(info))
        return 0
    limit = info["max_bytes"]
    limit = "none" if not limit else f"{limit / 2**20:.0f} MiB"
    print(f"compiled-kernel cache {info['directory']}: {info['files']} files, "
          f"{info['bytes'] / 2**20:.1f} MiB (limit {limit}), {len(info['entries'])} entries")
    return 0


def _cmd_scenes(args) -> int:
    from ..problem.scenes import SCENES

    for sc in SCENES.values():
        print(f"{sc.name}: {sc.description}  (ends: {sc.ends[0]}, {sc.ends[1]}; L = {sc.length:.6g})")
        for p in sc.params:
            default = "derived" if p.default is None else f"{p.default:g}"
            print(f"    {p.name:<6} = {default:<8} {p.doc}")
        for alias, (target, factor) in sc.aliases.items():
            print(f"    {alias:<6}   alias: {target} = {factor:g} * {alias}")
    return 0


class _Parser(argparse.ArgumentParser):
    def __init__(self, *a, **kw):
        kw.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*a, **kw)

    def error(self, message):  # argparse's own usage errors: one line, status 2
        raise InputError(message)


def _common(p, models, scene_help="scene name (see 'casshell scenes')"):
    from ..solvers.cascade import DEFAULT_N

    p.add_argument("scene", help=scene_help)
    p.add_argument("--model", default="large-bending", choices=models, help="energy model")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a scene parameter (repeatable; 'casshell scenes' lists them)")
    p.add_argument("--n", type=int, default=DEFAULT_N, help="mesh intervals (even, >= 16)")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    from ..problem.models import MODELS

    models = tuple(MODELS)
    parser = _Parser(prog="casshell", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"casshell {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("solve", help="one equilibrium: extrapolated energy and d with error bars")
    _common(p, models)
    p.add_argument("--solver", default="newton", choices=("newton", "ipopt"),
                   help="Newton on the KKT equations (IPOPT where it fails), or IPOPT alone")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="save the whole solution as JSON to this file")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="one mesh only: plain second-order values, no error bars")
    _contact_options(p, "the sheet may not pass through itself or the axis (continuation "
                        "in k from 0 with contact; error bar from n/2); the file holds the "
                        "thickness and the contact pressure")
    p.add_argument("--plot", help="draw the shape (and with --contact the contact pressure) "
                                  "to this image file (.png, .pdf, .svg)")
    p.set_defaults(func=_cmd_solve)

    p = sub.add_parser("trace", help="follow equilibria in one parameter: folds, stability, Maxwell points")
    _common(p, models, scene_help="scene name (see 'casshell scenes'), or - with --from")
    p.set_defaults(model=None, n=None)  # default: large-bending, 400, or those of --from
    p.add_argument("--param", default="k", help="continuation parameter")
    p.add_argument("--start", type=float, default=None,
                   help="first value of the parameter (default 0, or that of --from)")
    p.add_argument("--from", dest="start_from", metavar="FILE",
                   help="start from a saved solution or branch (casshell solve/trace --out)")
    p.add_argument("--index", type=int, default=-1, help="with a branch --from: which point")
    p.add_argument("--levels", type=int, default=None, choices=(1, 2, 3),
                   help="nested meshes n, n/2, n/4 extrapolated (default 3; 1: one mesh)")
    p.add_argument("--stop-at-d", type=float, default=None, metavar="D",
                   help="stop where d reaches D")
    p.add_argument("--max-folds", type=int, default=None, metavar="N", help="stop after N folds")
    p.add_argument("--stop-on-contact", action="store_true",
                   help="stop at the first shape that passes through itself (no contact)")
    p.add_argument("--stop-at-eta", type=float, default=None, metavar="E",
                   help="stop where max|eta| reaches E")
    _contact_options(p, "the sheet may not pass through itself or the axis (one mesh, or "
                        "two with --levels 2)")
    p.add_argument("--stop", type=float, default=12.0, help="last value of the parameter")
    p.add_argument("--method", default="arclength", choices=("arclength", "natural"),
                   help="pseudo-arclength continuation (round folds) or IPOPT re-solves")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="write the branch (JSON, readable by Branch.load) to this file")
    p.add_argument("--plot", help="write the (parameter, d) diagram to this image file (.png, .pdf, .svg)")
    p.set_defaults(func=_cmd_trace)

    p = sub.add_parser("equilibria", help="all the equilibria at given parameters (deflation), "
                                          "with stability and error bars")
    _common(p, models)
    p.add_argument("--levels", type=int, default=3, choices=(1, 2, 3),
                   help="nested meshes n, n/2, n/4 extrapolated (default 3; 1: one mesh)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--profile", metavar="IMAGE",
                   help="draw the energy along d through the equilibria, with the barriers "
                        "(.png, .pdf, .svg)")
    p.set_defaults(func=_cmd_equilibria)

    p = sub.add_parser("stability", help="stability against non-axisymmetric modes m of an "
                                         "equilibrium, or along a branch in k (--trace)")
    _common(p, models)
    p.add_argument("--modes", type=int, default=5, metavar="M", help="modes m = 0 ... M (default 5)")
    p.add_argument("--trace", type=float, nargs=2, metavar=("K0", "K1"),
                   help="trace the branch from k = K0 to K1 (one mesh) and examine every point")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_stability)

    p = sub.add_parser("solve3d", help="the 3D incompressible neo-Hookean body: d and energy with "
                                       "error bars and stability, against the shell theories")
    p.add_argument("scene", help="scene name (see 'casshell scenes'; closed shells)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a scene parameter (repeatable)")
    p.add_argument("--ns", type=int, default=256, help="Q2 elements along the midline (even)")
    p.add_argument("--nz", type=int, default=8, help="Q2 elements across the thickness (even)")
    p.add_argument("--faces", default="intrinsic", choices=("intrinsic", "undeformed"),
                   help="faces at zeta0 = +-h0/2 (the paper's) or at zeta = +-t/2")
    p.add_argument("--pressure", default="P1disc", choices=("P1disc", "Q1"),
                   help="pressure space: Q2/P1 discontinuous or Taylor-Hood Q2/Q1")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="one mesh only, no error bars")
    p.add_argument("--compare", action="store_true",
                   help="also solve both shell theories and give their differences")
    p.add_argument("--trace", type=float, nargs=3, metavar=("K0", "K1", "STEP"),
                   help="follow k from K0 to K1 on one mesh: stability onset and creasing")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="save the result as JSON to this file")
    p.set_defaults(func=_cmd_solve3d)

    p = sub.add_parser("critical-width", help="bend width where the (k, d) curve becomes multivalued")
    _common(p, models)
    p.add_argument("--bracket", type=float, nargs=2, default=(0.4, 0.8), metavar=("LO", "HI"),
                   help="widths bracketing the critical one")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="skip the coarse-mesh repetition that gives the error estimate")
    p.set_defaults(func=_cmd_critical_width)

    p = sub.add_parser("folds", help="the fold curve in two parameters and its cusp")
    _common(p, models)
    p.set_defaults(model="classical")
    p.add_argument("--param", default="k", help="the parameter the branches are traced in")
    p.add_argument("--param2", default="w", help="the second parameter")
    p.add_argument("--through", type=float, default=0.8,
                   help="start at the two folds of the branch at this value of param2")
    p.add_argument("--lo", type=float, default=None, help="lowest param2 to follow")
    p.add_argument("--hi", type=float, default=0.9, help="highest param2 to follow")
    p.add_argument("--step", type=float, default=0.1, help="largest step along the curve")
    p.add_argument("--levels", type=int, default=3, choices=(1, 2, 3),
                   help="nested meshes (3: extrapolated with error bars)")
    p.add_argument("--maxwell", action="store_true",
                   help="also the Maxwell curve (equal energies of the two stable states)")
    p.add_argument("--param3", help="also the cusp as this third parameter varies (e.g. t)")
    p.add_argument("--values", help="values of --param3: START:STOP:STEP or V1,V2,...")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="write the curves as JSON to this file")
    p.set_defaults(func=_cmd_folds)

    p = sub.add_parser("sweep", help="trace over a grid of parameters on Dask (resumable; netCDF out)")
    p.add_argument("scene", help="scene name (see 'casshell scenes')")
    p.add_argument("--model", default="classical", choices=models + ("both",),
                   help="energy model, or both")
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
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("phase", help="phase diagram of a sweep file (coexisting equilibria, folds, Maxwell points)")
    p.add_argument("file", help="a netCDF file written by casshell sweep")
    p.add_argument("--x", default=None, help="the swept parameter on the horizontal axis")
    p.add_argument("--out", required=True, help="image file (.png, .pdf, .svg)")
    p.set_defaults(func=_cmd_phase)

    p = sub.add_parser("reproduce", help="rebuild the paper's Volvox results (section IV, Fig. 3) and a report")
    p.add_argument("--out", default="casshell-out", help="output folder")
    p.add_argument("--quick", action="store_true", help="coarse settings, under a minute")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("bench", help="run a benchmark script of the source checkout (benchmarks/)")
    p.add_argument("which", choices=("accuracy", "traces", "trace_vs_bvp", "extreme_cases",
                                     "setup_cost", "memory", "fuzz_campaign", "el_agreement",
                                     "solve_trace_timing", "sweep_scaling"),
                   help="which benchmark")
    p.add_argument("rest", nargs=argparse.REMAINDER,
                   help="the benchmark's own options (see 'casshell bench NAME --help')")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("cache", help="the disk cache of compiled kernels ($CASSHELL_CACHE)")
    p.add_argument("action", choices=("info", "clear"), help="show the cache, or empty it")
    p.add_argument("--all", action="store_true",
                   help="with clear: also other CasADi versions' and architectures' folders")
    p.add_argument("--json", action="store_true", help="with info: print one JSON object")
    p.set_defaults(func=_cmd_cache)

    p = sub.add_parser("scenes", help="list the built-in scenes and their parameters")
    p.set_defaults(func=_cmd_scenes)
    return parser


def _one_line_warnings() -> None:
    """casshell's warnings on the command line: one line each, without source lines."""
    import warnings

    from ..errors import CasshellWarning

    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, CasshellWarning):
            print(f"casshell: warning: {message}", file=file or sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show


BROKEN_PIPE = 141  # the exit status of a process ended by SIGPIPE (128 + 13)


def _tolerant_streams() -> None:
    """Characters the terminal's encoding lacks are escaped, not a UnicodeEncodeError."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError, OSError):
            pass


def _drop_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null, so that the flush at exit is
    quiet too."""
    import os

    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    _tolerant_streams()
    _one_line_warnings()
    try:
        if argv[:1] == ["--version"]:  # without building the parser (which loads CasADi)
            from .. import __version__

            print(f"casshell {__version__}")
            return 0
        args = build_parser().parse_args(argv)
        code = args.func(args)
        sys.stdout.flush()  # a reader that went away shows here, not at exit
        return code
    except CasshellError as exc:
        if debug:
            raise
        print(f"casshell: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("casshell: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # casshell ... | head: the reader has all it wanted
        _drop_stdout()
        return BROKEN_PIPE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
