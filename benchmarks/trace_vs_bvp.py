"""A branch traced two ways: casshell (Newton continuation) against solve_bvp (warm starts).

This is the point-by-point comparison: both routes solve the same 81 values of k, so
casshell here does the BVP route's work (three nested meshes stepped together at every
value), not what ``casshell.trace`` does (pseudo-arclength with its own steps, about
30 points on this branch, any other value by ``equilibria_at``).  The issue's ratio,
``casshell.trace`` against the BVP route call against call, is measured by
benchmarks/analysis_cost.py (``bvp_cost``).

Volvox w = 0.5, classical and large-bending models, k = 0, 0.1, ..., 8 (the same
natural-parameter points for both routes), in one run:

* casshell: :class:`casshell.continuation.system.ShellSystem` on the nested meshes n, n/2 and
  n/4 (n = the smallest mesh whose extrapolated d error is <= 1e-6 at kb=-8.5, w=0.5
  for both models in benchmarks/results/accuracy.json, else 800), started at k = 0 by
  Newton from the undeformed shape and stepped in k with ``Continuer.fixed`` (Newton on
  the KKT equations from the polynomial predictor through the last up to nine states,
  of the degree they support; a failed step is split, then re-solved by IPOPT).  d at each k is the three-level (Romberg)
  extrapolation from the three meshes, as ``solve()`` reports it
  (:func:`casshell.solvers.extrapolation.estimate` of the three levels, E and d of each
  as ``evaluate_state`` computes them, without its contact check).
* BVP: :func:`casshell.verify.bvp.solve_el` at ``--bvp-tol`` (default 1e-4), each point
  warm-started from the previous ELResult (a failed step is split).

At check values of k both are compared with a BVP solution at tol 1e-10 (warm-started
from the trace's BVP solution there) to confirm that both reach d error <= 1e-6.
Times are wall-clock (time.perf_counter); casshell's setup (the KKT builds on the
three meshes, compiled code loaded from the disk cache) is reported separately from
its stepping, and the per-step time per mesh is reported too; the CPU time of the
thread (time.thread_time) of either route's total too, which a busy machine's waits
for a core do not inflate.  One thread each side:
the BLAS/OpenMP thread counts are set to 1 before numpy is loaded (the BVP route's
dense linear algebra would otherwise use every core).

Run:  python benchmarks/trace_vs_bvp.py [--quick] [--n N] [--bvp-tol TOL]
Writes benchmarks/results/trace_vs_bvp.json (--out to change).
"""
import argparse
import collections
import json
import os
import statistics
import sys
import time
from pathlib import Path

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
PINNED = "numpy" not in sys.modules  # effective only before numpy loads its BLAS
for _v in THREAD_VARIABLES:
    os.environ[_v] = "1"

import numpy as np  # noqa: E402

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:  # this checkout's casshell; accuracy.py's helpers
        sys.path.insert(0, str(_p))

from accuracy import machine_info, write_results  # noqa: E402
from casshell.continuation.core import Continuer  # noqa: E402
from casshell.continuation.system import ShellSystem  # noqa: E402
from casshell.discrete.quantities import evaluate_state, light_state  # noqa: E402
from casshell.errors import SolverError  # noqa: E402
from casshell.problem.models import get_model  # noqa: E402
from casshell.problem.scenes import get_scene  # noqa: E402
from casshell.solvers.extrapolation import Level, estimate  # noqa: E402
from casshell.verify.bvp import solve_el  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
MODELS = ("classical", "large-bending")
TARGET = 1e-6
HISTORY = 8  # earlier states given to the predictor (with the current one: up to nine)


def n_from_accuracy(path: Path, point="kb-8.5_w0.5", default=800):
    """Smallest n whose extrapolated d error <= TARGET for every model at ``point``."""
    try:
        acc = json.loads(path.read_text())
        ref = acc["reference"]
        ok = None
        for model, m in acc["points"][point]["models"].items():
            ns = {r["n"] for r in m["runs"] if r["extrapolated"]["available"]
                  and r["extrapolated"]["vs_" + ref]["error_d"] is not None
                  and r["extrapolated"]["vs_" + ref]["error_d"] <= TARGET}
            ok = ns if ok is None else ok & ns
        if ok:
            return min(ok), f"{path} ({point}, reference {ref})"
    except (OSError, KeyError, ValueError):
        pass
    return default, "default (no usable accuracy.json)"


# ------------------------------------------------------------------------ casshell
class Track:
    """One ShellSystem (one mesh) stepped in k."""

    def __init__(self, sc, md, p, n, span):
        self.sys = ShellSystem(sc, md, "k", p, n)
        self.cont = Continuer(self.sys, mu_scale=span)
        self.state = None
        self.history = []  # earlier states, newest first, for the predictor

    def start(self, k):
        self.state = self.sys.start(self.cont, k)
        return {"how": "ipopt+newton", "iterations": self.state.iterations}

    def step(self, k):
        st = self.state
        new = self.cont.fixed(st, k, self.history, derivative=False)
        if new is not None:
            self.history, self.state = [st] + self.history[:HISTORY - 1], new
            return {"how": "newton", "iterations": new.iterations}
        k0 = float(st.w[-1])
        for m in (2, 4, 8, 16):  # split the step
            cur, its = st, 0
            for j in range(1, m + 1):
                cur = self.cont.fixed(cur, k0 + (k - k0) * j / m)
                if cur is None:
                    break
                its += cur.iterations
            if cur is not None:
                self.history, self.state = [], cur
                return {"how": f"newton x{m}", "iterations": its}
        x = self.sys.x_of(st)  # last resort: IPOPT
        self.history, self.state = [], self.sys.start(self.cont, k, x0=x)
        return {"how": "ipopt", "iterations": self.state.iterations}

    def level(self, energy, d):
        """The current state as one level of the nested extrapolation."""
        sy = self.sys
        return Level(sy.disc.n, energy, d, sy.disc.split(sy.x_of(self.state)).psit)

    def values(self, full=False, cell_energies_off=False):
        """E and d of the current state: as ``evaluate_state`` computes them, but
        without its contact check (``full=True``: by evaluate_state itself, with it);
        from the cell energies of the step's final check when it has them
        (``light_state``, the same sum as solve()'s Newton levels; ``cell_energies_off``:
        by post-processing)."""
        st = self.state
        sy = self.sys
        x = sy.x_of(st)
        pv = sy.pvec(float(st.w[-1]))
        if full:
            q = evaluate_state(sy.disc, sy.nodes, pv, x)
            return q.energy, q.d
        energies = getattr(st.kkt, "energies", None)
        if energies is not None and not cell_energies_off:  # from the step's own check
            q = light_state(sy.disc, sy.nodes, pv, x, energies)
        else:
            q = evaluate_state(sy.disc, sy.nodes, pv, x, contact=False)
        return q.energy, q.d


def trace_casshell(model, ks, n, w):
    """Three nested tracks n, n/2, n/4 stepped together; d and E at each k are the
    three-level (Romberg) extrapolation, as ``solve()`` reports it."""
    sc, md = get_scene("volvox"), get_model(model)
    p = sc.resolve(None, k=ks[0], w=w)
    span = abs(ks[-1] - ks[0])
    t0, c0 = time.perf_counter(), time.thread_time()
    tracks = [Track(sc, md, p, m, span) for m in (n, n // 2, n // 4)]
    setup, cpu_setup = time.perf_counter() - t0, time.thread_time() - c0
    nested = max(float(np.max(np.abs(a.sys.nodes[::2] - b.sys.nodes)))
                 for a, b in zip(tracks, tracks[1:]))
    pts = []
    t_run, c_run = time.perf_counter(), time.thread_time()
    t_contact = 0.0
    for i, k in enumerate(ks):
        vals, secs, infos = [], [], []
        for tr in tracks:
            t = time.perf_counter()
            infos.append(tr.start(k) if i == 0 else tr.step(k))
            vals.append(tr.values())
            secs.append(time.perf_counter() - t)
        if i == 1:  # E from the check's cell energies equals the post-processed one
            t, c = time.perf_counter(), time.thread_time()
            for tr, (E, _) in zip(tracks, vals):
                E2, _ = tr.values(cell_energies_off=True)
                assert abs(E2 - E) <= 1e-12 * abs(E), (E, E2)
            t_run += time.perf_counter() - t
            c_run += time.thread_time() - c
        if i == 0:  # the cheap E, d agree with evaluate_state's (timed apart, not counted)
            t, c = time.perf_counter(), time.thread_time()
            Ef2, df2 = tracks[0].values(full=True)
            t_contact = time.perf_counter() - t
            c_run += time.thread_time() - c
            Ef, df = vals[0]
            assert abs(Ef2 - Ef) <= 1e-13 * abs(Ef) + 1e-16 and abs(df2 - df) <= 1e-13, (Ef, Ef2, df, df2)
            t_run += t_contact
        (Ef, df), (Ec, dc), (Eq, dq) = vals
        E, d, err, _ = estimate(*(tr.level(Ei, di) for tr, (Ei, di) in zip(tracks, vals)))
        pts.append({"k": k, "d": d, "energy": E, "extrapolation": err.method,
                    "error_d": err.d, "error_energy": err.energy,
                    "d_richardson": err.richardson_d,
                    "d_fine": df, "d_coarse": dc, "d_quarter": dq,
                    "energy_fine": Ef, "energy_coarse": Ec, "energy_quarter": Eq,
                    "seconds": sum(secs), "seconds_fine": secs[0], "seconds_coarse": secs[1],
                    "seconds_quarter": secs[2],
                    "fine": infos[0], "coarse": infos[1], "quarter": infos[2]})
    run, cpu_run = time.perf_counter() - t_run, time.thread_time() - c_run
    steps = pts[1:]
    return {"n": n, "n_coarse": n // 2, "n_quarter": n // 4, "nested_mesh_mismatch": nested,
            "setup_seconds": setup, "start_seconds": pts[0]["seconds"],
            "stepping_seconds": run - pts[0]["seconds"], "run_seconds": run,
            "total_seconds": setup + run,
            "cpu_setup_seconds": cpu_setup, "cpu_run_seconds": cpu_run,
            "cpu_total_seconds": cpu_setup + cpu_run,
            "evaluate_state_seconds_fine_not_counted": t_contact,
            "median_step_seconds": statistics.median(q["seconds"] for q in steps),
            "median_step_seconds_by_mesh": {
                str(n): statistics.median(q["seconds_fine"] for q in steps),
                str(n // 2): statistics.median(q["seconds_coarse"] for q in steps),
                str(n // 4): statistics.median(q["seconds_quarter"] for q in steps)},
            "newton_iterations_by_mesh": {
                str(m): dict(collections.Counter(q[key]["iterations"] for q in steps))
                for m, key in ((n, "fine"), (n // 2, "coarse"), (n // 4, "quarter"))},
            "steps_not_plain_newton": [(q["k"], q["fine"]["how"], q["coarse"]["how"],
                                        q["quarter"]["how"]) for q in steps
                                       if any(q[key]["how"] != "newton"
                                              for key in ("fine", "coarse", "quarter"))],
            "points": pts}


# ------------------------------------------------------------------------ BVP
def trace_bvp(model, ks, w, tol, keep=()):
    sc, md = get_scene("volvox"), get_model(model)
    pts, kept = [], {}
    g = None
    t_run, c_run = time.perf_counter(), time.thread_time()
    for i, k in enumerate(ks):
        t = time.perf_counter()
        how = "cold" if g is None else "warm"
        try:
            new = solve_el(sc, md, {"k": k, "w": w}, guess=g, tol=tol)
        except SolverError:
            if g is None:
                raise
            new = None
            k0 = g.params["k"]
            for m in (2, 4, 8):
                cur = g
                try:
                    for j in range(1, m + 1):
                        cur = solve_el(sc, md, {"k": k0 + (k - k0) * j / m, "w": w},
                                       guess=cur, tol=tol)
                except SolverError:
                    continue
                new, how = cur, f"warm x{m}"
                break
            if new is None:
                raise
        g = new
        sec = time.perf_counter() - t
        pts.append({"k": k, "d": g.d, "energy": g.energy, "seconds": sec, "nodes": g.nodes,
                    "how": how})
        if any(abs(k - c) < 1e-12 for c in keep):
            kept[k] = g
    run, cpu = time.perf_counter() - t_run, time.thread_time() - c_run
    return {"tol": tol, "total_seconds": run, "cpu_total_seconds": cpu,
            "start_seconds": pts[0]["seconds"],
            "stepping_seconds": run - pts[0]["seconds"],
            "median_step_seconds": statistics.median(q["seconds"] for q in pts[1:]),
            "max_nodes": max(q["nodes"] for q in pts),
            "steps_not_plain_warm": [(q["k"], q["how"]) for q in pts[1:] if q["how"] != "warm"],
            "points": pts}, kept


def check(model, w, kept, cas, bvp, tol=1e-10):
    sc, md = get_scene("volvox"), get_model(model)
    out = []
    for k, g in sorted(kept.items()):
        t = time.perf_counter()
        r = solve_el(sc, md, {"k": k, "w": w}, guess=g, tol=tol)
        cp = next(q for q in cas["points"] if abs(q["k"] - k) < 1e-12)
        bp = next(q for q in bvp["points"] if abs(q["k"] - k) < 1e-12)
        out.append({"k": k, "ref_tol": tol, "ref_d": r.d, "ref_energy": r.energy,
                    "ref_nodes": r.nodes, "ref_seconds": time.perf_counter() - t,
                    "casshell_extrapolated_error_d": abs(cp["d"] - r.d),
                    "casshell_fine_error_d": abs(cp["d_fine"] - r.d),
                    "bvp_trace_error_d": abs(bp["d"] - r.d),
                    "casshell_extrapolated_rel_error_energy": abs(cp["energy"] - r.energy) / abs(r.energy),
                    "bvp_trace_rel_error_energy": abs(bp["energy"] - r.energy) / abs(r.energy)})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="k step 0.2, check at k = 8 only")
    ap.add_argument("--n", type=int, default=None, help="casshell mesh (default: from accuracy.json)")
    ap.add_argument("--bvp-tol", type=float, default=1e-4)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--stop", type=float, default=8.0)
    ap.add_argument("--models", nargs="*", default=list(MODELS))
    ap.add_argument("--out", default=str(RESULTS / "trace_vs_bvp.json"))
    args = ap.parse_args(argv)
    step = 0.2 if args.quick else 0.1
    npts = int(round(args.stop / step))
    ks = [round(i * step, 10) for i in range(npts + 1)]
    checks = (args.stop,) if args.quick else tuple(c for c in (2.0, 4.0, 6.0, 8.0) if c <= args.stop)
    if args.n is None:
        n, n_source = n_from_accuracy(RESULTS / "accuracy.json")
    else:
        n, n_source = args.n, "--n"
    res = {"benchmark": "trace_vs_bvp", "scene": "volvox", "w": args.w, "k": ks, "n": n,
           "n_source": n_source, "bvp_tol": args.bvp_tol, "quick": args.quick,
           "target_d": TARGET, "machine": machine_info(),
           "threads": {"pinned_before_numpy": PINNED,
                       **{v: os.environ.get(v) for v in THREAD_VARIABLES}},
           "models": {}}
    t_all = time.perf_counter()
    for model in args.models:
        print(f"[trace_vs_bvp] {model}: casshell n={n} (+{n // 2}, {n // 4}) ...", flush=True)
        cas = trace_casshell(model, ks, n, args.w)
        print(f"[trace_vs_bvp] {model}: BVP tol {args.bvp_tol:g} ...", flush=True)
        bvp, kept = trace_bvp(model, ks, args.w, args.bvp_tol, keep=checks)
        dd = [abs(a["d"] - b["d"]) for a, b in zip(cas["points"], bvp["points"])]
        dd_fine = [abs(a["d_fine"] - b["d"]) for a, b in zip(cas["points"], bvp["points"])]
        print(f"[trace_vs_bvp] {model}: checks at k={checks} (BVP tol 1e-10) ...", flush=True)
        chk = check(model, args.w, kept, cas, bvp)
        res["models"][model] = {
            "casshell": cas, "bvp": bvp, "checks": chk,
            "max_abs_d_diff": max(dd), "argmax_k": ks[int(np.argmax(dd))],
            "max_abs_d_diff_fine_vs_bvp": max(dd_fine),
            "ratio_bvp_over_casshell_total": bvp["total_seconds"] / cas["total_seconds"],
            "ratio_bvp_over_casshell_excluding_setup": bvp["total_seconds"] / cas["run_seconds"],
            "ratio_median_step": bvp["median_step_seconds"] / cas["median_step_seconds"],
            "ratio_cpu_total": bvp["cpu_total_seconds"] / cas["cpu_total_seconds"]}
    out = write_results(res, args.out, t_all)

    print(f"\nvolvox w={args.w:g}, k = 0..{args.stop:g} step {step:g} ({len(ks)} points); "
          f"casshell n={n}, n/2, n/4, three-level extrapolated d (n from {n_source}); "
          f"BVP tol {args.bvp_tol:g}, warm starts")
    hdr = (f"{'model':>14} | {'cas setup':>9} {'cas run':>8} {'cas total':>9} {'cas step':>9} | "
           f"{'bvp total':>9} {'bvp step':>9} | {'ratio tot':>9} {'ratio run':>9} {'ratio step':>10} | "
           f"{'max|dd|':>8} {'at k':>5} {'max|dd| plain':>13}")
    print(hdr)
    print("-" * len(hdr))
    for model, m in res["models"].items():
        c, b = m["casshell"], m["bvp"]
        print(f"{model:>14} | {c['setup_seconds']:9.2f} {c['run_seconds']:8.2f} "
              f"{c['total_seconds']:9.2f} {c['median_step_seconds']:9.4f} | "
              f"{b['total_seconds']:9.2f} {b['median_step_seconds']:9.4f} | "
              f"{m['ratio_bvp_over_casshell_total']:9.2f} "
              f"{m['ratio_bvp_over_casshell_excluding_setup']:9.2f} {m['ratio_median_step']:10.2f} | "
              f"{m['max_abs_d_diff']:8.1e} {m['argmax_k']:5.1f} {m['max_abs_d_diff_fine_vs_bvp']:13.1e}")
    print("(times in s; 'step' = median per-step time; ratios = BVP / casshell; "
          "'run' excludes casshell's NLP/KKT build)")
    for model, m in res["models"].items():
        print(f"  {model}: CPU time of the thread (not counting waits for a busy machine's "
              f"cores): casshell {m['casshell']['cpu_total_seconds']:.3f} s, BVP "
              f"{m['bvp']['cpu_total_seconds']:.2f} s, ratio {m['ratio_cpu_total']:.1f}; "
              f"load average {res['machine'].get('loadavg')}")
    for model, m in res["models"].items():
        by = m["casshell"]["median_step_seconds_by_mesh"]
        print(f"  {model}: median casshell step per mesh (ms): "
              + ", ".join(f"n={k}: {v * 1e3:.2f}" for k, v in by.items())
              + f"; Newton iterations {m['casshell']['newton_iterations_by_mesh']}")
    print("\nchecks against BVP tol 1e-10:")
    print(f"{'model':>14} {'k':>4} | {'cas extrap err d':>16} {'cas plain err d':>15} "
          f"{'bvp-trace err d':>15} | {'cas rel err E':>13} {'bvp rel err E':>13}")
    for model, m in res["models"].items():
        for q in m["checks"]:
            print(f"{model:>14} {q['k']:4.1f} | {q['casshell_extrapolated_error_d']:16.2e} "
                  f"{q['casshell_fine_error_d']:15.2e} {q['bvp_trace_error_d']:15.2e} | "
                  f"{q['casshell_extrapolated_rel_error_energy']:13.2e} "
                  f"{q['bvp_trace_rel_error_energy']:13.2e}")
        for what, lst in (("casshell", m["casshell"]["steps_not_plain_newton"]),
                          ("bvp", m["bvp"]["steps_not_plain_warm"])):
            if lst:
                print(f"  {model} {what}: split/fallback steps: {lst}")
    print(f"\ntotal {res['seconds']:.1f}s; wrote {out}")


if __name__ == "__main__":
    main()
