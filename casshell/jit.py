"""Just-in-time compilation of the small per-interval CasADi functions.

The continuation machinery evaluates a few small SX functions (one interval's KKT
terms, one interval's geometry and moduli) mapped over the mesh, hundreds of times per
trace; CasADi's SX virtual machine spends most of that time interpreting.  Compiling
them to C with the system compiler (about a second per function, once per process)
makes them several times faster.  Without a C compiler, or with ``CASSHELL_JIT=0`` in
the environment, the functions run interpreted: same results, slower.
"""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import casadi as ca
import numpy as np

__all__ = ["compiled", "jit_available", "BufferedFunction"]

_DIR: str | None = None


def jit_available() -> bool:
    """Whether functions are compiled (a C compiler exists and CASSHELL_JIT != 0)."""
    if os.environ.get("CASSHELL_JIT", "1") == "0":
        return False
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


def _directory() -> str:
    global _DIR
    if _DIR is None:
        _DIR = tempfile.mkdtemp(prefix="casshell-jit-")
        atexit.register(shutil.rmtree, _DIR, True)
    return _DIR


def compiled(f: ca.Function) -> ca.Function:
    """A compiled copy of the SX function ``f`` (or ``f`` itself without a compiler)."""
    if not jit_available():
        return f
    compiler = "gcc" if shutil.which("gcc") else "cc"
    args = f.sx_in()
    opts = {"jit": True, "compiler": "shell", "jit_cleanup": False,  # removed with _DIR
            "jit_options": {"flags": ["-O2"], "verbose": False, "cleanup": False,
                            "directory": _directory(),
                            "compiler": compiler}}
    try:
        return ca.Function(f.name(), args, f.call(args), f.name_in(), f.name_out(), opts)
    except RuntimeError:  # the compiler failed: keep the interpreted function
        return f


class BufferedFunction:
    """Call a CasADi function on numpy arrays through preallocated buffers.

    Converting numpy arrays to CasADi matrices and back costs about 100 ns per number,
    which dominates the evaluation of the small mapped functions of continuation.  The
    buffer interface reads and writes the arrays in place (CasADi stores matrices column
    by column, i.e. as the C-ordered transpose).  Outputs are returned as fresh arrays.
    """

    def __init__(self, f: ca.Function):
        for i in range(f.n_out()):  # the buffer holds nonzeros only: outputs must be dense
            if not f.sparsity_out(i).is_dense():
                raise ValueError(f"output {i} of {f.name()} is sparse; densify it")
        self.f = f
        self._buf, self._eval = f.buffer()
        self._ins = [np.zeros((f.size2_in(i), f.size1_in(i))) for i in range(f.n_in())]
        self._outs = [np.zeros((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
        for i, a in enumerate(self._ins):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self._outs):
            self._buf.set_res(i, memoryview(a))

    def __call__(self, *args):
        for dst, src in zip(self._ins, args):
            cols, rows = dst.shape
            a = np.asarray(src, dtype=float).reshape(rows, -1)  # a column broadcasts
            dst[...] = np.broadcast_to(a, (rows, cols)).T
        self._eval()
        out = [a.T.copy() for a in self._outs]
        return out[0] if len(out) == 1 else out
