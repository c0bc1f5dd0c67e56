"""Peak resident memory of a solve against n, one fresh process per n.

tracemalloc sees only Python allocations, not CasADi's/IPOPT's/MUMPS's C++ ones, so
each n runs in a new interpreter that reports ``resource.getrusage(RUSAGE_SELF).ru_maxrss``
(the peak RSS, KiB on Linux) at stages: after ``import casshell`` (the baseline), after
building the discretisations of n, n/2 and n/4 (``get_discretisation``), and after
``casshell.solve()`` (nested solves with the error estimate, the default path: Newton on
n/4, n/2 and n, with the post-processing and the self-contact check of the finest
solution).  Two more workers per n build and solve one IPOPT NLP on n only, without any
post-processing: ``sx`` (``IpoptNLP(disc, expand=True)``, casshell's default) and
``mx`` (``expand=False``) (``--no-mx`` skips the latter).

Run:  python benchmarks/memory.py [--quick] [--model M] [--no-mx]
Writes benchmarks/results/memory.json (--out to change).
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"
NS = (200, 400, 800, 1600, 3200, 6400)
QUICK_NS = (200, 400, 1600)


def _maxrss_mib():
    import resource
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kib / 1024.0 if sys.platform != "darwin" else kib / 2**20


def _current_rss_mib():
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return float("nan")


def worker(n: int, model: str, k: float, w: float, mode: str):
    out = {"n": n, "model": model, "mode": mode, "start_mib": _maxrss_mib()}
    sys.path.insert(0, str(ROOT))
    import casshell
    from casshell.discrete.boxscheme import Discretisation, get_discretisation
    from casshell.discrete.mesh import make_mesh
    from casshell.discrete.nlp import IpoptNLP
    from casshell.problem.models import get_model
    from casshell.problem.scenes import get_scene

    out["import_mib"] = _maxrss_mib()
    sc, md = get_scene("volvox"), get_model(model)
    t0 = time.perf_counter()
    if mode == "solve":  # the discretisations solve() builds (the nested n/2, n/4)
        for m in [n, n // 2] + ([n // 4] if (n // 2) % 2 == 0 and n // 4 >= 16 else []):
            get_discretisation(sc, md, m)
        out["build_seconds"] = time.perf_counter() - t0
        out["build_mib"] = _maxrss_mib()
        sol = casshell.solve("volvox", model, n=n, params={"k": k, "w": w}, contact=False)
        out.update(converged=sol.converged, solve_seconds=sol.solve_seconds, d=sol.d)
    else:
        nlp = IpoptNLP(Discretisation(sc, md, n), expand=(mode == "sx"))
        nlp._graph  # the NLP's graph (IPOPT itself is built on the first solve)
        out["build_seconds"] = time.perf_counter() - t0
        out["build_mib"] = _maxrss_mib()
        p = sc.resolve(None, k=k, w=w)
        _, _, _, stats, sec = nlp.solve(make_mesh(sc, p, n), sc.vector(p))
        out.update(converged=stats.get("return_status"), solve_seconds=sec)
    out["solve_mib"] = _maxrss_mib()
    out["current_after_solve_mib"] = _current_rss_mib()
    print("RESULT " + json.dumps(out), flush=True)


def run_worker(n, model, k, w, mode, timeout):
    cmd = [sys.executable, __file__, "--worker", str(n), "--model", model, "--k", str(k),
           "--w", str(w), "--mode", mode]
    t0 = time.perf_counter()
    try:
        cp = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"n": n, "mode": mode, "error": f"timeout after {timeout}s"}
    for line in cp.stdout.splitlines():
        if line.startswith("RESULT "):
            r = json.loads(line[7:])
            r["process_seconds"] = time.perf_counter() - t0
            return r
    return {"n": n, "mode": mode, "error": (cp.stderr or cp.stdout)[-2000:]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"n in {QUICK_NS}")
    ap.add_argument("--ns", type=int, nargs="*", default=None)
    ap.add_argument("--model", default="large-bending")
    ap.add_argument("--k", type=float, default=8.5)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--no-mx", action="store_true", help="skip the MX (expand=False) NLP")
    ap.add_argument("--timeout", type=float, default=300)
    ap.add_argument("--out", default=str(RESULTS / "memory.json"))
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--mode", default="solve", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        worker(args.worker, args.model, args.k, args.w, args.mode)
        return
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from accuracy import machine_info, write_results

    ns = tuple(args.ns) if args.ns else (QUICK_NS if args.quick else NS)
    modes = ("solve", "sx") if args.no_mx else ("solve", "sx", "mx")
    res = {"benchmark": "memory", "scene": "volvox", "model": args.model,
           "params": {"k": args.k, "w": args.w}, "ns": list(ns), "unit": "MiB",
           "measure": "ru_maxrss (peak RSS) in a fresh process per n", "machine": machine_info(),
           "rows": []}
    t_all = time.perf_counter()
    for n in ns:
        for mode in modes:
            r = run_worker(n, args.model, args.k, args.w, mode, args.timeout)
            res["rows"].append(r)
            print(f"  n={n:5d} {mode}: " + (r.get("error", "")[-200:] if "error" in r else
                  f"peak {r['solve_mib']:.0f} MiB ({r['process_seconds']:.1f}s)"), flush=True)
    out = write_results(res, args.out, t_all)

    print(f"\nvolvox {args.model}, kb={-args.k:g}, w={args.w:g}: peak RSS (MiB, ru_maxrss) in a fresh "
          f"process; 'solve' = casshell.solve (n, n/2, n/4, Newton, with post-processing and "
          f"the contact check), 'sx'/'mx' = one IPOPT NLP on n, no post-processing")
    hdr = (f"{'n':>5} {'mode':>5} | {'import':>7} {'+build':>7} {'+solve':>7} | {'peak':>7} "
           f"{'build s':>7} {'solve s':>7}")
    print(hdr)
    print("-" * len(hdr))
    for r in res["rows"]:
        if "error" in r:
            print(f"{r['n']:5d} {r['mode']:>5} | error: {r['error'][-80:]}")
            continue
        print(f"{r['n']:5d} {r['mode']:>5} | {r['import_mib']:7.1f} "
              f"{r['build_mib'] - r['import_mib']:7.1f} {r['solve_mib'] - r['build_mib']:7.1f} | "
              f"{r['solve_mib']:7.1f} {r['build_seconds']:7.2f} {r['solve_seconds']:7.2f}")
    print(f"\ntotal {res['seconds']:.1f}s; wrote {out}")


if __name__ == "__main__":
    main()
