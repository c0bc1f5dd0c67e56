"""One-time NLP build cost against n, SX-expanded (expand=True, casshell's default) vs MX.

For each n: build ``Discretisation(scene, model, n)`` and its IPOPT NLP
``IpoptNLP(disc, expand=...)`` (uncached; ``build_seconds`` is what both record: the
per-interval and post-processing functions, the CasADi graph of the NLP and the KKT
check; IPOPT itself is built on first use, ``ipopt_build_seconds``), then the first
IPOPT solve on it and the median of ``--repeats`` further solves (all cold, from the
undeformed shape), plus the end-to-end ``casshell.solve()`` (Newton on n/4, n/2, n, the
default path) on empty discretisation and KKT caches against a repeated call.  The compiled
per-interval kernels are loaded once per process from the disk cache (casshell.jit),
so a first call here does not include C compilation; ``compile_seconds`` at the top
records what a first use on a new machine costs (the kernels compiled into an empty
cache directory).

Run:  python benchmarks/setup_cost.py [--quick] [--model M] [--k K] [--w W]
Writes benchmarks/results/setup_cost.json (--out to change).
"""
import argparse
import gc
import math
import statistics
import sys
import time
from pathlib import Path

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:  # this checkout's casshell; accuracy.py's helpers
        sys.path.insert(0, str(_p))

import casshell  # noqa: E402
from accuracy import machine_info, write_results  # noqa: E402
from casshell.discrete import kkt  # noqa: E402
from casshell.discrete.boxscheme import Discretisation, get_discretisation  # noqa: E402
from casshell.discrete.mesh import make_mesh  # noqa: E402
from casshell.discrete.nlp import IpoptNLP  # noqa: E402
from casshell.problem.models import get_model  # noqa: E402
from casshell.problem.scenes import get_scene  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
NS = (100, 200, 400, 800, 1600, 3200, 6400)
QUICK_NS = (100, 200, 400, 800, 1600)


def disc_case(sc, md, p, n, expand, repeats, max_solve_seconds):
    disc = Discretisation(sc, md, n)
    nlp = IpoptNLP(disc, expand=expand)
    nodes = make_mesh(sc, p, n)
    pvec = sc.vector(p)
    nlp._graph  # the MX graph, built on first use, counted in its build_seconds
    t0 = time.perf_counter()
    x, _, _, stats, sec = nlp.solve(nodes, pvec)
    first_wall = time.perf_counter() - t0
    out = {"n": n, "expand": expand, "build_seconds": disc.build_seconds + nlp.build_seconds,
           "functions_build_seconds": disc.build_seconds, "nlp_build_seconds": nlp.build_seconds,
           "ipopt_build_seconds": nlp.ipopt_build_seconds,
           "first_solve_seconds": sec, "first_solve_wall": first_wall,
           "status": stats.get("return_status"), "iterations": stats.get("iter_count")}
    reps = []
    if sec <= max_solve_seconds:
        for _ in range(repeats):
            reps.append(nlp.solve(nodes, pvec)[4])
    out["repeat_solve_seconds_all"] = reps
    out["repeat_solve_seconds"] = statistics.median(reps) if reps else math.nan
    out["first_over_repeat"] = sec / out["repeat_solve_seconds"] if reps else math.nan
    del disc, nlp
    _release()
    return out


def _release():
    """Free the NLPs built so far (their IPOPT solvers are cached on the instances)."""
    gc.collect()


def _compile_seconds(model) -> float:
    """Compiling the KKT kernels of a model into an empty cache directory (a new
    machine's first use), in a fresh interpreter."""
    import subprocess
    import tempfile

    code = ("import time, casshell\n"
            "from casshell.discrete.kkt import _cell_kernels\n"
            "from casshell.problem.models import get_model\n"
            "t = time.perf_counter(); _cell_kernels(get_model(%r)); print(time.perf_counter() - t)"
            % model)
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**__import__("os").environ, "CASSHELL_CACHE": tmp})
    try:
        return float(out.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return math.nan


def _nested_build_seconds(sc, md, n) -> float:
    """Build time of the discretisations solve() used on n, n/2 and (where the Newton
    cascade starts there) n/4, IPOPT's NLP graph included where it was built."""
    ns = [n, n // 2] + ([n // 4] if (n // 2) % 2 == 0 and n // 4 >= 16 else [])
    total = 0.0
    for m in ns:
        disc = get_discretisation(sc, md, m)
        nlp = disc.__dict__.get("nlp")  # built only if IPOPT was needed
        total += disc.build_seconds + (nlp.build_seconds if nlp is not None else 0.0)
    return total


def end_to_end(model, n, params, repeats):
    kkt.clear_caches()
    get_discretisation.cache_clear()
    _release()
    t0 = time.perf_counter()
    s1 = casshell.solve("volvox", model, n=n, contact=False, params=params)
    first = time.perf_counter() - t0
    walls, solves = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s = casshell.solve("volvox", model, n=n, contact=False, params=params)
        walls.append(time.perf_counter() - t0)
        solves.append(s.solve_seconds)
    sc, md = get_scene("volvox"), get_model(model)
    build = _nested_build_seconds(sc, md, n)
    get_discretisation.cache_clear()
    _release()
    return {"n": n, "first_call_wall": first, "first_call_solve_seconds": s1.solve_seconds,
            "build_seconds_nested": build, "repeat_call_wall": statistics.median(walls),
            "repeat_solve_seconds": statistics.median(solves), "converged": s1.converged}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"n in {QUICK_NS}")
    ap.add_argument("--ns", type=int, nargs="*", default=None)
    ap.add_argument("--model", default="large-bending")
    ap.add_argument("--k", type=float, default=8.5)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--max-solve-seconds", type=float, default=20.0,
                    help="skip the repeats when the first solve takes longer than this")
    ap.add_argument("--out", default=str(RESULTS / "setup_cost.json"))
    args = ap.parse_args(argv)
    ns = tuple(args.ns) if args.ns else (QUICK_NS if args.quick else NS)
    sc, md = get_scene("volvox"), get_model(args.model)
    params = {"k": args.k, "w": args.w}
    p = sc.resolve(None, **params)
    res = {"benchmark": "setup_cost", "scene": "volvox", "model": md.name, "params": params,
           "ns": list(ns), "repeats": args.repeats, "machine": machine_info(),
           "discretisation": [], "end_to_end": [],
           "compile_seconds": _compile_seconds(md.name)}
    print(f"  compiling the KKT kernels into an empty cache: {res['compile_seconds']:.2f}s",
          flush=True)
    t_all = time.perf_counter()
    casshell.solve("volvox", args.model, n=200, contact=False, params=params)  # warm up
    get_discretisation.cache_clear()
    _release()
    for n in ns:
        for expand in (True, False):
            row = disc_case(sc, md, p, n, expand, args.repeats, args.max_solve_seconds)
            res["discretisation"].append(row)
            print(f"  n={n:5d} {'SX' if expand else 'MX'} build {row['build_seconds']:7.3f}s "
                  f"first {row['first_solve_seconds']:7.3f}s repeat {row['repeat_solve_seconds']:7.3f}s "
                  f"({row['status']}, {row['iterations']} it)", flush=True)
        if n >= 200:  # the nested n/2 must resolve the steps
            e = end_to_end(args.model, n, params, args.repeats)
            res["end_to_end"].append(e)
    out = write_results(res, args.out, t_all)

    by = {(r["n"], r["expand"]): r for r in res["discretisation"]}
    print(f"\nvolvox {md.name}, kb={-args.k:g}, w={args.w:g}: IpoptNLP(Discretisation(n), expand) "
          f"build and IPOPT solves (s; repeat = median of {args.repeats})")
    hdr = (f"{'n':>5} | {'SX build':>8} {'SX first':>8} {'SX rep':>8} {'1st/rep':>7} | "
           f"{'MX build':>8} {'MX first':>8} {'MX rep':>8} {'1st/rep':>7} | "
           f"{'build MX/SX':>11} {'solve MX/SX':>11}")
    print(hdr)
    print("-" * len(hdr))
    for n in ns:
        a, b = by[(n, True)], by[(n, False)]
        print(f"{n:5d} | {a['build_seconds']:8.3f} {a['first_solve_seconds']:8.3f} "
              f"{a['repeat_solve_seconds']:8.3f} {a['first_over_repeat']:7.2f} | "
              f"{b['build_seconds']:8.3f} {b['first_solve_seconds']:8.3f} "
              f"{b['repeat_solve_seconds']:8.3f} {b['first_over_repeat']:7.2f} | "
              f"{b['build_seconds'] / a['build_seconds']:11.2f} "
              f"{b['first_solve_seconds'] / a['first_solve_seconds']:11.2f}")
    print("\nend to end casshell.solve() (n/4, n/2, n, error estimate), empty discretisation "
          "and KKT caches vs repeated ('builds': their build time)")
    hdr = (f"{'n':>5} | {'first call':>10} {'builds':>8} {'its solve':>9} | {'repeat call':>11} "
           f"{'its solve':>9} | {'first/repeat':>12}")
    print(hdr)
    print("-" * len(hdr))
    for e in res["end_to_end"]:
        print(f"{e['n']:5d} | {e['first_call_wall']:10.3f} {e['build_seconds_nested']:8.3f} "
              f"{e['first_call_solve_seconds']:9.3f} | {e['repeat_call_wall']:11.3f} "
              f"{e['repeat_solve_seconds']:9.3f} | {e['first_call_wall'] / e['repeat_call_wall']:12.2f}")
    print(f"\ntotal {res['seconds']:.1f}s; wrote {out}")


if __name__ == "__main__":
    main()
