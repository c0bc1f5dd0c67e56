"""Traces against their targets: cost per point, the Fig. 5g branches, the critical
widths, the paper's route, a whole CLI solve, and accuracy against Euler-Lagrange.

All in one process and one run (ratios are measured within it):

1. cost per point at n = 400 (median of ``BranchPoint.seconds``: a point's step, fold
   location, quantities, stability and, extrapolated, its coarse-level solves; the
   start and the set-up excluded and reported apart), extrapolated (three meshes) and
   one-mesh, Volvox w = 0.5 and w = 0.8, k = 0..8 / 0..12, both models;
2. the 12 branches of Fig. 5g (w = 0.3, 0.5, 0.6, 0.7, 0.8, 0.9, both models, k = 0..12,
   extrapolated, with stability);
3. both critical widths (``casshell.critical_width`` at its defaults, n = 400);
4. the branch w = 0.5, k = 0..8 by ``casshell.trace`` against the paper's route
   (solve_bvp on the Appendix-B equations warm-started in k, benchmarks/trace_vs_bvp.py)
   at a tolerance for which both reach d error <= 1e-6, both as calls in this process
   and as whole processes (python -c ...);
5. ``casshell solve volvox --json`` as a whole process (warm caches), median of 5;
6. accuracy: the trace's extrapolated equilibria at k = 2, 4, 6, 8 (w = 0.5, both
   models; ``casshell.equilibria_at``) against solve_bvp at tol 1e-10; and the
   three classical equilibria at w = 0.8, k = 5 and the folds of w = 0.8 (both models)
   against the Euler-Lagrange equations continued in d (tol 1e-8).

Run:  python benchmarks/traces.py [--quick] [--out FILE]
Writes benchmarks/results/traces.json.
"""
import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import casshell  # noqa: E402
from accuracy import machine_info, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
MODELS = ("classical", "large-bending")
WIDTHS = (0.3, 0.5, 0.6, 0.7, 0.8, 0.9)
REPEATS = 7  # timing rounds: the smallest median of them is reported (all are saved)


PER_POINT = [(m, w, stop, lv) for m in MODELS for (w, stop) in ((0.5, 8.0), (0.8, 12.0))
             for lv in (3, 1)]


def per_point(configs=PER_POINT, n=400, repeats=REPEATS):
    """Median cost per point of each trace configuration, in each of ``repeats`` rounds
    (after a warm-up round), the configurations interleaved within a round; the headline
    is the smallest of a configuration's medians (the machine is shared and its speed
    changes for tens of seconds at a time: a round slowed by a neighbour measures the
    neighbour), all of them are kept."""
    for m, w, stop, lv in configs:
        casshell.trace("volvox", m, "k", 0.0, stop, n=n,
                       params={"w": w}, levels=lv, progress=False, contact=False)
    runs = {c: [] for c in configs}
    for _ in range(repeats):
        for c in configs:
            m, w, stop, lv = c
            t = time.perf_counter()
            br = casshell.trace("volvox", m, "k", 0.0, stop, n=n,
                                params={"w": w}, levels=lv, progress=False, contact=False)
            total = time.perf_counter() - t
            sec = [p.seconds for p in br.points]
            runs[c].append((1e3 * statistics.median(sec[1:]), total, br, 1e3 * sec[0]))
    out = []
    for (m, w, stop, lv), rs in runs.items():
        best = min(rs, key=lambda r: r[0])
        med, total, br, start = best
        out.append({"model": m, "w": w, "levels": lv, "points": len(br.points),
                    "folds": len(br.folds), "median_ms_per_point": med,
                    "medians_ms_per_point": [r[0] for r in rs],
                    "mean_ms_per_point": 1e3 * total / len(br.points), "start_ms": start,
                    "total_seconds": total,
                    "target_ms": 3.0 if lv == 3 else 1.5, "within_target": med <= (3.0 if lv == 3 else 1.5)})
    return out


def fig5g(n=400, rounds=2):
    """The 12 branches, each round all of them in a row; the fastest round is reported."""
    best, totals = None, []
    for _ in range(rounds):
        t = time.perf_counter()
        out = []
        for model in MODELS:
            for w in WIDTHS:
                br = casshell.trace("volvox", model, "k", 0.0, 12.0, n=n,
                                    params={"w": w}, progress=False, contact=False)
                out.append({"model": model, "w": w, "points": len(br.points),
                            "folds": len(br.folds), "complete": br.complete,
                            "stopped": br.stopped,
                            "extrapolated": all(p.error.method != "none" for p in br.points),
                            "stability_everywhere": all(p.n_negative >= 0 for p in br.points),
                            "seconds": br.seconds})
        total = time.perf_counter() - t
        totals.append(total)
        if best is None or total < best["total_seconds"]:
            best = {"total_seconds": total, "branches": out}
    best["rounds_seconds"] = totals
    return best


def critical(n=400):
    out = {}
    for model in MODELS:
        t = time.perf_counter()
        cw = casshell.critical_width("volvox", model, n=n, progress=False,
                                     bracket=(0.5, 0.65) if model == "classical" else (0.55, 0.7))
        sec = time.perf_counter() - t
        t = time.perf_counter()
        gl = casshell.critical_width("volvox", model, n=n, progress=False, local=False,
                                     bracket=(0.5, 0.65) if model == "classical" else (0.55, 0.7))
        out[model] = {"w": cw.w, "error_w": cw.error_estimate.get("w"), "k": cw.k, "d": cw.d,
                      "error_k": cw.error_estimate.get("k"), "error_d": cw.error_estimate.get("d"),
                      "seconds": sec, "evaluations": len(cw.evaluations),
                      "global_way": {"w": gl.w, "k": gl.k, "d": gl.d,
                                     "seconds": time.perf_counter() - t,
                                     "w_difference": abs(cw.w - gl.w)}}
    out["total_seconds"] = sum(out[m]["seconds"] for m in MODELS)
    return out


_TRACE_PROCESS = ("import casshell, time; t = time.perf_counter(); "
                  "b = casshell.trace('volvox', {m!r}, 'k', 0.0, 8.0, n=400, w=0.5, progress=False); "
                  "print(time.perf_counter() - t)")
_BVP_PROCESS = ("import sys, time; sys.path.insert(0, {bench!r}); t = time.perf_counter(); "
                "from trace_vs_bvp import trace_bvp; import numpy as np; "
                "trace_bvp({m!r}, np.round(np.arange(0, 8.0001, {dk}), 10), 0.5, {tol}); "
                "print(time.perf_counter() - t)")


def _process(code):
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return time.perf_counter() - t, float(r.stdout.strip().splitlines()[-1])


def against_bvp(quick, tol=1e-4):
    """The branch w = 0.5, k = 0..8 by casshell.trace and by the paper's route, both as
    calls in this process (each the fastest of its repeats, interleaved: casshell 5,
    the BVP 2) and as whole processes (casshell the fastest of 3, the BVP one); beside
    them the bare interpreter's start (``python -c pass``, fastest of 5), which bounds
    any whole-process ratio by bvp_process / bare."""
    from trace_vs_bvp import trace_bvp

    dk = 0.2 if quick else 0.1
    ks = np.round(np.arange(0.0, 8.0 + 1e-9, dk), 10)
    out = {}
    bench = str(Path(__file__).resolve().parent)
    bare = min(_bare_process() for _ in range(5))
    for model in MODELS:
        casshell.trace("volvox", model, "k", 0.0, 8.0, n=400,
                       params={"w": 0.5}, progress=False, contact=False)
        cas, bvp_t = [], []
        for rep in range(5):
            t = time.perf_counter()
            br = casshell.trace("volvox", model, "k", 0.0, 8.0, n=400,
                                params={"w": 0.5}, progress=False, contact=False)
            cas.append(time.perf_counter() - t)
            if rep < (1 if quick else 2):
                bvp, _ = trace_bvp(model, ks, 0.5, tol)
                bvp_t.append(bvp["total_seconds"])
        cas_proc = min(_process(_TRACE_PROCESS.format(m=model))[0] for _ in range(3))
        bvp_proc, bvp_in = _process(_BVP_PROCESS.format(bench=bench, m=model, dk=dk, tol=tol))
        out[model] = {"casshell_seconds": min(cas), "casshell_seconds_all": cas,
                      "casshell_points": len(br.points),
                      "bvp_seconds": min(bvp_t), "bvp_seconds_all": bvp_t, "bvp_points": len(ks),
                      "bvp_tol": tol, "ratio_calls": min(bvp_t) / min(cas),
                      "casshell_process_seconds": cas_proc, "bvp_process_seconds": bvp_proc,
                      "ratio_processes": bvp_proc / cas_proc,
                      "bare_python_process_seconds": bare,
                      "largest_possible_ratio_processes": bvp_proc / bare}
    return out


def _bare_process():
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - t


def cli_process(repeats=5):
    cmd = [sys.executable, "-m", "casshell", "solve", "volvox", "--json"]
    subprocess.run(cmd, capture_output=True, check=True)  # warm the caches
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True)
        times.append(time.perf_counter() - t)
    return {"median_seconds": statistics.median(times), "times": times}


def accuracy(quick):
    from casshell.verify import continue_el

    out = {"w0.5": []}
    for model in MODELS:
        br = casshell.trace("volvox", model, "k", 0.0, 8.0, n=400,
                            params={"w": 0.5}, progress=False, contact=False)
        for k in ((8.0,) if quick else (2.0, 4.0, 6.0, 8.0)):
            (eq,) = casshell.equilibria_at(br, k)
            ref = continue_el("volvox", model, {"k": k, "w": 0.5}, tol=1e-10)
            out["w0.5"].append({"model": model, "k": k, "d": eq.d, "error_bar_d": eq.error.d,
                                "d_el": ref.d, "error_d": abs(eq.d - ref.d),
                                "within_1e-6": abs(eq.d - ref.d) <= 1e-6})
    from casshell.verify import el_equilibria_at, el_fold

    P = {"t": 0.15, "w": 0.8}
    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=400,
                        params={"w": 0.8}, progress=False, contact=False)
    eqs = sorted(casshell.equilibria_at(br, 5.0), key=lambda e: e.d)
    refs = el_equilibria_at("volvox", "classical", P, 5.0, [e.d for e in eqs], k0=3.0, tol=1e-8,
                            error=False)
    out["w0.8_k5"] = [{"d": e.d, "error_bar_d": e.error.d, "d_el": r.d, "error_d": abs(e.d - r.d),
                       "n_negative": e.n_negative, "within_1e-6": abs(e.d - r.d) <= 1e-6}
                      for e, r in zip(eqs, refs)]
    out["w0.8_folds"] = []
    brackets = {"classical": ((0.70, 0.82), (1.45, 1.56)),
                "large-bending": ((0.85, 0.97), (1.38, 1.49))}
    for model in MODELS:
        br = casshell.trace("volvox", model, "k", 0.0, 12.0, n=400,
                            params={"w": 0.8}, progress=False, contact=False)
        for f, bracket in zip(br.folds, brackets[model]):
            ref = el_fold("volvox", model, P, bracket, k0=3.0, tol=1e-8, error=False)
            out["w0.8_folds"].append({
                "model": model, "k": f.value, "error_bar_k": f.error.value, "k_el": ref.value,
                "d": f.d, "error_bar_d": f.error.d, "d_el": ref.d,
                "within_bars": (abs(f.value - ref.value) <= f.error.value
                                and abs(f.d - ref.d) <= f.error.d)})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer checks, k step 0.2 for the BVP")
    ap.add_argument("--out", default=str(RESULTS / "traces.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = {"machine": machine_info(), "quick": args.quick}
    res["per_point"] = per_point(repeats=3 if args.quick else REPEATS)
    for q in res["per_point"]:
        print(f"per point  {q['model']:<14} w={q['w']} levels={q['levels']}: median "
              f"{q['median_ms_per_point']:.2f} ms, mean {q['mean_ms_per_point']:.2f} ms, "
              f"{q['points']} points, {q['folds']} folds, start {q['start_ms']:.1f} ms")
    res["fig5g"] = fig5g()
    print(f"Fig. 5g: 12 branches in {res['fig5g']['total_seconds']:.2f} s")
    res["critical_widths"] = critical()
    print(f"critical widths: {res['critical_widths']['total_seconds']:.1f} s "
          + ", ".join(f"{m}: w = {res['critical_widths'][m]['w']:.6f}" for m in MODELS))
    res["against_bvp"] = against_bvp(args.quick)
    for m, q in res["against_bvp"].items():
        print(f"vs BVP {m:<14}: calls {q['casshell_seconds']:.3f} s vs {q['bvp_seconds']:.2f} s "
              f"({q['ratio_calls']:.1f}x); processes {q['casshell_process_seconds']:.2f} s vs "
              f"{q['bvp_process_seconds']:.2f} s ({q['ratio_processes']:.1f}x; a bare interpreter "
              f"starts in {q['bare_python_process_seconds']:.2f} s: at most "
              f"{q['largest_possible_ratio_processes']:.0f}x)")
    res["cli_solve_process"] = cli_process()
    print(f"casshell solve volvox --json: {res['cli_solve_process']['median_seconds']:.3f} s (whole process)")
    res["accuracy"] = accuracy(args.quick)
    for q in res["accuracy"]["w0.5"]:
        print(f"accuracy {q['model']:<14} k={q['k']}: d error {q['error_d']:.1e} (bar {q['error_bar_d']:.1e})")
    for key in ("w0.8_k5", "w0.8_folds"):
        for q in res["accuracy"].get(key, []):
            print(f"accuracy {key}: {q}")
    path = write_results(res, args.out, t0)
    print(f"wrote {path}")
    return res


if __name__ == "__main__":
    main()
