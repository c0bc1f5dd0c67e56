"""Compilation of the small per-interval CasADi functions, cached on disk.

The solvers evaluate a few small SX functions (one interval's KKT terms, one interval's
geometry and moduli, the scene's intrinsic geometry) mapped over the mesh, many times
per solve and hundreds of times per trace; CasADi's SX virtual machine spends most of
that time interpreting.  Compiled to C with the system compiler they run several times
faster.  A compiled function is stored under the hash of its generated C code in
``$CASSHELL_CACHE`` (default ``~/.cache/casshell``; a temporary directory if that is not
writable), so each function is compiled once per machine, not once per process.
Without a C compiler, or with ``CASSHELL_JIT=0``, the functions run interpreted: same
results, slower.
"""
from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["compiled", "shared_library", "c_library", "jit_available", "cache_directory",
           "BufferedFunction", "HotMap"]

_DIR: Path | None = None
FLAGS = ("-O2", "-fPIC", "-shared")


def _compiler() -> str | None:
    return shutil.which("gcc") or shutil.which("cc")


def jit_available() -> bool:
    """Whether functions are compiled (a C compiler exists and CASSHELL_JIT != 0)."""
    if os.environ.get("CASSHELL_JIT", "1") == "0":
        return False
    return _compiler() is not None


def cache_directory() -> Path:
    """Where compiled functions are kept (created on first use)."""
    global _DIR
    if _DIR is None:
        base = os.environ.get("CASSHELL_CACHE") or os.path.join(
            os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "casshell")
        path = Path(base) / f"casadi-{ca.__version__}"
        try:
            path.mkdir(parents=True, exist_ok=True)
            probe = tempfile.NamedTemporaryFile(dir=path, delete=True)
            probe.close()
        except OSError:
            path = Path(tempfile.mkdtemp(prefix="casshell-jit-"))
            atexit.register(shutil.rmtree, path, True)
        _DIR = path
    return _DIR


def shared_library(name: str, code: str, flags: tuple = FLAGS) -> Path | None:
    """The shared library compiled from the C source ``code``, from the disk cache or
    compiled now; None without a compiler (or with CASSHELL_JIT=0) or if it fails."""
    if not jit_available():
        return None
    key = hashlib.sha256((code + " ".join(flags)).encode()).hexdigest()[:24]
    lib = cache_directory() / f"{name}-{key}.so"
    if not lib.exists():
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            c_file, so = Path(tmp) / "f.c", Path(tmp) / "f.so"
            c_file.write_text(code)
            try:
                subprocess.run([_compiler(), *flags, str(c_file), "-o", str(so), "-lm"],
                               check=True, capture_output=True, timeout=600)
            except (OSError, subprocess.SubprocessError):
                return None
            os.replace(so, lib)  # atomic: concurrent processes may race, both correct
    return lib


def c_library(name: str, code: str, signatures: dict, flags: tuple = FLAGS):
    """The C source ``code`` compiled (cached, :func:`shared_library`) and loaded with
    ctypes, its functions typed by ``signatures`` {name: (argtypes, restype)}; None
    without a compiler.  Arrays are passed by address (``a.ctypes.data``, c_void_p)."""
    import ctypes

    path = shared_library(name, code, flags)
    if path is None:
        return None
    lib = ctypes.CDLL(str(path))
    for fname, (argtypes, restype) in signatures.items():
        getattr(lib, fname).argtypes = argtypes
        getattr(lib, fname).restype = restype
    return lib


def compiled(f: ca.Function) -> ca.Function:
    """A compiled copy of the SX function ``f`` (or ``f`` itself without a compiler)."""
    gen = ca.CodeGenerator(f.name(), {"with_header": False})
    gen.add(f)
    lib = shared_library(f.name(), gen.dump()) if jit_available() else None
    if lib is None:
        return f  # no compiler, or it failed: keep the interpreted function
    try:
        return ca.external(f.name(), str(lib))
    except RuntimeError:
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
            a = np.asarray(src, dtype=float)
            if a.shape == (rows, cols):
                dst[...] = a.T
            elif a.size == rows:  # one column for every column (or a scalar)
                dst[...] = a.reshape(1, rows)
            else:
                dst[...] = np.broadcast_to(a.reshape(rows, -1), (rows, cols)).T
        self._eval()
        out = [a.T.copy() for a in self._outs]
        return out[0] if len(out) == 1 else out


class HotMap:
    """``kernel`` (an SX function of one interval) mapped over ``n`` intervals and called
    through buffers, first as a map over ``scalar`` (the kernel compiled alone, or the
    kernel itself), and after ``after`` calls as one compiled C function of the whole
    map, the loop included: several times faster again, but compiled per ``n`` (once
    per machine, cached on disk), so only for sizes in repeated use."""

    AFTER = 8

    def __init__(self, kernel: ca.Function, n: int, scalar: ca.Function | None = None,
                 after: int | None = None):
        self.kernel, self.n = kernel, n
        self.after = self.AFTER if after is None else after
        self.calls = 0
        self._f = BufferedFunction((kernel if scalar is None else scalar).map(n))

    def __call__(self, *args):
        self.calls += 1
        if self.calls == self.after and jit_available():
            self._f = BufferedFunction(compiled(self.kernel.map(self.n)))
        return self._f(*args)
