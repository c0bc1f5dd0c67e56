"""The cost of one 3D point against one shell solve, in one process, interleaved.

One 3D point with its error bar (``casshell.solve3d`` at ns = 256, nz = 8 with its two
halved meshes; Volvox k = 2, w = 0.2) against one extrapolated shell solve at the same
parameters, large-bending (default mesh and error estimate) and classical without
contact (the acceptance ratio of benchmarks/analysis_cost.py, ``solid_cost``): after
one warm-up call of each (compilation, systems built), ``--reps`` repetitions
alternating the three; the ratios of the medians.  Then the 3D points of POINTS (d,
energy, error bars, each mesh's Newton iterations).  With ``--old PATH`` the same
measurement runs in a subprocess on the code at PATH (e.g. /work/main, the code
before), and the two codes' d, E and error bars are compared, at every point.

Run:  python benchmarks/solid3d_cost.py [--reps 5] [--old /work/main]
Writes benchmarks/results/solid3d_cost.json.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
POINT = {"k": 2.0, "w": 0.2}
POINTS = [{"k": 2.0, "w": 0.5}, {"k": 4.0, "w": 0.2}, {"k": 7.0, "w": 0.2}]


def _point(r) -> dict:
    return {"d": r.d, "energy": r.energy, "error": {q: r.error[q] for q in ("d", "energy")},
            "n_negative": r.n_negative,
            "levels": [{k: v for k, v in lev.items() if k != "seconds"} for lev in r.levels]}


def measure(reps: int) -> dict:
    """Interleaved timings of solve3d and the shell solves in this process, then the
    3D points of POINTS."""
    import casshell
    from casshell.solid import solve3d

    def classical():
        return casshell.solve("volvox", "classical", params=POINT, contact=False)

    t = time.perf_counter()
    first = solve3d("volvox", n=256, nz=8, params=POINT)
    first_seconds = time.perf_counter() - t
    casshell.solve("volvox", "large-bending", params=POINT)
    classical()
    solid, shell, free = [], [], []
    for _ in range(reps):
        t = time.perf_counter()
        r = solve3d("volvox", n=256, nz=8, params=POINT)
        solid.append(time.perf_counter() - t)
        t = time.perf_counter()
        s = casshell.solve("volvox", "large-bending", params=POINT)
        shell.append(time.perf_counter() - t)
        t = time.perf_counter()
        classical()
        free.append(time.perf_counter() - t)
    points = []
    for p in POINTS:
        try:
            points.append({"params": p, **_point(solve3d("volvox", params=p, progress=False))})
        except casshell.errors.CasshellError as exc:
            points.append({"params": p, "error_message": str(exc)})
    return {"code": str(Path(casshell.__file__).resolve().parents[1]),
            "solid_seconds": solid, "shell_seconds": shell,
            "classical_free_seconds": free,
            "solid_first_call_seconds": first_seconds,
            "ratio_of_medians": statistics.median(solid) / statistics.median(shell),
            "ratios": [a / b for a, b in zip(solid, shell)],
            "ratio_to_classical_free": statistics.median(solid) / statistics.median(free),
            "ratios_to_classical_free": [a / b for a, b in zip(solid, free)],
            **_point(r), "first_d": first.d, "shell_d": s.d, "shell_energy": s.energy,
            "points": points}


def _changes(new: dict, old: dict) -> dict:
    """The largest differences of d, E, their error bars and the levels' d and E."""
    def diff(a, b):
        return {"d": abs(a["d"] - b["d"]), "energy": abs(a["energy"] - b["energy"]),
                "d_error": abs(a["error"]["d"] - b["error"]["d"]),
                "energy_error": abs(a["error"]["energy"] - b["error"]["energy"]),
                "levels_d": max(abs(x["d"] - y["d"]) for x, y in zip(a["levels"], b["levels"])),
                "levels_energy": max(abs(x["energy"] - y["energy"])
                                     for x, y in zip(a["levels"], b["levels"])),
                "iterations_new": [x["iterations"] for x in a["levels"]],
                "iterations_old": [y["iterations"] for y in b["levels"]]}
    out = {"main_point": diff(new, old), "points": []}
    for a, b in zip(new["points"], old["points"]):
        out["points"].append({"params": a["params"], **(diff(a, b) if "d" in a and "d" in b
                                                        else {"failed": True})})
    rows = [out["main_point"]] + [r for r in out["points"] if "d" in r]
    out["largest"] = {q: max(r[q] for r in rows) for q in
                      ("d", "energy", "d_error", "energy_error", "levels_d", "levels_energy")}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--old", help="also measure the code at this path (a subprocess)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(measure(args.reps)))
        return 0
    new = measure(args.reps)
    out = {"point": {"scene": "volvox", **POINT, "ns": 256, "nz": 8}, "new": new}
    if args.old:
        env = {**os.environ, "PYTHONPATH": str(Path(args.old).resolve())}
        run = subprocess.run([sys.executable, __file__, "--worker", "--reps", str(args.reps)],
                             env=env, capture_output=True, text=True, check=True, cwd="/")
        old = json.loads(run.stdout.strip().splitlines()[-1])
        out["old"] = old
        out["speedup_3d"] = statistics.median(old["solid_seconds"]) / statistics.median(new["solid_seconds"])
        out["changes"] = _changes(new, old)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "solid3d_cost.json").write_text(json.dumps(out, indent=1))
    for name in ("old", "new"):
        if name in out:
            q = out[name]
            print(f"{name}: 3D {statistics.median(q['solid_seconds']):.3f} s, large-bending "
                  f"{1e3 * statistics.median(q['shell_seconds']):.1f} ms (ratio "
                  f"{q['ratio_of_medians']:.0f}), classical without contact "
                  f"{1e3 * statistics.median(q['classical_free_seconds']):.1f} ms (ratio "
                  f"{q['ratio_to_classical_free']:.0f}; per repetition "
                  + ", ".join(f"{v:.0f}" for v in q["ratios_to_classical_free"])
                  + f"); d = {q['d']:.12f} +- {q['error']['d']:.1e}", flush=True)
    if "changes" in out:
        c = out["changes"]
        print(f"3D speed-up {out['speedup_3d']:.2f}x; largest changes over "
              f"{1 + len(c['points'])} points: "
              + ", ".join(f"{k} {v:.1e}" for k, v in c["largest"].items()))
        for r in [c["main_point"]] + c["points"]:
            print(f"  {r.get('params', POINT)}: iterations new {r.get('iterations_new')}, "
                  f"old {r.get('iterations_old')}" + (" (failed)" if r.get("failed") else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
