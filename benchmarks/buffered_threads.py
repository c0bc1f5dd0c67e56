"""Cost of BufferedFunction's per-thread buffers: the call of a mapped kernel through
the previous single buffer (kernels.py at commit 0ba40c5) against the per-thread one, interleaved
in one process, on the KKT cell kernel mapped over n = 200 and a small map.  Prints the
medians and saves benchmarks/results/buffered_threads.json."""
import json
import subprocess
import time
from pathlib import Path

import casadi as ca
import numpy as np

from casshell.kernels import BufferedFunction

ROOT = Path(__file__).resolve().parents[1]
old_source = subprocess.run(["git", "show", "0ba40c5:casshell/kernels.py"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout
old_ns: dict = {"__name__": "old_kernels"}
exec(compile(old_source.replace("from .jit import", "from casshell.jit import"),
             "old_kernels", "exec"), old_ns)
Old = old_ns["BufferedFunction"]


def cases():
    x = ca.SX.sym("x", 9)
    p = ca.SX.sym("p", 3)
    e = ca.sumsqr(ca.sin(x) * p[0]) + ca.dot(x, x) * p[1]
    g = ca.gradient(e, x)
    small = ca.Function("bench_small", [x, p], [e, g]).map(20)
    big = ca.Function("bench_big", [x, p], [e, g, ca.densify(ca.hessian(e, x)[0])]).map(200)
    return {"map20_e_g": small, "map200_e_g_H": big}


def main(repeats=2000, rounds=7):
    out = {}
    rng = np.random.default_rng(0)
    for name, f in cases().items():
        args = [rng.standard_normal((f.size1_in(i), f.size2_in(i))) for i in range(f.n_in())]
        a, b = Old(f), BufferedFunction(f)
        assert all(np.array_equal(u, v) for u, v in zip(a(*args), b(*args)))
        t_old, t_new = [], []
        for _ in range(rounds):  # interleaved
            for fun, acc in ((a, t_old), (b, t_new)):
                t0 = time.perf_counter()
                for _ in range(repeats):
                    fun(*args)
                acc.append((time.perf_counter() - t0) / repeats * 1e6)
        mo, mn = float(np.median(t_old)), float(np.median(t_new))
        out[name] = {"old_us": mo, "new_us": mn, "ratio_new_over_old": mn / mo}
        print(f"{name}: old {mo:.2f} us, new {mn:.2f} us per call, new/old {mn / mo:.3f}")
    path = ROOT / "benchmarks" / "results" / "buffered_threads.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
