"""Start-up of the command line: ``casshell solve volvox --json`` against ``import numpy, casadi``.

Each repetition runs, one after the other (interleaved, so that the machine's load
falls on all of them alike), the processes

* ``python -c "import numpy, casadi"`` (the floor: what any casshell command pays),
* ``python -m casshell solve volvox --json`` with this checkout's casshell (``new``),
* the same with another checkout (``--old PATH``, e.g. the main branch's; optional),

and records their wall times; the figures are the medians and the ratios of the medians
to the floor's.  Two byte-code conditions: ``cached`` (the usual case of an installed
package: compiled ``.pyc`` files exist; they are written into a private
``PYTHONPYCACHEPREFIX`` by a warm-up run, so no source tree is touched) and ``source``
(``PYTHONDONTWRITEBYTECODE`` set, the libraries' own ``__pycache__`` used: every casshell
module of a checkout without ``__pycache__`` is compiled at each start).
The compiled kernels come from the disk cache in both (``casshell cache info``).
The old and new outputs are compared as parsed JSON without the timing fields.

Run:  python benchmarks/startup.py [--repeats 10] [--old /path/to/other/checkout]
Writes benchmarks/results/startup.json (--out to change).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
COMMAND = ["-m", "casshell", "solve", "volvox", "--json"]
FLOOR = ["-c", "import numpy, casadi"]
TIMING = ("seconds",)  # fields of the JSON that differ from run to run


def _env(checkout: Path | None, mode: str, prefix: str) -> dict:
    env = dict(os.environ)
    if checkout is not None:
        env["PYTHONPATH"] = str(checkout)
    if mode == "cached":
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = prefix
    else:  # the libraries' own __pycache__ folders; none written for casshell
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        env.pop("PYTHONPYCACHEPREFIX", None)
    return env


def _run(args: list[str], env: dict, cwd: str) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, *args], env=env, cwd=cwd, capture_output=True,
                         text=True)
    wall = time.perf_counter() - t0
    if out.returncode not in (0,):
        raise SystemExit(f"{' '.join(args)} failed ({out.returncode}): {out.stderr[-2000:]}")
    return wall, out.stdout


def _strip(text: str) -> dict:
    data = json.loads(text)
    for key in TIMING:
        data.pop(key, None)
    return data


def measure(repeats: int, old: Path | None, modes: tuple[str, ...]) -> dict:
    out: dict = {"command": "python " + " ".join(COMMAND), "floor": "python " + " ".join(FLOOR),
                 "repeats": repeats, "modes": {}}
    with tempfile.TemporaryDirectory() as tmp:
        cwd = tmp  # neither checkout on the path through the working folder
        prefix = str(Path(tmp) / "pyc")
        subjects = {"new": ROOT} | ({"old": old} if old is not None else {})
        outputs = {}
        for mode in modes:
            envs = {name: _env(path, mode, prefix) for name, path in subjects.items()}
            floor_env = _env(None, mode, prefix)
            floor_env.pop("PYTHONPATH", None)
            for name in subjects:  # warm-up: byte code (cached mode), kernels, disk cache
                _, text = _run(COMMAND, envs[name], cwd)
                outputs[name] = _strip(text)
            _run(FLOOR, floor_env, cwd)
            times: dict[str, list[float]] = {"floor": [], **{name: [] for name in subjects}}
            for _ in range(repeats):
                times["floor"].append(_run(FLOOR, floor_env, cwd)[0])
                for name in subjects:
                    times[name].append(_run(COMMAND, envs[name], cwd)[0])
            med = {k: statistics.median(v) for k, v in times.items()}
            out["modes"][mode] = {
                "median_seconds": med, "times": times,
                "ratio_to_floor": {k: med[k] / med["floor"] for k in subjects},
            }
        if "old" in outputs:
            out["same_output"] = outputs["old"] == outputs["new"]
            if not out["same_output"]:
                out["output_differences"] = {
                    k: [outputs["old"].get(k), outputs["new"].get(k)]
                    for k in set(outputs["old"]) | set(outputs["new"])
                    if outputs["old"].get(k) != outputs["new"].get(k)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--old", type=Path, default=None,
                    help="another checkout to compare with (its folder holding casshell/)")
    ap.add_argument("--modes", default="cached,source",
                    help="byte-code conditions, comma separated (cached, source)")
    ap.add_argument("--out", type=Path, default=RESULTS / "startup.json")
    args = ap.parse_args()
    modes = tuple(m.strip() for m in args.modes.split(",") if m.strip())
    res = measure(args.repeats, args.old, modes)
    res["python"] = sys.version.split()[0]
    res["cpus"] = os.cpu_count()
    for mode, r in res["modes"].items():
        med = r["median_seconds"]
        print(f"{mode:>6}: floor {med['floor']:.3f} s; " + "; ".join(
            f"{k} {med[k]:.3f} s ({r['ratio_to_floor'][k]:.2f}x)" for k in r["ratio_to_floor"]))
    if "same_output" in res:
        print(f"old and new outputs identical (timing fields aside): {res['same_output']}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
