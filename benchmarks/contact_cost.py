"""The cost of contact: traces with contact against the contact-free trace of the same
branch, and the results of this code against those of another (the old) code.

Volvox, k = 0 .. 8 at w = 0.8 and 0.9 (default n = 400 and levels), classical model (and
large-bending with --models), three traces measured in one process, interleaved over
--repeat rounds: contact=False, contact=True (one mesh) and the default (contact=None:
the contact-free trace, redone with contact on n and n/2 where it passes through the
sheet).  The ratios to the contact-free trace of the same round are the measure (the
machine is shared: absolute times are not), of the wall times and of the process's CPU
times (``cpu_ratio_*``: less disturbed by other processes on a shared machine).

With --old PATH (a source tree of casshell, default /work/main when it exists) the same
worker runs on that code in a subprocess too, alternating with this code's, and the
results are compared: fold locations (k and d), the first contact (k and d) and d at
the common values of k (each piece of the branch between folds interpolated by a cubic
spline in k), each change relative to its error bar (the n against n/2 difference of
the default trace).

Saves benchmarks/results/contact_cost.json.  Run from the repository root:

    python benchmarks/contact_cost.py [--repeat 1] [--models classical,large-bending]
        [--old /work/main | --no-old] [--widths 0.8,0.9] [--old-widths 0.8]
        [--old-json saved_old_worker_run.json] [--profile 0.8] [--target 2]

(a worker run alone: ``PYTHONPATH=tree python benchmarks/contact_cost.py --worker ...``
prints its JSON).  ``--profile W``: instead, the profile (CPU time) of one trace with
contact (one mesh, the first model, width W) on this code and on the old one, each in
its own process, the top functions by their own time and by their cumulative time.
``--target R``: analysis_cost.py's measure of the contact target (interleaved medians
of R repetitions, contact=True against contact=False, classical) in a process of this
code and one of the old, alternately for --repeat rounds (benchmarks/results/
contact_target.json).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT = os.path.join(HERE, "results", "contact_cost.json")
MODES = {"free": False, "contact": True, "default": None}


def _summary(br) -> dict:
    out = {"points": [[p.value, p.d, p.energy, p.n_negative, p.error.d] for p in br.points],
           "folds": [[f.value, f.d, f.error.value, f.error.d, f.after] for f in br.folds],
           "stopped": br.stopped, "n": br.n, "seconds": br.seconds}
    if br.contact is not None:
        out["events"] = [[e["kind"], e["value"], e["d"], (e.get("error") or {}).get("value"),
                          (e.get("error") or {}).get("d")] for e in br.contact.get("events", [])]
        out["auto"] = br.contact.get("auto")
    return out


def worker(models, widths, repeat) -> dict:
    """Times and summaries of the three traces per branch, interleaved (run in the
    process of the code measured)."""
    import casshell

    warnings.simplefilter("ignore")
    casshell.trace("volvox", "classical", "k", 0, 1, params={"w": 0.8}, n=100, contact=False,
                   progress=False)  # compiled kernels loaded before any timing
    res = {"casshell": os.path.dirname(casshell.__file__), "rounds": []}
    for r in range(repeat):
        row = {}
        for model in models:
            for w in widths:
                for mode, contact in MODES.items():
                    t, c = time.perf_counter(), time.process_time()
                    br = casshell.trace("volvox", model, "k", 0, 8,
                                        params={"w": w}, contact=contact,
                                        progress=False)
                    s = _summary(br)
                    s["wall"] = time.perf_counter() - t
                    s["cpu"] = time.process_time() - c
                    row[f"{model}/{w}/{mode}"] = s
                    print(f"  {model} w={w} {mode}: {s['wall']:.2f} s, {len(br.points)} points",
                          file=sys.stderr, flush=True)
        res["rounds"].append(row)
    return res


def profile(model: str, w: float, top: int = 25) -> str:
    """The cProfile (process CPU time) of one trace with contact after a warm-up one,
    as text: the top functions by own time and by cumulative time."""
    import cProfile
    import io
    import pstats

    import casshell

    warnings.simplefilter("ignore")
    run = lambda: casshell.trace("volvox", model, "k", 0, 8, w=w, contact=True,  # noqa: E731
                                 progress=False)
    run()
    pr = cProfile.Profile(time.process_time)
    pr.enable()
    br = run()
    pr.disable()
    out = io.StringIO()
    out.write(f"{os.path.dirname(casshell.__file__)}: {model} w = {w:g}, "
              f"{len(br.points)} points\n")
    st = pstats.Stats(pr, stream=out)
    st.sort_stats("tottime").print_stats(top)
    st.sort_stats("cumulative").print_stats(top)
    return out.getvalue()


def target(widths, repeat: int) -> dict:
    """analysis_cost.py's measure of the contact target (issue 28): per width, one
    warm-up of each, then the trace with contact (``contact=True``, the package
    default otherwise) and the contact-free trace of the same branch alternately
    ``repeat`` times, the ratio of the medians; wall and process CPU times."""
    import statistics

    import casshell

    warnings.simplefilter("ignore")

    def timed(contact):
        t, c = time.perf_counter(), time.process_time()
        casshell.trace("volvox", "classical", "k", 0.0, 8.0, w=w, contact=contact,
                       progress=False)
        return time.perf_counter() - t, time.process_time() - c

    out = {"casshell": os.path.dirname(casshell.__file__)}
    for w in widths:
        timed(True), timed(False)
        a, b = [], []
        for _ in range(repeat):
            a.append(timed(True))
            b.append(timed(False))
        med = lambda xs, i: statistics.median(x[i] for x in xs)  # noqa: E731
        out[f"{w:g}"] = {"contact": a, "free": b, "ratio": med(a, 0) / med(b, 0),
                         "cpu_ratio": med(a, 1) / med(b, 1)}
    return out


def _run(tree, models, widths, repeat) -> dict:
    env = dict(os.environ, PYTHONPATH=tree)
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--models", ",".join(models),
           "--widths", ",".join(map(str, widths)), "--repeat", str(repeat)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, cwd="/")
    sys.stderr.write(out.stderr)
    return json.loads(out.stdout)


def _pieces(s):
    """The points of a summary split where k turns back (at its folds): (index of the
    first point, array of (k, d)), consecutive pieces sharing their end point."""
    pts = np.array([[p[0], p[1]] for p in s["points"]])
    dk = np.sign(np.diff(pts[:, 0]))
    cuts = [0] + [i + 1 for i in range(1, len(dk)) if dk[i] != 0 and dk[i] != dk[i - 1]
                  and dk[i - 1] != 0] + [len(pts)]
    return [(max(a - 1, 0), pts[max(a - 1, 0):b]) for a, b in zip(cuts[:-1], cuts[1:])]


def _d_at_common_k(new, old, errs):
    """(k, d_new - d_old, error bar) at the new points lying inside the same piece of
    the old branch (a cubic spline in k of the old piece); ``errs``: the new points'
    error bars of d."""
    from scipy.interpolate import CubicSpline

    out = []
    pn, po = _pieces(new), _pieces(old)
    if len(pn) != len(po):
        return out
    for (i0, a), (_, b) in zip(pn, po):
        if len(b) >= 4:
            order = np.argsort(b[:, 0])
            kb, db = b[order, 0], b[order, 1]
            keep = np.concatenate([[True], np.diff(kb) > 1e-12])
            if keep.sum() >= 4:
                f = CubicSpline(kb[keep], db[keep])
                for j, (k, d) in enumerate(a):
                    if kb[0] <= k <= kb[-1]:
                        out.append((float(k), float(d - f(k)), errs[i0 + j]))
    return out


def compare(new: dict, old: dict, bars: dict) -> dict:
    """Changes of the new results from the old, with the error bars of ``bars`` (the new
    code's default-mode summary: its folds' and first contact's errors, its points')."""
    out = {}
    fn, fo = new["folds"], old["folds"]
    out["folds"] = len(fn) == len(fo)
    if len(fn) == len(fo):
        rel = []
        for a, b, e in zip(fn, fo, bars["folds"]):
            rel.append({"dk": abs(a[0] - b[0]), "dd": abs(a[1] - b[1]), "bar_k": e[2], "bar_d": e[3]})
        out["fold_changes"] = rel
    cn = next((e for e in new.get("events", []) if e[0] == "contact"), None)
    co = next((e for e in old.get("events", []) if e[0] == "contact"), None)
    cb = next((e for e in bars.get("events", []) if e[0] == "contact"), None)
    if cn and co:
        out["first_contact"] = {"dk": abs(cn[1] - co[1]), "dd": abs(cn[2] - co[2]),
                                "bar_k": cb[3] if cb else None, "bar_d": cb[4] if cb else None}
    out["events"] = [len(new.get("events", [])), len(old.get("events", []))]
    same = len(bars["points"]) == len(new["points"])  # (the default's n trace is new's)
    errs = [(q if same else p)[4] for p, q in zip(new["points"], bars["points"] if same else new["points"])]
    common = _d_at_common_k(new, old, errs)
    if common:
        dd = np.array([abs(c[1]) for c in common])
        out["d_common"] = {"points": len(common), "max_dd": float(dd.max()),
                           "at_k": common[int(np.argmax(dd))][0]}
        ratio = [abs(c[1]) / c[2] for c in common if c[2] and np.isfinite(c[2]) and c[2] > 0]
        if ratio:
            out["d_common"]["max_dd_over_bar"] = float(max(ratio))
    out["points"] = [len(new["points"]), len(old["points"])]
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--worker", action="store_true")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--models", default="classical")
    ap.add_argument("--widths", default="0.8,0.9")
    ap.add_argument("--old", default="/work/main" if os.path.isdir("/work/main") else None)
    ap.add_argument("--no-old", action="store_true")
    ap.add_argument("--old-json", help="a saved worker run of the old code, for the branches "
                                       "not run with --old")
    ap.add_argument("--old-widths", help="the widths the old code is run at (default all)")
    ap.add_argument("--out", default=OUT, help="where the results go")
    ap.add_argument("--profile", type=float, help="profile one trace with contact at this w")
    ap.add_argument("--target", type=int, help="analysis_cost.py's contact measure with this "
                                               "many repetitions, this code and the old")
    a = ap.parse_args()
    models = a.models.split(",")
    widths = [float(w) for w in a.widths.split(",")]
    old_tree = None if a.no_old else a.old
    if a.target is not None and a.worker:
        print(json.dumps(target(widths, a.target)))
        return
    if a.target is not None:  # this code and the old, alternately
        rows = []
        for r in range(a.repeat):
            for tree in [ROOT] + ([old_tree] if old_tree else []):
                cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--widths",
                       ",".join(map(str, widths)), "--target", str(a.target)]
                res = subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=tree), check=True,
                                     capture_output=True, text=True, cwd="/")
                rows.append({"round": r, "tree": tree, **json.loads(res.stdout)})
                print(tree, {w: (round(rows[-1][f"{w:g}"]["ratio"], 2),
                                 round(rows[-1][f"{w:g}"]["cpu_ratio"], 2)) for w in widths},
                      flush=True)
        path = a.out if a.out != OUT else os.path.join(HERE, "results", "contact_target.json")
        with open(path, "w") as fh:
            json.dump({"what": "contact=True against contact=False, classical k = 0..8, as "
                               "analysis_cost.py measures it (interleaved medians), this "
                               "code and the old alternately", "rows": rows}, fh, indent=1)
        return
    if a.profile is not None and a.worker:
        print(profile(models[0], a.profile))
        return
    if a.profile is not None:
        for tree in [ROOT] + ([old_tree] if old_tree else []):
            cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--models",
                   models[0], "--profile", str(a.profile)]
            print(subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=tree), check=True,
                                 capture_output=True, text=True, cwd="/").stdout)
        return
    if a.worker:
        print(json.dumps(worker(models, widths, a.repeat)))
        return
    old_widths = [float(w) for w in a.old_widths.split(",")] if a.old_widths else widths
    runs = {"new": [], "old": []}
    for r in range(a.repeat):  # alternate the codes round by round
        print(f"round {r + 1}: this code ({ROOT})", file=sys.stderr)
        runs["new"].append(_run(ROOT, models, widths, 1)["rounds"][0])
        row = {}
        if old_tree:
            print(f"round {r + 1}: old code ({old_tree})", file=sys.stderr)
            row = _run(old_tree, models, old_widths, 1)["rounds"][0]
        if a.old_json:  # a saved run of the old code for the branches not run here
            with open(a.old_json) as fh:
                saved = json.load(fh)["rounds"][0]
            row = {**{k: v for k, v in saved.items() if k not in row}, **row}
        if row:
            runs["old"].append(row)
    table = {}
    for code, rounds in runs.items():
        for key in (rounds[0] if rounds else {}):
            model, w, mode = key.split("/")
            if mode == "free" or f"{model}/{w}/free" not in rounds[0]:
                continue  # (a saved run without its contact-free trace: no ratio)
            ratios = [rd[key]["wall"] / rd[f"{model}/{w}/free"]["wall"] for rd in rounds]
            cpu = [rd[key]["cpu"] / rd[f"{model}/{w}/free"]["cpu"] for rd in rounds
                   if "cpu" in rd[key]]  # (the process's CPU time: less noisy when shared)
            table.setdefault(f"{model}/{w}", {})[f"{code}/{mode}"] = {
                "seconds": [rd[key]["wall"] for rd in rounds],
                "free_seconds": [rd[f"{model}/{w}/free"]["wall"] for rd in rounds],
                "ratio_to_free": ratios, "ratio_median": float(np.median(ratios)),
                "cpu_ratio_to_free": cpu,
                "cpu_ratio_median": float(np.median(cpu)) if cpu else None,
                "points": len(rounds[0][key]["points"])}
    comparison = {}
    if runs["old"]:
        for key in runs["new"][0]:
            model, w, mode = key.split("/")
            if mode == "free" or key not in runs["old"][0]:
                continue
            comparison[key] = compare(runs["new"][0][key], runs["old"][0][key],
                                      runs["new"][0][f"{model}/{w}/default"])
    result = {"what": "volvox k = 0..8, default n and levels: contact traces against the "
                      "contact-free trace of the same branch, in one process, interleaved",
              "timings": table, "comparison_new_vs_old": comparison,
              "old_tree": old_tree, "repeat": a.repeat,
              "summaries": {c: r[0] for c, r in runs.items() if r}}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(result, fh, indent=1)
    for k, v in table.items():
        print(k, {m: round(x["ratio_median"], 1) for m, x in v.items()},
              "cpu:", {m: x["cpu_ratio_median"] and round(x["cpu_ratio_median"], 1)
                       for m, x in v.items()})
    print(json.dumps(comparison, indent=1))


if __name__ == "__main__":
    main()
