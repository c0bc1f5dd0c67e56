"""trace3d by pseudo-arclength continuation: the old natural continuation against the
new one at common parameter values, and what lies where the natural continuation
stopped (Volvox, default t: w = 0.7 at k = 4.25, w = 0.9 at k = 3.75).

1. ``compare``: the same trace (w = 0.5, k = 3 ... 5 in steps of 0.25 by default) by the
   code at ``--old`` and by this code, each in its own subprocess: the largest change
   of d, E, the smallest stretches at the common values, the inertia, the onset and
   the creasing stretch.
2. ``study``: w = 0.7 and 0.9 followed from k = 2 on the mesh ``--mesh`` and on the
   meshes halved along and across it: where each ends and why (``stopped``), its folds
   (with the difference between the meshes as their error bar), and the last states
   of the curve (d, smallest stretch).

Run:  python benchmarks/solid3d_trace.py [--old /work/main] [--mesh 256 8] [--parts compare study]
Writes benchmarks/results/solid3d_trace.json.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"


def worker(spec: dict) -> dict:
    from casshell.solid import trace3d

    t = time.perf_counter()
    try:
        tr = trace3d("volvox", "large-bending", "k", spec["k0"], spec["k1"], spec["step"],
                     n=spec["ns"], params={"w": spec["w"]}, nz=spec["nz"],
                     tol=spec.get("tol", 1e-3),
                     **({"max_folds": spec["max_folds"]} if "max_folds" in spec else {}))
    except Exception as exc:  # (reported, not raised: one failed mesh is a finding)
        return {"error": f"{type(exc).__name__}: {exc}", "seconds": time.perf_counter() - t}
    out = tr.to_dict()
    out["seconds"] = time.perf_counter() - t
    return out


def run(code: Path, spec: dict) -> dict:
    env = {**os.environ, "PYTHONPATH": str(code)}
    proc = subprocess.run([sys.executable, __file__, "--worker", json.dumps(spec)], env=env,
                          capture_output=True, text=True, cwd="/")
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(old: Path, spec: dict) -> dict:
    return summarise({"spec": spec, "old": run(old, spec), "new": run(ROOT, spec)})


def summarise(out: dict) -> dict:
    """The old and the new trace at their common values, the new one's before its first
    fold (the old one stops there)."""
    a, b = out["old"], out["new"]
    if "error" in a or "error" in b:
        return out
    pa = {round(p["value"], 9): p for p in a["points"]}
    first = b["points"][:b["folds"][0]["after"]] if b.get("folds") else b["points"]
    common = [p for p in first if round(p["value"], 9) in pa]
    keys = ("d", "energy", "smallest_stretch", "face_stretch")
    out["common_values"] = [p["value"] for p in common]
    out["largest_change"] = {k: max(abs(p[k] - pa[round(p["value"], 9)][k]) for p in common)
                             for k in keys}
    out["inertia_equal"] = all(p["n_negative"] == pa[round(p["value"], 9)]["n_negative"]
                               for p in common)
    out["onset"] = {"old": a["onset"] and a["onset"]["value"], "new": b["onset"] and b["onset"]["value"]}
    out["crease"] = {"old": a["crease"] and a["crease"]["value"],
                     "new": b["crease"] and b["crease"]["value"]}
    out["stopped"] = {"old": a["stopped"], "new": b["stopped"]}
    out["new_folds"] = [f["value"] for f in b.get("folds", [])]
    out["seconds"] = {"old": a["seconds"], "new": b["seconds"]}
    return out


def study(mesh, widths=((0.7, 2.0, 7.0), (0.9, 2.0, 7.0)), step=0.5) -> list:
    ns, nz = mesh
    rows = []
    for w, k0, k1 in widths:
        per = {}
        for m in ((ns, nz), (ns // 2, nz), (ns, nz // 2)):
            r = run(ROOT, {"w": w, "k0": k0, "k1": k1, "step": step, "ns": m[0], "nz": m[1],
                           "max_folds": 1})
            per[f"{m[0]}x{m[1]}"] = {k: r.get(k) for k in ("stopped", "folds", "onset", "crease",
                                                          "seconds", "error")}
            per[f"{m[0]}x{m[1]}"]["last_path"] = (r.get("path") or [])[-14:]
            per[f"{m[0]}x{m[1]}"]["last_points"] = (r.get("points") or [])[-3:]
            print(f"w = {w}, {m[0]} x {m[1]}: {r.get('stopped', r.get('error'))}; folds "
                  + ", ".join(f"{f['value']:.5f}" for f in r.get("folds") or []), flush=True)
        fine = per[f"{ns}x{nz}"].get("folds") or []
        bars = []
        for i, f in enumerate(fine):
            others = [per[k]["folds"][i]["value"] for k in list(per)[1:]
                      if per[k].get("folds") and len(per[k]["folds"]) > i]
            bars.append({"value": f["value"], "d": f["d"],
                         "error": sum(abs(f["value"] - o) for o in others) if others else None})
        rows.append({"w": w, "k0": k0, "k1": k1, "meshes": per, "folds_with_error": bars})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--old", default="/work/main")
    ap.add_argument("--mesh", type=int, nargs=2, default=(256, 8))
    ap.add_argument("--compare-mesh", type=int, nargs=2, default=(128, 4))
    ap.add_argument("--parts", nargs="+", default=("compare", "study"),
                    help="compare, study; summarise: redo the comparison from the saved traces")
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker))))
        return 0
    out = {}
    path = RESULTS / "solid3d_trace.json"
    if path.exists():
        out = json.loads(path.read_text())
    if "compare" in args.parts:
        ns, nz = args.compare_mesh
        out["compare"] = [compare(Path(args.old), {"w": w, "k0": k0, "k1": k1, "step": 0.25,
                                                    "ns": ns, "nz": nz, "tol": 1e-2})
                          for w, k0, k1 in ((0.5, 3.0, 5.0), (0.7, 2.0, 4.5))]
    if "summarise" in args.parts:
        out["compare"] = [summarise(c) for c in out.get("compare", [])]
    if "compare" in args.parts or "summarise" in args.parts:
        for c in out.get("compare", []):
            print(f"compare {c['spec']}: values {c.get('common_values')}, largest change "
                  f"{c.get('largest_change')}, inertia equal {c.get('inertia_equal')}, onset "
                  f"{c.get('onset')}, crease {c.get('crease')}, new folds {c.get('new_folds')}, "
                  f"stopped {c.get('stopped')}, seconds {c.get('seconds')}", flush=True)
    if "study" in args.parts:
        out["study"] = study(tuple(args.mesh))
        out["study_mesh"] = list(args.mesh)
    RESULTS.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
