"""What each analysis costs against the core operation it extends, measured in one run.

Every ratio is measured interleaved (the analysis, then its core operation, repeated),
in one process where both are calls, so that the machine's load affects both alike;
the medians are compared.

* stability, m = 0..5, n = 400, one state (classical k = 5, w = 0.8, the stable lower
  equilibrium) against one extrapolated ``casshell.solve`` at the same point;
* a trace with contact against the contact-free trace of the same branch (classical,
  k = 0..8, w = 0.8 and 0.9, default levels);
* a 3D point with its error bar (``solve3d``, 256 x 8 with its halved meshes, Volvox
  k = 2, w = 0.2) against an extrapolated shell solve at the same parameters;
* the process ``casshell solve volvox --json`` against ``python -c "import numpy,
  casadi"``;
* a contact-free ``casshell.trace`` (Volvox w = 0.5, k = 0..8, n = 400, default levels:
  the branch with its own points and error bars) against the paper's route on the same
  branch (``solve_bvp`` on the Appendix-B equations at tol 1e-4, warm-started in k at
  steps of 0.1: benchmarks/trace_vs_bvp.py ``trace_bvp``), call against call, both
  models, in a child process with every BLAS/OpenMP thread count set to 1 (one thread
  each side); both routes' d checked at k = 2, 4, 6, 8 against ``solve_el`` at tol 1e-10
  (the trace's through ``casshell.equilibria_at``): the same accuracy means both within
  1e-6.  Beside it the trace with ``casshell.continuation.analysis.equilibria_on_grid`` at the BVP's 81 values
  of k (the same 81 equilibria as the BVP route gives);
* with ``--reproduce``: ``casshell reproduce --quick`` and ``casshell reproduce`` (fresh
  output folders), wall clock; with ``--tests``: the README's test command.

Run:  python benchmarks/analysis_cost.py [--quick] [--reproduce] [--tests]
Writes benchmarks/results/analysis_cost.json (--out to change).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, Path(__file__).resolve().parent):
    if str(_p) not in sys.path:  # this checkout's casshell; accuracy.py's helpers
        sys.path.insert(0, str(_p))

import casshell  # noqa: E402
from accuracy import machine_info, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
TARGETS = {"stability_over_solve": 10.0, "contact_over_free_w0.8": 3.0,
           "contact_over_free_w0.9": 3.0, "solid3d_over_solve": 100.0,
           "solve_process_over_import": 2.5, "reproduce_quick_seconds": 30.0,
           "reproduce_full_seconds": 120.0, "tests_seconds": 300.0,
           "trace_over_bvp_classical": 50.0, "trace_over_bvp_large-bending": 50.0}
AT_LEAST = {"trace_over_bvp_classical", "trace_over_bvp_large-bending"}  # lower bounds
# (as trace_vs_bvp.py's, which sets them on import: imported only in bvp_cost's child)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def interleaved(a, b, repeat: int) -> dict:
    """Medians of ``a()`` and ``b()`` called alternately ``repeat`` times (after one
    warm-up call of each), and their ratio."""
    _timed(a), _timed(b)
    ta, tb = [], []
    for _ in range(repeat):
        ta.append(_timed(a)[0])
        tb.append(_timed(b)[0])
    ma, mb = statistics.median(ta), statistics.median(tb)
    return {"analysis_seconds": ta, "core_seconds": tb, "analysis_median": ma,
            "core_median": mb, "ratio": ma / mb}


def stability_cost(repeat: int) -> dict:
    kw = dict(n=400, params={"k": 5.0, "w": 0.8}, contact=False)
    sol = casshell.solve("volvox", "classical", **kw)
    out = interleaved(lambda: casshell.stability(sol, modes=5),
                      lambda: casshell.solve("volvox", "classical", **kw), repeat)
    out.update(case={"model": "classical", "n": 400, "k": 5.0, "w": 0.8, "contact": False,
                     "modes": [0, 5]}, d=sol.d)
    return out


def contact_cost(w: float, repeat: int) -> dict:
    kw = dict(params={"w": w}, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", casshell.CasshellWarning)
        out = interleaved(
            lambda: casshell.trace("volvox", "classical", "k", 0.0, 8.0, contact=True, **kw),
            lambda: casshell.trace("volvox", "classical", "k", 0.0, 8.0, contact=False, **kw),
            repeat)
        br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, contact=True, **kw)
    out.update(case={"model": "classical", "k": [0.0, 8.0], "w": w},
               points=len(br.points), folds=[f.value for f in br.folds])
    return out


def solid_cost(repeat: int) -> dict:
    out = interleaved(lambda: casshell.solve3d("volvox", params={"k": 2.0, "w": 0.2}),
                      lambda: casshell.solve("volvox", "classical", params={"k": 2.0, "w": 0.2},
                                             contact=False), repeat)
    out.update(case={"k": 2.0, "w": 0.2, "ns": 256, "nz": 8})
    return out


def process_cost(repeat: int) -> dict:
    solve = [sys.executable, "-m", "casshell", "solve", "volvox", "--json"]
    bare = [sys.executable, "-c", "import numpy, casadi"]
    run = lambda cmd: subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)  # noqa: E731
    out = interleaved(lambda: run(solve), lambda: run(bare), repeat)
    out.update(case={"analysis": " ".join(solve[1:]), "core": " ".join(bare[1:])})
    return out


def bvp_cost(quick: bool) -> dict:
    """The trace against the BVP route, measured in a child process whose BLAS/OpenMP
    thread counts are 1 before numpy loads (module docstring)."""
    env = dict(os.environ, **{v: "1" for v in THREAD_VARIABLES})
    cmd = [sys.executable, __file__, "--bvp-child"] + (["--quick"] if quick else [])
    r = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True, check=True, cwd=ROOT)
    return json.loads(r.stdout.strip().splitlines()[-1])  # (its stderr: this one's)


def _bvp_child(quick: bool) -> dict:
    from trace_vs_bvp import trace_bvp
    from casshell.continuation.analysis import equilibria_on_grid
    from casshell.problem.models import get_model
    from casshell.problem.scenes import get_scene
    from casshell.verify.bvp import solve_el

    ks = [round(0.1 * i, 10) for i in range(81)]
    checks = (8.0,) if quick else (2.0, 4.0, 6.0, 8.0)
    out = {"threads": {v: os.environ.get(v) for v in THREAD_VARIABLES}}
    for model in ("classical", "large-bending"):
        def trace():
            return casshell.trace("volvox", model, "k", 0.0, 8.0, n=400, params={"w": 0.5},
                                  progress=False, contact=False)

        def bvp():
            return trace_bvp(model, ks, 0.5, 1e-4, keep=checks)

        trace(), trace_bvp(model, ks[:3], 0.5, 1e-4)  # warm-up: compiled code loaded
        tc, tb = [], []
        # trace x 3, BVP, trace x 3 (the trace, 0.1 s against the BVP route's 5 to 20 s,
        # timed often enough that two slow moments of the shared machine do not decide
        # its median, as they did with one call on each side: 0.09 s twice, 0.14 s twice)
        for _ in range(1 if quick else 2):
            for _ in range(3):
                t, br = _timed(trace)
                tc.append(t)
            t, (_, kept) = _timed(bvp)
            tb.append(t)
            for _ in range(3):
                t, br = _timed(trace)
                tc.append(t)
        t_grid, _ = _timed(lambda: equilibria_on_grid(br, ks))
        sc, md = get_scene("volvox"), get_model(model)
        acc = []
        for k in checks:
            ref = solve_el(sc, md, {"k": k, "w": 0.5}, guess=kept[k], tol=1e-10)
            (eq,) = casshell.equilibria_at(br, k)
            acc.append({"k": k, "d_reference": ref.d, "trace_error_d": abs(eq.d - ref.d),
                        "trace_error_bar_d": eq.error.d, "bvp_error_d": abs(kept[k].d - ref.d)})
        mc, mb = statistics.median(tc), statistics.median(tb)
        worst = max(max(a["trace_error_d"], a["bvp_error_d"]) for a in acc)
        out[model] = {"trace_seconds": tc, "bvp_seconds": tb, "trace_median": mc,
                      "bvp_median": mb, "ratio": mb / mc, "trace_points": len(br.points),
                      "bvp_points": len(ks), "equilibria_on_grid_seconds": t_grid,
                      "ratio_with_81_equilibria": mb / (mc + t_grid), "checks": acc,
                      "largest_error_d": worst, "same_accuracy": bool(worst <= 1e-6),
                      "case": {"w": 0.5, "k": [0.0, 8.0], "n": 400, "bvp_tol": 1e-4,
                               "bvp_dk": 0.1, "reference_tol": 1e-10}}
    return out


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--reproduce", action="store_true", help="also time casshell reproduce")
    ap.add_argument("--tests", action="store_true", help="also time the README's test command")
    ap.add_argument("--out", default=str(RESULTS / "analysis_cost.json"))
    ap.add_argument("--bvp-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.bvp_child:  # (the child process of bvp_cost: one JSON line)
        print(json.dumps(_bvp_child(args.quick)))
        return 0
    t_start = time.perf_counter()
    r = 2 if args.quick else 5
    res = {"benchmark": "analysis_cost", "machine": machine_info(), "targets": TARGETS,
           "quick": args.quick}
    res["stability"] = stability_cost(r)
    print(f"stability m=0..5 / solve: {res['stability']['ratio']:.1f}x", flush=True)
    for w in (0.8, 0.9):
        res[f"contact_w{w:g}"] = contact_cost(w, max(1, r // 2))
        print(f"contact trace / contact-free, w = {w:g}: {res[f'contact_w{w:g}']['ratio']:.1f}x",
              flush=True)
    res["solid3d"] = solid_cost(max(1, r // 2))
    print(f"3D point / solve: {res['solid3d']['ratio']:.0f}x", flush=True)
    res["process"] = process_cost(2 * r + 1)
    print(f"solve process / import: {res['process']['ratio']:.2f}x", flush=True)
    res["trace_vs_bvp"] = bvp_cost(args.quick)
    for m in ("classical", "large-bending"):
        q = res["trace_vs_bvp"][m]
        print(f"BVP route / trace, {m}: {q['ratio']:.0f}x ({q['ratio_with_81_equilibria']:.0f}x "
              f"with the 81 equilibria; largest d error {q['largest_error_d']:.1e})", flush=True)
    ratios = {"stability_over_solve": res["stability"]["ratio"],
              "contact_over_free_w0.8": res["contact_w0.8"]["ratio"],
              "contact_over_free_w0.9": res["contact_w0.9"]["ratio"],
              "solid3d_over_solve": res["solid3d"]["ratio"],
              "solve_process_over_import": res["process"]["ratio"],
              **{f"trace_over_bvp_{m}": res["trace_vs_bvp"][m]["ratio"]
                 for m in ("classical", "large-bending")}}
    if args.reproduce:
        with tempfile.TemporaryDirectory() as tmp:
            ratios["reproduce_quick_seconds"] = wall(
                [sys.executable, "-m", "casshell", "reproduce", "--quick", "--out", f"{tmp}/q"])
            print(f"reproduce --quick: {ratios['reproduce_quick_seconds']:.0f} s", flush=True)
            ratios["reproduce_full_seconds"] = wall(
                [sys.executable, "-m", "casshell", "reproduce", "--out", f"{tmp}/f"])
            print(f"reproduce: {ratios['reproduce_full_seconds']:.0f} s", flush=True)
    if args.tests:
        ratios["tests_seconds"] = wall([sys.executable, "-m", "pytest", "-q", "-m", "not slow",
                                        "-n", "auto", "--dist", "loadfile"])
        print(f"tests: {ratios['tests_seconds']:.0f} s", flush=True)
    res["ratios"] = ratios
    res["met"] = {k: (v >= TARGETS[k] if k in AT_LEAST else v <= TARGETS[k])
                  for k, v in ratios.items()}
    for m in ("classical", "large-bending"):  # the same accuracy is part of the target
        res["met"][f"trace_over_bvp_{m}"] &= res["trace_vs_bvp"][m]["same_accuracy"]
    path = write_results(res, args.out, t_start)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
