"""Faults of the environment of casshell's compiled-kernel cache (casshell.jit), made on
purpose: damaged libraries, a compiler that writes nothing, a read-only or full file
system.  Shared by tests/test_cache.py and the fuzz campaign's environment cases
(benchmarks/fuzz_campaign.py --environment).
"""
from __future__ import annotations

import hashlib
import inspect
import os
from pathlib import Path

__all__ = ["DAMAGE", "STUB", "EMPTY_COMPILER", "install_compiler", "libraries", "verified",
           "simulate", "simulation_prelude"]

def libraries(root) -> list[Path]:
    return sorted(Path(root).glob("*/*.so"))


def verified(lib: Path) -> bool:
    """A complete library whose recorded checksum matches."""
    data = lib.read_bytes()
    sums = lib.with_name(lib.name + ".sha256")
    return (data[:4] == b"\x7fELF" and sums.exists()
            and sums.read_text().split()[:1] == [hashlib.sha256(data).hexdigest()])


DAMAGE = {
    "truncated": lambda lib, data: lib.write_bytes(data[:64]),  # "file too short"
    "half": lambda lib, data: lib.write_bytes(data[: len(data) // 2]),  # SIGBUS if loaded
    "garbage": lambda lib, data: lib.write_bytes(os.urandom(len(data))),  # invalid ELF
    "empty": lambda lib, data: lib.write_bytes(b""),
    # garbage with a matching checksum: caught only when it fails to load
    "garbage, checksum to match": lambda lib, data: (
        lib.write_bytes(g := os.urandom(len(data))),
        lib.with_name(lib.name + ".sha256").write_text(hashlib.sha256(g).hexdigest() + "\n")),
}


STUB = """#!/bin/sh
if [ "$1" = "--version" ]; then echo "gcc (casshell test) 1.0"; exit 0; fi
"""


def simulate(root, kind):
    """Make changes below ``root`` fail as on a read-only file system ("read-only":
    EROFS for every write, creation, removal, rename or time stamp) or a full one
    ("full": files and directories can be made, but writing data gives ENOSPC).  Python-
    level only (the compiler and CasADi's own file writes are not affected).  Returns the
    function that undoes it.  Self-contained: subprocesses run its source."""
    import builtins
    import errno
    import io
    import os

    root = os.path.abspath(os.fspath(root))
    code = errno.EROFS if kind == "read-only" else errno.ENOSPC
    saved = {}

    def inside(path):
        if isinstance(path, int):
            try:
                path = os.readlink(f"/proc/self/fd/{path}")
            except OSError:
                return False
        try:
            p = os.path.abspath(os.fsdecode(path))
        except TypeError:
            return False
        return p == root or p.startswith(root + os.sep)

    def error(path=None):
        return OSError(code, os.strerror(code), *([os.fsdecode(path)] if path else []))

    def patch(module, name, new):
        saved[(module, name)] = getattr(module, name)
        setattr(module, name, new)

    class FullFile:
        def __init__(self, fh):
            self._fh = fh

        def write(self, data):
            if len(data):
                raise error()
            return 0

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._fh.close()

        def __getattr__(self, name):
            return getattr(self._fh, name)

    real_open = io.open

    def fake_open(file, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+") and inside(file):
            if kind == "read-only":
                raise error(file if not isinstance(file, int) else None)
            return FullFile(real_open(file, mode, *args, **kwargs))
        return real_open(file, mode, *args, **kwargs)

    patch(io, "open", fake_open)
    patch(builtins, "open", fake_open)
    if kind == "read-only":
        real_os_open = os.open
        writing = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND

        def fake_os_open(path, flags, mode=0o777, *, dir_fd=None):
            if flags & writing and inside(path):
                raise error(path)
            return real_os_open(path, flags, mode, dir_fd=dir_fd)

        patch(os, "open", fake_os_open)
        for name in ("mkdir", "rmdir", "unlink", "remove", "utime", "chmod"):
            def one(path, *a, _real=getattr(os, name), **k):
                if inside(path):
                    raise error(path)
                return _real(path, *a, **k)
            patch(os, name, one)
        for name in ("replace", "rename"):
            def two(src, dst, *a, _real=getattr(os, name), **k):
                if inside(src) or inside(dst):
                    raise error(dst)
                return _real(src, dst, *a, **k)
            patch(os, name, two)

    def undo():
        for (module, name), value in saved.items():
            setattr(module, name, value)

    return undo


def simulation_prelude(root, kind):
    return inspect.getsource(simulate) + f"simulate({str(root)!r}, {kind!r})\n"


#: the body of a compiler stub that exits 0 and writes an empty output file
EMPTY_COMPILER = ('out=""\n'
                  'while [ $# -gt 0 ]; do if [ "$1" = "-o" ]; then out="$2"; shift; fi; shift; done\n'
                  ': > "$out"\nexit 0\n')


def install_compiler(bindir: Path, body: str) -> str:
    """``gcc`` and ``cc`` in ``bindir`` running ``body`` (after :data:`STUB`); returns a
    PATH that finds them first."""
    bindir.mkdir(parents=True, exist_ok=True)
    for name in ("gcc", "cc"):
        (bindir / name).write_text(STUB + body)
        (bindir / name).chmod(0o755)
    return f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"
