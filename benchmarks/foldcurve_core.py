"""The fold and Maxwell curves followed by the continuation core against the previous
walks: point by point, and their cost, in one run, interleaved.

The code to compare against is a checkout of the previous version (``--old``, a
directory whose ``casshell`` is imported with PYTHONPATH set to it).  Each case runs the
new code and the old code in subprocesses, alternately (new, old, new, old: the two
timings of each are kept).  The new curve's points are then checked in the old code at
the same place: a fold-curve point at the same branch coordinate c (d or r) by the old
secant search in param2 (on every mesh level, from the fine value, and extrapolated by
the old rule), a Maxwell point at the same param2 by the old secant search in k; and
the cusp, the ends and the folds at fixed widths are compared directly.

Run:  python benchmarks/foldcurve_core.py --old /path/to/previous/checkout [--quick]
Writes benchmarks/results/foldcurve_core.json.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"


def _fold_case(case):
    import casshell

    kw = dict(n=case["n"], levels=case["levels"], lo=case["lo"], hi=case["hi"])
    t = time.perf_counter()
    fc = casshell.fold_curve("volvox", case["model"], **kw)
    sec = time.perf_counter() - t
    fine = [q for piece in fc._fine for q in piece]
    pts = [{"coord": q.coord, "c": q.at(q.coord), "d": q.d, "k": q.k, "v2": q.v2,
            "piece": p.piece, "value": p.value, "value2": p.value2,
            "err_value": p.error.value, "err_value2": p.error.value2}
           for q, p in zip(fine, fc.points)]
    c = fc.cusp
    folds = {str(w): fc.folds_at(w) for w in case.get("widths", ())}
    return {"seconds": sec, "points": pts, "ends": fc.ends, "probes": fc._family.probes,
            "cusp": {"d": c.d, "value": c.value, "value2": c.value2, "err_value": c.error.value,
                     "err_value2": c.error.value2, "err_d": c.error.d},
            "folds_at": folds}, fc


def _old_check_fold(case, fc, new_points):
    """In the old code: the fold at each new point's c, on every level, extrapolated."""
    from casshell.continuation import foldcurve as old
    from casshell.problem.models import get_model
    from casshell.problem.scenes import get_scene

    sc, md = get_scene("volvox"), get_model(case["model"])
    fams = [fc._family] + [old.ShellFamily(sc, md, "k", "w", {}, case["n"], j)
                           for j in range(1, case["levels"])]
    fine = [q for piece in fc._fine for q in piece]
    out = []
    for p in new_points:
        same = [q for q in fine if q.coord == p["coord"]] or fine
        seed = min(same, key=lambda q: abs(q.at(p["coord"]) - p["c"]) + abs(q.v2 - p["v2"]))
        chain = []
        q = old._fold_at(fams[0], p["c"], p["v2"], p["v2"] + 1e-6, seed, coord=p["coord"])
        if q is None:
            q = old._fold_at(fams[0], p["c"], seed.v2, seed.v2 + 1e-4, seed, coord=p["coord"])
        if q is None:
            out.append(None)
            continue
        chain.append(q)
        for fam in fams[1:]:
            prev = chain[-1]
            r = old._fold_at(fam, p["c"], prev.v2, prev.v2 + 1e-6, prev, coord=p["coord"],
                             tol=old._COARSE_TOL)
            if r is None:
                break
            chain.append(r)
        pt = old._point(chain)
        out.append({"k": q.k, "v2": q.v2, "value": pt.value, "value2": pt.value2,
                    "levels": len(chain)})
    return out


def _maxwell_case(case):
    import casshell

    t = time.perf_counter()
    mc = casshell.maxwell_curve("volvox", case["model"], n=case["n"], levels=case["levels"],
                                lo=case["lo"], hi=case["hi"])
    sec = time.perf_counter() - t
    pts = [{"value": p.value, "value2": p.value2, "value_mesh": p.value_mesh,
            "err_value": p.error.value, "d_low": p.d_low, "d_high": p.d_high}
           for p in mc.points]
    return {"seconds": sec, "points": pts, "ends": mc.ends}, mc


def _old_check_maxwell(case, mc, new_points):
    """In the old code: the Maxwell point at each new point's param2, on every level."""
    from casshell.continuation import maxwell as old
    from casshell.problem.models import get_model
    from casshell.problem.scenes import get_scene
    from casshell.solvers.extrapolation import extrapolate

    sc, md = get_scene("volvox"), get_model(case["model"])
    fams = [old.ShellFamily(sc, md, "k", "w", {}, case["n"], j) for j in range(case["levels"])]
    br = old.trace(sc, md, "k", 0.0, 12.0, n=case["n"], params={"w": case["through"]},
                   levels=1, progress=False, contact=False)
    m = old.maxwell_points(br)[0]
    lv = fams[0].context(case["through"])
    import numpy as np
    sts = []
    for d in (m.d_from, m.d_to):
        i = int(np.argmin([abs(p.d - d) + abs(p.value - m.value) for p in br.points]))
        x, lam = br.states[i]
        sts.append(lv.at_value(np.append(lv.system.kkt.z_from(x, lam), 0.0), m.value))
    levs = [lv.level(st) for st in sts]
    order = np.argsort([q.d for q in levs])
    seed = old._Pair(case["through"], m.value, math.nan, tuple(levs[i].d for i in order),
                     tuple(sts[i] for i in order), lv)
    seed = old._pair_at(fams[0], case["through"], seed, m.value, m.value + 1e-5)
    out = []
    # from the start outwards both ways, each from the last (the old walk's seeding)
    idx = sorted(range(len(new_points)), key=lambda i: new_points[i]["value2"])
    i0 = min(idx, key=lambda i: abs(new_points[i]["value2"] - case["through"]))
    res = [None] * len(new_points)
    for side in (idx[idx.index(i0):], idx[:idx.index(i0) + 1][::-1]):
        last = seed
        for i in side:
            p = new_points[i]
            q = old._pair_at(fams[0], p["value2"], last, p["value_mesh"], p["value_mesh"] + 1e-5)
            if q is None:
                continue
            chain = [q]
            for fam in fams[1:]:
                prev = chain[-1]
                r = old._pair_at(fam, prev.v2, prev, prev.k, prev.k + 1e-5, 1e-10)
                if r is None:
                    break
                chain.append(r)
            res[i] = {"k": q.k, "value": extrapolate([c.k for c in chain])[0],
                      "levels": len(chain)}
            last = q
    out = res
    return out


def worker(spec_file):
    spec = json.loads(Path(spec_file).read_text())
    case = spec["case"]
    if case["kind"] == "fold":
        res, obj = _fold_case(case)
        if spec.get("check") is not None:
            res["check"] = _old_check_fold(case, obj, spec["check"])
    else:
        res, obj = _maxwell_case(case)
        if spec.get("check") is not None:
            res["check"] = _old_check_maxwell(case, obj, spec["check"])
    print("RESULT " + json.dumps(res))


def _run(path, case, check=None):
    spec = Path(os.environ.get("TMPDIR", "/tmp")) / f"foldcurve_core_{os.getpid()}.json"
    spec.write_text(json.dumps({"case": case, "check": check}))
    env = dict(os.environ, PYTHONPATH=str(path))
    out = subprocess.run([sys.executable, __file__, "--worker", str(spec)], env=env,
                         capture_output=True, text=True, check=True)
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def _largest(pairs):
    finite = [(abs(a - b), a, b) for a, b in pairs if a is not None and b is not None
              and math.isfinite(a) and math.isfinite(b)]
    return max(finite)[0] if finite else math.nan


def compare(old_path, case):
    new1 = _run(ROOT, case)
    old1 = _run(old_path, case, check=new1["points"])
    new2 = _run(ROOT, case)
    old2 = _run(old_path, case)
    chk = old1["check"]
    row = {"case": case, "seconds_new": [new1["seconds"], new2["seconds"]],
           "seconds_old": [old1["seconds"], old2["seconds"]],
           "points_new": len(new1["points"]), "points_old": len(old1["points"]),
           "ends_new": new1["ends"], "ends_old": old1["ends"],
           "unchecked": sum(c is None for c in chk)}
    row["ratio_new_over_old"] = min(row["seconds_new"]) / min(row["seconds_old"])
    pairs = [(p, c) for p, c in zip(new1["points"], chk) if c is not None]
    if case["kind"] == "fold":
        row["probes_new"], row["probes_old"] = new1["probes"], old1["probes"]
        row["largest_fine_dv2"] = _largest([(p["v2"], c["v2"]) for p, c in pairs])
        row["largest_fine_dk"] = _largest([(p["k"], c["k"]) for p, c in pairs])
        full = [(p, c) for p, c in pairs if c["levels"] == case["levels"]]
        row["largest_value2"] = _largest([(p["value2"], c["value2"]) for p, c in full])
        row["largest_value"] = _largest([(p["value"], c["value"]) for p, c in full])
        if case["levels"] > 1:
            row["largest_value2_over_bar"] = max(
                (abs(p["value2"] - c["value2"]) / p["err_value2"] for p, c in full
                 if p["err_value2"] and math.isfinite(p["err_value2"])), default=math.nan)
        cn, co = new1["cusp"], old1["cusp"]
        row["cusp_new"], row["cusp_old"] = cn, co
        row["cusp_diff"] = {k: abs(cn[k] - co[k]) for k in ("d", "value", "value2")}
        row["folds_at"] = {}
        for w, fn in new1["folds_at"].items():
            fo = old1["folds_at"][w]
            row["folds_at"][w] = {"new": fn, "old": fo, "largest_dk": max(
                (min(abs(k - k2) for _, k2 in fo) for _, k in fn), default=math.nan)
                if fo else None}
    else:
        row["largest_mesh_dk"] = _largest([(p["value_mesh"], c["k"]) for p, c in pairs])
        full = [(p, c) for p, c in pairs if c["levels"] == case["levels"]]
        row["largest_value"] = _largest([(p["value"], c["value"]) for p, c in full])
        if case["levels"] > 1:
            row["largest_value_over_bar"] = max(
                (abs(p["value"] - c["value"]) / p["err_value"] for p, c in full
                 if p["err_value"] and math.isfinite(p["err_value"])), default=math.nan)
        row["w_range_new"] = [new1["points"][0]["value2"], new1["points"][-1]["value2"]]
        row["w_range_old"] = [old1["points"][0]["value2"], old1["points"][-1]["value2"]]
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", help="a checkout of the previous version")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="n = 100 and 200, one level only")
    ap.add_argument("--kind", choices=("fold", "maxwell", "both"), default="both")
    ap.add_argument("--out", default=str(RESULTS / "foldcurve_core.json"))
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker)
    cases = []
    for model in ("classical", "large-bending"):
        for n, levels in ((100, 1), (200, 1)) + (() if args.quick else ((400, 3),)):
            if args.kind in ("fold", "both"):
                cases.append({"kind": "fold", "model": model, "n": n, "levels": levels,
                              "lo": 0.5, "hi": 0.92, "widths": (0.6, 0.7, 0.8, 0.9)})
            if args.kind in ("maxwell", "both"):
                cases.append({"kind": "maxwell", "model": model, "n": n, "levels": levels,
                              "lo": 0.5, "hi": 0.92, "through": 0.8})
    rows = []
    for case in cases:
        row = compare(Path(args.old), case)
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items()
                          if k not in ("folds_at", "ends_new", "ends_old", "case")}), flush=True)
        print("  case", case, "ends new", [(e.get("reason"), e.get("value2", e.get("w")))
                                          for e in row["ends_new"]],
              "old", [(e.get("reason"), e.get("value2", e.get("w"))) for e in row["ends_old"]],
              flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"cases": rows}, indent=1, default=float))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
