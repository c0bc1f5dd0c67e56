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

__all__ = ["compiled", "jit_available"]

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
