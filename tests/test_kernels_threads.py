"""A BufferedFunction shared by threads (the process-wide caches of mapped kernels, e.g.
the modes' node functions) gives every thread its own results and leaves the heap
intact.  CasADi evaluates a FunctionBuffer without the GIL, on its own work vectors and
memory object: two threads on one buffer exchanged inputs and results and corrupted
the heap, which aborted or crashed the process later, at exit.  Run in a subprocess
(a corrupted heap kills it) with a tiny thread switch interval (many switches inside
each call)."""
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

SCRIPT = r"""
import sys, threading
import casadi as ca
import numpy as np
from casshell.kernels import BufferedFunction, HotMap

x = ca.SX.sym("x", 2)
kernel = ca.Function("threads_kernel", [x], [ca.vertcat(x[0] * 3, x[1] + 1)])
shared = BufferedFunction(kernel.map(50))
hot = HotMap(kernel, 50, after=10 ** 9)  # (never compiled: the buffered map only)
sys.setswitchinterval(1e-6)
wrong = [0, 0, 0, 0]

def work(k):
    a = np.full((2, 50), float(k + 1))
    want = np.vstack([3 * a[0], a[1] + 1])
    for _ in range(3000):
        wrong[k] += not np.array_equal(shared(a), want)
        wrong[k + 2] += not np.array_equal(hot(a), want)

threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
for t in threads:
    t.start()
for t in threads:
    t.join()
print("wrong", sum(wrong), flush=True)
"""


def test_threads_sharing_a_buffered_function():
    env = {**os.environ, "PYTHONFAULTHANDLER": "1",
           "PYTHONPATH": os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, timeout=300)
    assert "wrong 0" in out.stdout, out.stdout + out.stderr[-3000:]
    assert out.returncode == 0, f"exit status {out.returncode}:\n{out.stderr[-3000:]}"
