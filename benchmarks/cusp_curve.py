"""The cusp curve in t: this code against another tree, and against the cusp located
afresh at each t.

Volvox, both models, t = 0.05 .. 0.25 (reproduce's values), n = 400, three levels: the
cusp curve of this code and of ``--old`` (a source tree of casshell), each in its own
process, alternately over ``--repeat`` rounds (wall times: median per code); then at
each t the cusp of a fold curve located afresh there (``fold_curve(params={"t": t})``,
this code), against which both are compared, each difference relative to the cusp's
error bar.  Saves benchmarks/results/cusp_curve.json.

Run from the repository root:  python benchmarks/cusp_curve.py [--old PATH] [--repeat 1]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
VALUES = (0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25)
MODELS = ("classical", "large-bending")


def _cusp(c):
    return None if c is None else {"d": c.d, "k": c.value, "w": c.value2, "energy": c.energy,
                                   "error_d": c.error.d, "error_k": c.error.value,
                                   "error_w": c.error.value2}


def worker(kind: str, model: str, n: int) -> dict:
    import time

    import casshell
    t0 = time.perf_counter()
    if kind == "curve":
        cc = casshell.cusp_curve("volvox", model, values=VALUES, n=n, levels=3)
        return {"seconds": time.perf_counter() - t0, "casshell": casshell.__file__,
                "ends": cc.ends, "values": cc.values, "cusps": [_cusp(c) for c in cc.cusps]}
    out = {}
    for t in VALUES:
        try:
            fc = casshell.fold_curve("volvox", model, n=n, levels=3, hi=0.8, params={"t": t},
                                     others=False)
            out[str(t)] = _cusp(fc.cusp)
        except Exception as e:  # (past the large-bending constriction limit)
            out[str(t)] = {"failed": f"{type(e).__name__}: {e}"}
    return {"seconds": time.perf_counter() - t0, "fresh": out}


def run(tree: Path, kind: str, model: str, n: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", kind,
                          model, str(n)], env=env, cwd="/", capture_output=True, text=True,
                         check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def compare(a: dict, ref: dict) -> dict:
    out = {}
    for t, c in zip(a["values"], a["cusps"]):
        r = ref.get(str(t))
        if c is None or r is None or "failed" in r:
            out[str(t)] = None
            continue
        out[str(t)] = {q: {"diff": abs(c[q] - r[q]),
                           "per_bar": abs(c[q] - r[q]) / max(r["error_" + q], 1e-300)}
                       for q in ("d", "k", "w")}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", nargs=3)
    ap.add_argument("--old", default=None)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--n", type=int, default=400)
    args = ap.parse_args(argv)
    if args.worker:
        kind, model, n = args.worker
        print(json.dumps(worker(kind, model, int(n))))
        return 0
    results = {"benchmark": "cusp_curve", "n": args.n, "values": VALUES, "models": {}}
    for model in MODELS:
        new, old = [], []
        for _ in range(args.repeat):
            new.append(run(ROOT, "curve", model, args.n))
            if args.old:
                old.append(run(Path(args.old), "curve", model, args.n))
        fresh = run(ROOT, "fresh", model, args.n)
        m = {"seconds_new": statistics.median(r["seconds"] for r in new),
             "new": new[-1], "fresh": fresh, "new_vs_fresh": compare(new[-1], fresh["fresh"])}
        if old:
            m["seconds_old"] = statistics.median(r["seconds"] for r in old)
            m["old"] = old[-1]
            m["old_vs_fresh"] = compare(old[-1], fresh["fresh"])
        results["models"][model] = m
        for key in ("new_vs_fresh", "old_vs_fresh"):
            if key in m:
                worst = max(((t, q, v["per_bar"]) for t, e in m[key].items() if e
                             for q, v in e.items()), key=lambda x: x[2])
                print(f"{model}: {key}: largest difference {worst[2]:.2f} error bars "
                      f"({worst[1]} at t = {worst[0]})")
        print(f"{model}: cusp curve {m['seconds_new']:.2f} s" + (
            f", old {m['seconds_old']:.2f} s" if old else ""))
    (HERE / "results").mkdir(exist_ok=True)
    path = HERE / "results" / "cusp_curve.json"
    path.write_text(json.dumps(results, indent=1))
    print("wrote", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
