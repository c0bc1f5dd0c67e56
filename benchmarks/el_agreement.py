"""``casshell solve volvox --json`` at default settings against the Euler-Lagrange BVP.

Acceptance check of the default solve: for each point (the paper's Fig. 5 points and
points off the paper, classical and large-bending models) the whole command line
``python -m casshell solve volvox --model M --set ... --json`` is run as a
subprocess (default n and mesh), and its "d" and "energy" are compared with an
independent reference computed in the same run: :func:`casshell.verify.solve_el`
(scipy ``solve_bvp`` on the Appendix-B Euler-Lagrange equations, series pole treatment,
tol 1e-10), reached by natural continuation in k from k = 0
(:func:`casshell.verify.continue_el`: it follows the branch from the undeformed shell,
independently of the minimiser); if the continuation fails, a direct solve.
A point passes if both relative errors are <= 1e-6.

The JSON's "d", "energy" and "error" (the error bars, {"d": ..., "energy": ...}) are
read from the top level.  Output of the older format (no "error" key, extrapolated
values under "error_estimate") is read from error_estimate["extrapolated_d"],
["extrapolated_energy"] and the error bars from ["extrapolated_error_d"],
["extrapolated_error_energy"]; the "source" column says which was used.

The subprocess imports the same casshell as this script (its folder is put first on
PYTHONPATH and the interpreter runs with -P, so the current directory does not
shadow it); both paths are recorded and a mismatch stops the run.

Run:  python benchmarks/el_agreement.py [--points LABEL ...] [--out PATH]
Writes benchmarks/results/el_agreement.json (strict JSON; NaN written as null).
Exit status 1 if any point misses 1e-6 (or fails), else 0.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

try:
    import casshell
except ImportError:  # not installed and not on PYTHONPATH: use this checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import casshell

from casshell.errors import SolverError  # noqa: E402
from casshell.verify import continue_el, solve_el  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SCENE = "volvox"
MODELS = ("classical", "large-bending")
REL_TOL = 1e-6
EL_TOL = 1e-10

#: (label, scene parameters other than the defaults t=0.15, fp=0.8, s0=1.5, delta=0.02)
FIG5_POINTS = [
    ("fig5 k=2 w=0.2", {"k": 2.0, "w": 0.2}),
    ("fig5 k=8.5 w=0.5", {"k": 8.5, "w": 0.5}),
]
#: off the paper; max|eta| = 0.78 t k (in the bend region) is <= 0.94 at all of them
OFF_POINTS = [
    ("t=0.1 k=4 w=0.35", {"t": 0.1, "k": 4.0, "w": 0.35}),
    ("t=0.2 k=4 w=0.35", {"t": 0.2, "k": 4.0, "w": 0.35}),
    ("t=0.1 k=6 w=0.35", {"t": 0.1, "k": 6.0, "w": 0.35}),
    ("t=0.2 k=6 w=0.35", {"t": 0.2, "k": 6.0, "w": 0.35}),
    ("s0=1.3 k=4 w=0.35", {"s0": 1.3, "k": 4.0, "w": 0.35}),
    ("s0=1.7 k=4 w=0.35", {"s0": 1.7, "k": 4.0, "w": 0.35}),
    ("s0=1.3 k=6 w=0.35", {"s0": 1.3, "k": 6.0, "w": 0.35}),
    ("s0=1.7 k=6 w=0.35", {"s0": 1.7, "k": 6.0, "w": 0.35}),
    ("t=0.2 s0=1.7 k=4 w=0.5", {"t": 0.2, "s0": 1.7, "k": 4.0, "w": 0.5}),
    ("t=0.1 s0=1.7 k=4 w=0.5", {"t": 0.1, "s0": 1.7, "k": 4.0, "w": 0.5}),
    ("t=0.1 s0=1.3 k=6 w=0.2", {"t": 0.1, "s0": 1.3, "k": 6.0, "w": 0.2}),
]
POINTS = FIG5_POINTS + OFF_POINTS


# ------------------------------------------------------------------------ helpers
def clean(x):
    """Strict-JSON copy: NaN/inf -> None, numpy scalars/arrays/tuples -> Python."""
    if isinstance(x, dict):
        return {str(k): clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if hasattr(x, "tolist"):  # numpy
        return clean(x.tolist())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x


def num(x) -> float:
    """float(x), NaN for None or anything that is not a number."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b != 0 else math.nan


def casshell_root() -> str:
    """Folder holding the imported casshell package."""
    return str(Path(casshell.__file__).resolve().parents[1])


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [casshell_root()] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def child_casshell_file(env) -> str:
    r = subprocess.run([sys.executable, "-P", "-c", "import casshell; print(casshell.__file__)"],
                       capture_output=True, text=True, env=env, check=True)
    return str(Path(r.stdout.strip()).resolve())


# ------------------------------------------------------------------------ the two routes
def run_cli(model: str, params: dict, env, n: int | None = None,
            module: str = "casshell") -> dict:
    argv = [sys.executable, "-P", "-m", module, "solve", SCENE, "--model", model]
    for k, v in params.items():
        argv += ["--set", f"{k}={v:g}"]
    if n is not None:
        argv += ["--n", str(n)]
    argv.append("--json")
    t0 = time.perf_counter()
    r = subprocess.run(argv, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    out = {"argv": argv[1:], "returncode": r.returncode, "wall_seconds": wall}
    try:
        j = json.loads(r.stdout)  # json accepts the NaN tokens casshell may print
    except ValueError:
        out.update(ok=False, stderr=r.stderr[-2000:], stdout=r.stdout[-2000:])
        return out
    if isinstance(j.get("error"), dict):
        source = "top-level d/energy/error"
        d, e = num(j.get("d")), num(j.get("energy"))
        err_d, err_e = num(j["error"].get("d")), num(j["error"].get("energy"))
    else:
        source = "error_estimate extrapolated_* (pre-restructuring JSON)"
        ee = j.get("error_estimate") or {}
        d, e = num(ee.get("extrapolated_d")), num(ee.get("extrapolated_energy"))
        err_d = num(ee.get("extrapolated_error_d"))
        err_e = num(ee.get("extrapolated_error_energy"))
    out.update(ok=True, source=source, d=d, energy=e, error_d=err_d, error_energy=err_e,
               top_level_d=num(j.get("d")), top_level_energy=num(j.get("energy")),
               n=j.get("n"), mesh=j.get("mesh"), converged=j.get("converged"),
               status=j.get("status"), solve_seconds=num(j.get("solve_seconds")),
               max_abs_eta=num(j.get("max_abs_eta")), message=j.get("message"),
               error_estimate_method=(j.get("error_estimate") or {}).get("extrapolation"))
    return out


def el_reference(model: str, params: dict, tol: float = EL_TOL) -> dict:
    """Euler-Lagrange E, d: continuation in k from 0 (direct solve if that fails)."""
    t0 = time.perf_counter()
    try:
        r = continue_el(SCENE, model, params, name="k", start=0.0, tol=tol)
        route = "continuation in k from 0"
    except SolverError as exc:
        first = str(exc)
        try:
            r = solve_el(SCENE, model, params, tol=tol)
            route = f"direct (continuation failed: {first})"
        except SolverError as exc2:
            return {"ok": False, "error": f"{first}; direct: {exc2}",
                    "seconds": time.perf_counter() - t0}
    st = r.settings
    return {"ok": bool(r.success), "d": r.d, "energy": r.energy,
            "energy_3pt_quadrature_minus_5pt": r.energy_quadrature - r.energy,
            "route": route, "continuation": st.get("continuation"), "nodes": r.nodes,
            "tol": st.get("tol"), "pole_method": st.get("pole_method"),
            "pole_offset": st.get("pole_offset"), "max_nodes": st.get("max_nodes"),
            "message": r.message, "seconds": time.perf_counter() - t0}


# ------------------------------------------------------------------------ main
def fmt(x, spec):
    return format(x, spec) if isinstance(x, (int, float)) and math.isfinite(x) else "-"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(RESULTS / "el_agreement.json"),
                    help="result JSON (default benchmarks/results/el_agreement.json)")
    ap.add_argument("--points", nargs="*", default=None, metavar="LABEL",
                    help="only these point labels (default: all)")
    ap.add_argument("--models", nargs="*", default=list(MODELS))
    ap.add_argument("--el-tol", type=float, default=EL_TOL, help="solve_bvp tolerance")
    ap.add_argument("--n", type=int, default=None, help="pass --n to the CLI (default: none)")
    ap.add_argument("--cli-module", default="casshell",
                    help="module run with python -m (default casshell)")
    args = ap.parse_args(argv)

    t_start = time.perf_counter()
    env = child_env()
    here = str(Path(casshell.__file__).resolve())
    child = child_casshell_file(env)
    if child != here:
        print(f"subprocess imports {child}, this script {here}: stop", file=sys.stderr)
        return 2
    print(f"casshell: {here}")
    labels = {lab for lab, _ in POINTS}
    if args.points:
        bad = set(args.points) - labels
        if bad:
            ap.error(f"unknown points {sorted(bad)}; known: {[lab for lab, _ in POINTS]}")
    points = [(lab, p) for lab, p in POINTS if not args.points or lab in args.points]

    rows = []
    for label, params in points:
        for model in args.models:
            cli = run_cli(model, params, env, args.n, args.cli_module)
            ref = el_reference(model, params, args.el_tol)
            row = {"point": label, "fig5": label.startswith("fig5"), "model": model,
                   "params": params, "cli": cli, "reference": ref}
            if cli.get("ok") and ref.get("ok"):
                rd, re_ = rel(cli["d"], ref["d"]), rel(cli["energy"], ref["energy"])
                row.update(rel_error_d=rd, rel_error_energy=re_,
                           abs_error_d=abs(cli["d"] - ref["d"]),
                           abs_error_energy=abs(cli["energy"] - ref["energy"]),
                           error_bar_over_true_d=cli["error_d"] / abs(cli["d"] - ref["d"])
                           if cli["d"] != ref["d"] else math.nan,
                           passed=bool(rd <= REL_TOL and re_ <= REL_TOL
                                       and cli["returncode"] == 0))
            else:
                row.update(rel_error_d=math.nan, rel_error_energy=math.nan, passed=False)
            rows.append(row)
            print(f"{label:24s} {model:13s} "
                  f"d={fmt(cli.get('d'), '.12f')} E={fmt(cli.get('energy'), '.12g')} | "
                  f"ref d={fmt(ref.get('d'), '.12f')} E={fmt(ref.get('energy'), '.12g')} | "
                  f"rel d {fmt(row['rel_error_d'], '.1e')} E {fmt(row['rel_error_energy'], '.1e')} "
                  f"{'ok' if row['passed'] else 'FAIL'}", flush=True)

    head = (f"{'point':24s} {'model':13s} {'d (CLI)':>15s} {'E (CLI)':>15s} "
            f"{'d (EL)':>15s} {'E (EL)':>15s} {'rel err d':>9s} {'rel err E':>9s} "
            f"{'bar d':>8s} {'bar E':>8s} {'eta':>5s} {'CLI s':>6s} {'EL s':>5s}")
    print("\n" + head + "\n" + "-" * len(head))
    for r in rows:
        c, f = r["cli"], r["reference"]
        print(f"{r['point']:24s} {r['model']:13s} {fmt(c.get('d'), '15.12f')} "
              f"{fmt(c.get('energy'), '15.12g')} {fmt(f.get('d'), '15.12f')} "
              f"{fmt(f.get('energy'), '15.12g')} {fmt(r['rel_error_d'], '9.1e')} "
              f"{fmt(r['rel_error_energy'], '9.1e')} {fmt(c.get('error_d'), '8.1e')} "
              f"{fmt(c.get('error_energy'), '8.1e')} {fmt(c.get('max_abs_eta'), '5.3f')} "
              f"{fmt(c.get('wall_seconds'), '6.2f')} {fmt(f.get('seconds'), '5.1f')}"
              + ("" if r["passed"] else "  FAIL"))
    n_fail = sum(not r["passed"] for r in rows)
    sources = sorted({r["cli"].get("source") for r in rows if r["cli"].get("source")})
    print(f"\n{len(rows) - n_fail}/{len(rows)} within {REL_TOL:g} relative; values read from: "
          + "; ".join(sources))

    try:
        from accuracy import machine_info
        machine = machine_info()
    except Exception:  # noqa: BLE001 - only provenance
        machine = {"python": sys.version, "platform": platform.platform(),
                   "cpus": os.cpu_count()}
    result = {"benchmark": "el_agreement", "scene": SCENE, "rel_tol": REL_TOL,
              "el_tol": args.el_tol, "cli_n": args.n, "cli_module": args.cli_module, "casshell_file": here,
              "subprocess_casshell_file": child, "value_sources": sources,
              "machine": machine, "all_passed": n_fail == 0, "n_failed": n_fail,
              "rows": rows, "seconds": time.perf_counter() - t_start}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(clean(result), indent=1, allow_nan=False) + "\n")
    print(f"wrote {out} ({result['seconds']:.0f} s)")
    return 1 if n_fail else 0


if __name__ == "__main__":
    sys.exit(main())
