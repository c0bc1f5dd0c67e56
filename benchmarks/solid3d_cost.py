"""The cost of one 3D point against one shell solve, in one process, interleaved.

One 3D point with its error bar (``casshell.solve3d`` at ns = 256, nz = 8 with its two
halved meshes; Volvox k = 2, w = 0.2) against one extrapolated shell solve
(``casshell.solve``, large-bending, default mesh and error estimate) at the same
parameters: after one warm-up call of each (compilation, systems built), ``--reps``
repetitions alternating the two; the ratio of the medians.  With ``--old PATH`` the
same measurement runs in a subprocess on the code at PATH (e.g. /work/main, the code
before), and the two codes' d, E and error bars are compared.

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


def measure(reps: int) -> dict:
    """Interleaved timings of solve3d and the shell solve in this process."""
    import casshell
    from casshell.solid import solve3d

    t = time.perf_counter()
    first = solve3d("volvox", n=256, nz=8, params=POINT)
    first_seconds = time.perf_counter() - t
    casshell.solve("volvox", "large-bending", params=POINT)
    solid, shell = [], []
    for _ in range(reps):
        t = time.perf_counter()
        r = solve3d("volvox", n=256, nz=8, params=POINT)
        solid.append(time.perf_counter() - t)
        t = time.perf_counter()
        s = casshell.solve("volvox", "large-bending", params=POINT)
        shell.append(time.perf_counter() - t)
    return {"code": str(Path(casshell.__file__).resolve().parents[1]),
            "solid_seconds": solid, "shell_seconds": shell,
            "solid_first_call_seconds": first_seconds,
            "ratio_of_medians": statistics.median(solid) / statistics.median(shell),
            "ratios": [a / b for a, b in zip(solid, shell)],
            "d": r.d, "energy": r.energy, "error": {q: r.error[q] for q in ("d", "energy")}, "n_negative": r.n_negative,
            "levels": [{k: v for k, v in lev.items() if k != "seconds"} for lev in r.levels],
            "first_d": first.d, "shell_d": s.d, "shell_energy": s.energy}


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
        out["changes"] = {"d": abs(new["d"] - old["d"]), "energy": abs(new["energy"] - old["energy"]),
                          "d_error": abs(new["error"]["d"] - old["error"]["d"]),
                          "levels_d": max(abs(a["d"] - b["d"]) for a, b in zip(new["levels"], old["levels"])),
                          "levels_energy": max(abs(a["energy"] - b["energy"])
                                               for a, b in zip(new["levels"], old["levels"]))}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "solid3d_cost.json").write_text(json.dumps(out, indent=1))
    for name in ("old", "new"):
        if name in out:
            q = out[name]
            print(f"{name}: 3D {statistics.median(q['solid_seconds']):.3f} s, shell "
                  f"{1e3 * statistics.median(q['shell_seconds']):.1f} ms, ratio "
                  f"{q['ratio_of_medians']:.0f} (per repetition "
                  + ", ".join(f"{v:.0f}" for v in q["ratios"]) + f"); d = {q['d']:.12f} "
                  f"+- {q['error']['d']:.1e}")
    if "changes" in out:
        print(f"3D speed-up {out['speedup_3d']:.1f}x; largest changes: "
              + ", ".join(f"{k} {v:.1e}" for k, v in out["changes"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
