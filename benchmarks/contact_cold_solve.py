"""The cold solve with contact at fine meshes: ``casshell solve volvox --model classical
--set k=12 --set w=0.6 --n N --contact --json`` as a process, for N = 400, 800, 1600
(each with its n/2 mesh for the error bar): wall time, d with its error bar, and what
the message says of other equilibria.

Saves benchmarks/results/contact_cold_solve.json.  Run from the repository root:

    python benchmarks/contact_cold_solve.py [--ns 400,800,1600]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ns", default="400,800,1600")
    args = ap.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(HERE.parent))
    rows = []
    for n in (int(x) for x in args.ns.split(",")):
        t = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "casshell", "solve", "volvox", "--model",
                            "classical", "--set", "k=12", "--set", "w=0.6", "--n", str(n),
                            "--contact", "--json"], capture_output=True, text=True, env=env,
                           cwd="/")
        sec = time.perf_counter() - t
        out = json.loads(r.stdout) if r.returncode == 0 else {}
        rows.append({"n": n, "seconds": sec, "returncode": r.returncode, "d": out.get("d"),
                     "error_d": (out.get("error") or {}).get("d"),
                     "message": out.get("message", r.stderr[-400:])})
        print(f"n = {n}: {sec:.1f} s, d = {out.get('d')} +- "
              f"{(out.get('error') or {}).get('d')}", flush=True)
    res = {"benchmark": "contact_cold_solve", "rows": rows,
           "machine": {"cpus": os.cpu_count(), "loadavg": os.getloadavg()}}
    path = HERE / "results" / "contact_cold_solve.json"
    path.write_text(json.dumps(res, indent=1))
    print("wrote", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
