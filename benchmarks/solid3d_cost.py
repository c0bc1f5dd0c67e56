"""The cost of one 3D point against one shell solve, in one process, interleaved.

One 3D point with its error bar (``casshell.solve3d`` at ns = 256, nz = 8 with its two
halved meshes; Volvox k = 2, w = 0.2) against one extrapolated shell solve at the same
parameters, large-bending (default mesh and error estimate) and classical without
contact (the acceptance ratio of benchmarks/analysis_cost.py, ``solid_cost``): after
one warm-up call of each (compilation, systems built), ``--reps`` repetitions
alternating the three; the ratios of the medians.  Then the 3D points of POINTS (d,
energy, error bars, each mesh's Newton iterations).  With ``--old PATH`` the code at
PATH (e.g. /work/main, the code before) runs in a subprocess that serves the same
calls, alternating with this code's call by call (this code's solve3d, the old one's,
this code's shell solves, the old one's): the speed-up of solve3d old / new from
interleaved medians, each code's ratios to its shell solves, and the two codes' d, E
and error bars compared at every point.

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


class Calls:
    """The calls timed, in this process (the code imported here)."""

    def __init__(self):
        import casshell
        from casshell.solid import solve3d

        self.casshell, self.solve3d, self.last = casshell, solve3d, None

    def code(self):
        return str(Path(self.casshell.__file__).resolve().parents[1])

    def solid(self):
        t = time.perf_counter()
        self.last = self.solve3d("volvox", n=256, nz=8, params=POINT, progress=False)
        return time.perf_counter() - t

    def large(self):
        t = time.perf_counter()
        self.shell = self.casshell.solve("volvox", "large-bending", params=POINT)
        return time.perf_counter() - t

    def free(self):
        t = time.perf_counter()
        self.casshell.solve("volvox", "classical", params=POINT, contact=False)
        return time.perf_counter() - t

    def result(self):
        return {"code": self.code(), **_point(self.last), "shell_d": self.shell.d,
                "shell_energy": self.shell.energy}

    def points(self):
        out = []
        for p in POINTS:
            try:
                out.append({"params": p, **_point(self.solve3d("volvox", params=p,
                                                               progress=False))})
            except self.casshell.errors.CasshellError as exc:
                out.append({"params": p, "error_message": str(exc)})
        return out


class Served:
    """The same calls served by a subprocess on the code at ``path``."""

    def __init__(self, path):
        env = {**os.environ, "PYTHONPATH": str(Path(path).resolve())}
        self.proc = subprocess.Popen([sys.executable, __file__, "--serve"], env=env, cwd="/",
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def __getattr__(self, name):
        def call():
            self.proc.stdin.write(name + "\n")
            self.proc.stdin.flush()
            return json.loads(self.proc.stdout.readline())
        return call

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def serve() -> int:
    calls = Calls()
    for line in sys.stdin:
        print(json.dumps(getattr(calls, line.strip())()), flush=True)
    return 0


def measure(codes: dict, reps: int) -> dict:
    """Interleaved timings of solve3d and the shell solves of each code, after one
    warm-up call of each; then each code's results at POINT and POINTS."""
    times = {name: {"solid_seconds": [], "shell_seconds": [], "classical_free_seconds": []}
             for name in codes}
    first = {name: c.solid() for name, c in codes.items()}
    for c in codes.values():
        c.large()
        c.free()
    for _ in range(reps):
        for key, call in (("solid_seconds", "solid"), ("shell_seconds", "large"),
                          ("classical_free_seconds", "free")):
            for name, c in codes.items():
                times[name][key].append(getattr(c, call)())
    out = {}
    for name, c in codes.items():
        q = times[name]
        solid = statistics.median(q["solid_seconds"])
        out[name] = {**q, "solid_first_call_seconds": first[name],
                     "ratio_of_medians": solid / statistics.median(q["shell_seconds"]),
                     "ratios": [a / b for a, b in zip(q["solid_seconds"], q["shell_seconds"])],
                     "ratio_to_classical_free": solid / statistics.median(q["classical_free_seconds"]),
                     "ratios_to_classical_free": [a / b for a, b in zip(q["solid_seconds"],
                                                                        q["classical_free_seconds"])],
                     **c.result(), "points": c.points()}
    return out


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
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.serve:
        return serve()
    codes = {"new": Calls()}
    if args.old:
        codes["old"] = Served(args.old)
    try:
        out = {"point": {"scene": "volvox", **POINT, "ns": 256, "nz": 8}, "reps": args.reps,
               **measure(codes, args.reps)}
    finally:
        if args.old:
            codes["old"].close()
    if args.old:
        out["speedup_3d"] = (statistics.median(out["old"]["solid_seconds"])
                             / statistics.median(out["new"]["solid_seconds"]))
        out["changes"] = _changes(out["new"], out["old"])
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
