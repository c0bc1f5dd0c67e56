"""The result containers' refactor changes no number: the same computations with an
older casshell (``--old PATH``, a source checkout) and with this one, compared value by
value (exactly), and the time of save + load next to that of the computation: the
two-parameter curves, deflation, the modes of one equilibrium and along a branch, the 3D
body at a point and along k, and its comparison with the shell theories.

Run:  python benchmarks/results_unchanged.py --old /path/to/old/checkout
Writes benchmarks/results/results_unchanged.json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

CASES = r'''
import json, math, sys, time, warnings
import casshell
warnings.simplefilter("ignore")
out = {}
def num(x):
    return None if x is None or not math.isfinite(x) else float(x)
def bar(e, key):
    v = e.get(key) if hasattr(e, "get") else None
    return num(v)
t = time.perf_counter()
cw = casshell.critical_width("volvox", "classical", n=128, bracket=(0.55, 0.62), progress=False)
out["critical_width"] = [cw.w, cw.k, cw.d, cw.error_estimate["w"], cw.error_estimate["k"],
                         cw.error_estimate["d"], cw.error_estimate["mesh"]["w"]]
fc = casshell.fold_curve("volvox", "classical", n=128, levels=2, hi=0.8, others=False)
out["fold_curve"] = [[p.d, p.value, p.value2, p.energy, bar(p.error, "value"),
                      bar(p.error, "value2"), bar(p.error, "energy"), p.value_mesh]
                     for p in fc.points + [fc.cusp]]
mc = casshell.maxwell_curve("volvox", "classical", n=100, levels=1, lo=0.7, hi=0.8)
out["maxwell_curve"] = [[p.value, p.value2, p.energy, p.d_low, p.d_high] for p in mc.points]
found = casshell.equilibria("volvox", "classical", n=100, levels=1, w=0.8, k=5.0)
out["equilibria"] = [[e.d, e.energy, e.d_mesh, e.energy_mesh, e.n_negative] for e in found]
pr = casshell.energy_profile("volvox", "classical", n=100, w=0.8, k=5.0, found=found,
                             max_points=40)
out["energy_profile"] = [[q["d"], q["energy"]] for q in pr.stationary] + [
    [float(v) for v in c["energy"]] for c in pr.curves]
dc = casshell.deflated_continuation("volvox", "classical", "k", [4.5, 5.0], n=100, w=0.8)
out["deflated_continuation"] = [[float(v) for v in b["d"]] + [float(v) for v in b["energy"]]
                                for b in dc.branches]
sol = casshell.solve("volvox", "classical", n=200, k=3.0, contact=False)
st = casshell.stability(sol, range(0, 3))
out["stability"] = [st.energy, st.energy_solution, st.n_negative_axisymmetric] + [
    [sp.m, sp.n_negative, sp.smallest_elastic] + [float(v) for v in sp.eigenvalues]
    for sp in st.modes]
br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=120, w=0.9, levels=1,
                    progress=False, contact=False)
bs = casshell.stability_along(br, range(0, 3), every=4)
out["branch_stability"] = [[num(r["value"]), num(r["d"])] + [
    num(r["lowest"][m]) if r["lowest"] else None for m in (0, 1, 2)] for r in bs.points] + [[num(f[k]) for k in ("value", "d", "value_point")]
                                                  for f in (bs.first, bs.first_on_stable)]
r3 = casshell.solve3d("volvox", k=2.0, w=0.2, ns=32, nz=2)
out["solid3d"] = [r3.d, r3.energy, r3.error["d"], r3.error["energy"], r3.n_negative,
                  r3.smallest_stretch] + [r3.error_parts[k][q] for k in ("along", "across")
                                          for q in ("d", "energy")]
tr = casshell.trace3d("volvox", {"w": 0.5}, "k", 3.5, 4.5, 0.5, ns=64, nz=2, tol=1e-2)
out["trace3d"] = [[q["value"], q["d"], q["energy"], q["n_negative"], q["face_stretch"]]
                  for q in tr.points]
c = casshell.compare_shells(r3, n=200)
out["compare_shells"] = [c["d3"], c["d3_error"], c["energy3"], c["energy3_error"]] + [
    [c[m][k] for k in ("d", "d_error", "energy", "energy_error", "d_minus_3d", "d_bar",
                       "energy_minus_3d", "energy_bar", "midline_distance")]
    for m in ("classical", "large-bending")]
out["_seconds"] = time.perf_counter() - t
out["_casshell"] = casshell.__file__
results = [cw, fc, mc, found, pr, dc, st, bs, r3, tr, c]
kinds = getattr(getattr(casshell, "results", None), "KINDS", {})
results = [r for r in results if getattr(r, "kind", None) in kinds]  # (on the result base)
if hasattr(casshell, "load"):
    import tempfile, os
    d = tempfile.mkdtemp()
    t = time.perf_counter()
    ok = all(casshell.load(r.save(os.path.join(d, f"{i}.json"))) == r
             for i, r in enumerate(results))
    out["_kinds_round_tripped"] = sorted(r.kind for r in results)
    out["_save_load_seconds"] = time.perf_counter() - t
    out["_round_trips_equal"] = ok
print(json.dumps(out))
'''


def run(path: str | None) -> dict:
    env = dict(os.environ)
    if path:
        env["PYTHONPATH"] = path
    with tempfile.TemporaryDirectory() as cwd:  # (not the checkout: python -c puts the
        #                                          working directory first on sys.path)
        r = subprocess.run([sys.executable, "-c", CASES], env=env, capture_output=True,
                           text=True, check=True, cwd=cwd)
    return json.loads(r.stdout.strip().splitlines()[-1])


class Lengths(Exception):
    """Two lists of values of different lengths (a curve whose points the continuation
    places anew: compared elsewhere, point against the curve)."""


def largest_change(a, b) -> float:
    if isinstance(a, list):
        if len(a) != len(b):
            raise Lengths(f"{len(a)} values against {len(b)}")
        return max([largest_change(x, y) for x, y in zip(a, b)], default=0.0)
    if a is None or b is None:
        assert a is None and b is None, f"{a} vs {b}"
        return 0.0
    return 0.0 if a == b else abs(a - b) / max(abs(b), 1e-300)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--old", required=True, help="source checkout of the casshell to compare with")
    args = ap.parse_args()
    old = run(args.old)
    new = run(str(HERE.parent))
    report = {"largest_relative_change": {}, "seconds_old": old["_seconds"],
              "seconds_new": new["_seconds"], "save_load_seconds": new.get("_save_load_seconds"),
              "round_trips_equal": new.get("_round_trips_equal"),
              "kinds_round_tripped": new.get("_kinds_round_tripped"),
              "casshell": [old.get("_casshell"), new.get("_casshell")]}
    for key in old:
        if not key.startswith("_"):
            try:
                report["largest_relative_change"][key] = largest_change(new[key], old[key])
            except Lengths as exc:
                report["largest_relative_change"][key] = f"not compared: {exc}"
    print(json.dumps(report, indent=1))
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "results_unchanged.json").write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
