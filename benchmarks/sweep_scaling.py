"""A sweep's wall time on this machine: w = 0.2 ... 0.9 step 0.025, both models (58
traces, k = 0..12, n = 400, three nested meshes, equilibria every 0.25 in k), on a local
Dask cluster of 1 and of 2 workers, and against a separately started ``dask scheduler``
and ``dask worker`` (2 processes) on the loopback, the same code given its address.

Every run starts from an empty checkpoint store (nothing resumed); whole processes
(``python -m casshell sweep ...``), so the times include the cluster's start.  The runs'
Datasets are compared: the same values whichever cluster ran them.

Run:  python benchmarks/sweep_scaling.py [--quick] [--out FILE]
Writes benchmarks/results/sweep_scaling.json.
"""
import argparse
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from accuracy import machine_info, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def _sweep(out: Path, over: str, extra: list[str]) -> tuple[float, str]:
    cmd = [sys.executable, "-m", "casshell", "sweep", "volvox", "--model", "both", "--over", over,
           "--trace", "k=0:12:0.25", "--n", "400", "--out", str(out), *extra]
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    sec = time.perf_counter() - t
    if r.returncode not in (0, 1):
        raise RuntimeError(r.stderr)
    return sec, r.stdout.strip().splitlines()[0]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _external(out: Path, over: str) -> tuple[float, str]:
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    work = subprocess.Popen(["dask", "worker", addr, "--nworkers", "2", "--nthreads", "1",
                             "--host", "127.0.0.1", "--no-dashboard"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        from distributed import Client

        with Client(addr, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
        return _sweep(out, over, ["--scheduler", addr])
    finally:
        for p in (work, sched):
            p.terminate()
        for p in (work, sched):
            p.wait(timeout=60)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="w = 0.2 ... 0.9 step 0.1 only")
    ap.add_argument("--out", default=str(RESULTS / "sweep_scaling.json"))
    args = ap.parse_args(argv)
    import xarray as xr

    over = "w=0.2:0.9:0.1" if args.quick else "w=0.2:0.9:0.025"
    t0 = time.perf_counter()
    res = {"machine": machine_info(), "quick": args.quick, "over": over, "runs": {}}
    files = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in (("local_1_worker", ["--workers", "1"]),
                            ("local_2_workers", ["--workers", "2"]),
                            ("external_scheduler_2_workers", None)):
            out = Path(tmp) / f"{name}.nc"
            sec, line = _external(out, over) if extra is None else _sweep(out, over, extra)
            files[name] = out
            res["runs"][name] = {"seconds": sec, "summary": line}
            print(f"{name:<30} {sec:7.1f} s   {line}")
        ref = xr.open_dataset(files["local_1_worker"])
        same = {}
        for name, path in files.items():
            ds = xr.open_dataset(path)
            same[name] = all(
                np.array_equal(ds[v].values, ref[v].values, equal_nan=ds[v].dtype.kind == "f")
                for v in ds.data_vars if v != "seconds")
        res["same_values_as_1_worker"] = same
        res["tasks"] = int(ref.sizes["model"] * ref.sizes["w"])
        res["failed"] = int((ref["status"] != "done").sum())
    r = res["runs"]
    res["speedup_2_workers"] = r["local_1_worker"]["seconds"] / r["local_2_workers"]["seconds"]
    res["speedup_external"] = (r["local_1_worker"]["seconds"]
                               / r["external_scheduler_2_workers"]["seconds"])
    print(f"speed-up with 2 workers: {res['speedup_2_workers']:.2f}x (external scheduler: "
          f"{res['speedup_external']:.2f}x); same values: {same}")
    path = write_results(res, args.out, t0)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
