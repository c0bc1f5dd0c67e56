"""Compilation of the small per-interval CasADi functions, cached on disk.

The solvers evaluate a few small SX functions (one interval's KKT terms, one interval's
geometry and moduli, the scene's intrinsic geometry) mapped over the mesh, many times
per solve and hundreds of times per trace; CasADi's SX virtual machine spends most of
that time interpreting.  Compiled to C with the system compiler they run several times
faster.  Each function is compiled once per machine, not once per process: the shared
libraries are kept in a disk cache.  Without a C compiler, or with ``CASSHELL_JIT=0``,
the functions run interpreted (the banded solver uses LAPACK, the gap matrix numpy):
same results, slower.

The cache
---------
``$CASSHELL_CACHE`` (default ``$XDG_CACHE_HOME/casshell``, or ``~/.cache/casshell``) holds
one directory per CasADi version, platform and CPU architecture,
``casadi-<version>-<sys.platform>-<platform.machine()>``, so that a home directory shared
by x86 and ARM nodes keeps their libraries apart.  A library is ``<function>-<key>.so``,
the key a hash of its C source, the compiler flags (:func:`kernel_flags` for the CasADi
kernels), the platform, the architecture and
the compiler's identity (its path and the first line of ``<compiler> --version``, asked
once per process when the first library is needed); beside it
``<function>-<key>.so.sha256`` holds its SHA-256 (``sha256sum -c`` format).

* A library is compiled in a private temporary directory, loaded there once as a test,
  and only then copied into the cache: first the library, then its checksum, each
  written under a temporary name and renamed with ``os.replace``.  Concurrent processes
  may compile the same function at once; each ends up with a complete library, and a
  partly written file never has a library's name.
* A cached library is used only if its checksum matches.  A damaged or empty one, or
  one that does not load, is removed and rebuilt once; one without a checksum (an
  older cache, or a copy still being written) is rebuilt and replaced.
* If a library cannot be built or loaded, the caller falls back as without a compiler
  (interpreted CasADi, LAPACK, numpy: same results), and one :class:`CompilationWarning`
  (one line, ``warnings`` module) is issued per process; later problems of the same
  process are not reported.
* A cache directory that cannot be written (read-only, full disk, a file in its place)
  is still read; what has to be compiled is kept in a private temporary directory for
  the run (removed at exit), again with one warning.
* Size bound: after a library is written, the least recently used entries (by access
  or modification time, whichever is later; each use sets the access time) are deleted
  while the directory holds more than ``$CASSHELL_CACHE_MAX_MB`` MiB (default 500;
  0 or less: no bound).

:func:`cache_info` describes the cache and :func:`cache_clear` empties it (both in
:mod:`casshell.jitcache`, with the cache's files and size bound; re-exported here).
"""
from __future__ import annotations

import atexit
import functools
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from .jitcache import (_apply_size_bound, _checksum_file, _configured_directory,
                       _discard, _status, _touch, _write_atomic, cache_clear, cache_info)

__all__ = ["compiled", "shared_library", "c_library", "jit_available", "cache_directory",
           "cache_info", "cache_clear", "CompilationWarning"]

FLAGS = ("-O2", "-fPIC", "-shared")

# per-process state
_DIR: Path | None = None  # where this process writes libraries (cache_directory())
_DIR_PROBLEM: str | None = None  # why that is not the configured directory
_STORE_PROBLEM: str | None = None  # why writing to the cache failed (then not tried again)
_PRIVATE: Path | None = None  # this process's temporary directory
_WARNED = False  # one CompilationWarning per process

_LOAD_ERRORS = (OSError, RuntimeError, AttributeError, ValueError)


class CompilationWarning(RuntimeWarning):
    """A function could not be compiled or cached; it runs interpreted (same results,
    slower), or its library is kept in a temporary directory for the run."""


class _BuildError(Exception):
    pass


def _compiler() -> str | None:
    return shutil.which("gcc") or shutil.which("cc")


def jit_available() -> bool:
    """Whether functions are compiled (a C compiler exists and CASSHELL_JIT != 0)."""
    if os.environ.get("CASSHELL_JIT", "1") == "0":
        return False
    return _compiler() is not None


@functools.lru_cache(maxsize=None)
def _compiler_identity(compiler: str) -> str:
    """The compiler's path and the first line of its ``--version`` (asked once)."""
    try:
        out = subprocess.run([compiler, "--version"], capture_output=True, text=True,
                             errors="replace", timeout=60)
        lines = (out.stdout.strip() or out.stderr.strip()).splitlines()
    except (OSError, subprocess.SubprocessError):
        lines = []
    return f"{compiler} {lines[0].strip() if lines else ''}"


@functools.lru_cache(maxsize=1)
def kernel_flags() -> tuple:
    """Compiler flags of the CasADi kernels: FLAGS, and ``-mfma`` on an x86-64 CPU that
    has fused multiply-add (its ``/proc/cpuinfo`` flags; Linux).  The kernels' series
    and long products are chains of dependent multiply-adds, which FMA shortens: the
    large-bending geometry kernel runs in 0.6 of the time.  The flags are part of a
    library's key, so a CPU without FMA never loads a library built with it."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return FLAGS
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("flags"):
                    return FLAGS + ("-mfma",) if "fma" in line.split() else FLAGS
    except OSError:
        pass
    return FLAGS


def _key(code: str, flags: tuple, compiler: str) -> str:
    parts = (code, " ".join(flags), sys.platform, platform.machine(),
             _compiler_identity(compiler))
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:24]


def _one_line(text) -> str:
    return " ".join(str(text).split())[:300]


def _reason(exc: BaseException) -> str:
    return _one_line(exc.strerror if isinstance(exc, OSError) and exc.strerror else exc)


def _warn(message: str) -> None:
    global _WARNED
    if _WARNED:
        return
    _WARNED = True
    warnings.warn_explicit(" ".join(message.split()) + " (further problems are not reported)",
                           CompilationWarning, "casshell.jit", 0, module="casshell.jit")


# -- directories --------------------------------------------------------------------

def _private_directory() -> Path:
    """This process's temporary directory (removed at exit); raises OSError."""
    global _PRIVATE
    if _PRIVATE is None or not _PRIVATE.is_dir():
        _PRIVATE = Path(tempfile.mkdtemp(prefix="casshell-jit-"))
        atexit.register(shutil.rmtree, _PRIVATE, True)
    return _PRIVATE


def cache_directory() -> Path:
    """Where this process writes compiled functions: the cache directory (created on
    first use), or a private temporary directory if that cannot be written."""
    global _DIR, _DIR_PROBLEM
    if _DIR is None:
        path = _configured_directory()
        try:
            path.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-", suffix=".tmp"):
                pass
        except OSError as exc:
            _DIR_PROBLEM = f"cannot write to the cache directory {path} ({_reason(exc)})"
            try:
                path = _private_directory()
            except OSError:
                pass  # nowhere to write: every write fails later, and is handled there
        _DIR = path
    return _DIR


def _directories() -> list[Path]:
    """Where libraries are looked up: the configured directory (even if read-only),
    then this process's own if different."""
    own = cache_directory()
    configured = _configured_directory()
    return [configured, own] if own != configured and configured.is_dir() else [own]


def _cached(fname: str) -> Path | None:
    """A verified library ``fname`` from the cache; damaged ones are removed (those
    without a checksum are left to be replaced: never loaded either way)."""
    for directory in _directories():
        lib = directory / fname
        status = _status(lib)
        if status == "ok":
            _touch(lib)
            return lib
        if status == "damaged":
            _discard(lib)
    return None


def _build(fname: str, code: str, flags: tuple, compiler: str) -> Path:
    """Compile ``code`` in a new private temporary directory and test-load it; the
    library's path.  Raises _BuildError."""
    import ctypes

    try:
        work = Path(tempfile.mkdtemp(prefix="build-", dir=_private_directory()))
        (work / "f.c").write_text(code)
    except OSError as exc:
        raise _BuildError(f"cannot write a temporary file ({_reason(exc)})") from None
    so = work / fname
    name = Path(compiler).name
    try:  # relative names in the build directory: the same library in every build
        subprocess.run([compiler, *flags, "f.c", "-o", fname, "-lm"], cwd=work,
                       check=True, capture_output=True, timeout=600)
    except subprocess.CalledProcessError as exc:
        err = exc.stderr.decode(errors="replace").strip().splitlines()
        raise _BuildError(f"{name} failed with status {exc.returncode}"
                          + (f": {err[0]}" if err else "")) from None
    except (OSError, subprocess.SubprocessError) as exc:
        raise _BuildError(f"{name} could not run ({_reason(exc)})") from None
    finally:
        try:
            (work / "f.c").unlink()
        except OSError:
            pass
    try:
        if so.stat().st_size == 0:
            raise _BuildError(f"{name} wrote an empty library")
        probe = ctypes.CDLL(str(so))
    except OSError as exc:
        raise _BuildError(f"{name} wrote no loadable library ({_reason(exc)})") from None
    try:
        import _ctypes
        _ctypes.dlclose(probe._handle)  # the tested file is loaded again from the cache
    except (ImportError, AttributeError, OSError):
        pass
    return so


def _keep(built: Path, fname: str) -> Path:
    """Copy the tested library into the cache (with its checksum), then apply the size
    bound; the path to load it from (the built file if the cache cannot be written)."""
    global _STORE_PROBLEM
    directory = cache_directory()
    if _DIR_PROBLEM:
        _warn(f"{_DIR_PROBLEM}; compiled functions are kept in a temporary directory "
              "for this run")
    if _STORE_PROBLEM:
        return built
    lib = directory / fname
    try:
        data = built.read_bytes()
        _write_atomic(lib, data)
        _write_atomic(_checksum_file(lib),
                      f"{hashlib.sha256(data).hexdigest()}  {fname}\n".encode())
    except OSError as exc:
        _STORE_PROBLEM = f"cannot write to the cache directory {directory} ({_reason(exc)})"
        _warn(f"{_STORE_PROBLEM}; compiled functions are kept in a temporary directory "
              "for this run")
        return built
    _apply_size_bound(directory, keep=fname)
    return lib


def _obtain(name: str, code: str, flags: tuple, load):
    """``load(path)`` of the library compiled from ``code``: a verified one from the
    cache, else built now and cached.  None without a compiler or with CASSHELL_JIT=0,
    and, with one warning per process, if it can be neither built nor loaded."""
    compiler = _compiler()
    if compiler is None or os.environ.get("CASSHELL_JIT", "1") == "0":
        return None
    fname = f"{name}-{_key(code, flags, compiler)}.so"
    problem = None
    lib = _cached(fname)
    if lib is not None:
        try:
            return load(lib)
        except _LOAD_ERRORS as exc:  # verified, yet it does not load: rebuild it once
            problem = f"{fname} does not load: {_one_line(exc)}"
            _discard(lib)
    try:
        built = _build(fname, code, flags, compiler)
    except _BuildError as exc:
        problem = str(exc)
    else:
        stored = _keep(built, fname)
        # loaded from the cache, or from where it was built if this process failed to
        # load the cached file (it may still hold it under that name) or the cached copy
        # does not load (another process may have just found it damaged and removed it)
        for path in dict.fromkeys([built] if problem else [stored, built]):
            try:
                return load(path)
            except _LOAD_ERRORS as exc:
                problem = f"{fname} does not load: {_one_line(exc)}"
        _discard(stored)
    _warn(f"the compiled {name} is unavailable ({problem}); using the slower fallback "
          "(same results)")
    return None


# -- public compilation ---------------------------------------------------------------

def _probe(path: Path) -> Path:
    import ctypes

    ctypes.CDLL(str(path))
    return path


def shared_library(name: str, code: str, flags: tuple = FLAGS) -> Path | None:
    """A loadable shared library compiled from the C source ``code``: from the disk cache
    if its checksum matches, else compiled now (and cached).  None without a compiler
    (or with CASSHELL_JIT=0), or if it cannot be built (one CompilationWarning)."""
    return _obtain(name, code, flags, _probe)


def c_library(name: str, code: str, signatures: dict, flags: tuple = FLAGS):
    """The C source ``code`` compiled (cached, :func:`shared_library`) and loaded with
    ctypes, its functions typed by ``signatures`` {name: (argtypes, restype)}; None
    without a compiler, or if it cannot be built or loaded (one CompilationWarning).
    Arrays are passed by address (``a.ctypes.data``, c_void_p)."""
    import ctypes

    def load(path):
        lib = ctypes.CDLL(str(path))
        for fname, (argtypes, restype) in signatures.items():
            getattr(lib, fname).argtypes = argtypes
            getattr(lib, fname).restype = restype
        return lib

    return _obtain(name, code, flags, load)


def compiled(f: ca.Function, fma: bool = True, optimise: str = "-O2") -> ca.Function:
    """A compiled copy of the SX function ``f`` (or ``f`` itself without a compiler, or
    if it cannot be compiled: one CompilationWarning).  ``fma=False``: without
    :func:`kernel_flags`' fused multiply-add, so that the results are those of CasADi's
    own evaluation to the last bit (the numeric coefficients, which tests compare so).
    ``optimise``: GCC's level (``"-O1"`` for the megabyte-size straight-line kernels
    whose compile time at -O2 grows much faster than their source: the modes' jet
    Hessians, 39 s at -O2 and 6 s at -O1 for the large-bending one on the project's
    machine, its calls as fast, the results equal to rounding)."""
    if not jit_available():
        return f
    gen = ca.CodeGenerator(f.name(), {"with_header": False})
    gen.add(f)
    flags = tuple(optimise if flag == "-O2" else flag
                  for flag in (kernel_flags() if fma else FLAGS))
    ext = _obtain(f.name(), gen.dump(), flags, lambda path: ca.external(f.name(), str(path)))
    return f if ext is None else ext
