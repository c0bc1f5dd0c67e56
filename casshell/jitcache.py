"""The files of the disk cache of compiled functions (:mod:`casshell.jit`, whose
docstring describes the cache): where it is (the configured directory of this CasADi
version, platform and architecture), a library's checksum and its status, atomic writes,
the record of a use, the size bound (least recently used entries deleted), and
:func:`cache_info` and :func:`cache_clear`.  No per-process state: that is kept by
:mod:`casshell.jit`."""
from __future__ import annotations

import hashlib
import math
import os
import platform
import re
import secrets
import sys
import time
from pathlib import Path

import casadi as ca

__all__ = ["cache_info", "cache_clear", "MAX_MB"]

MAX_MB = 500.0  # default of $CASSHELL_CACHE_MAX_MB

_ENTRY = re.compile(r"[A-Za-z0-9_.+-]+-[0-9a-f]{24}\.(so|casadi)")  # libraries, saved functions
_CHECKSUM = re.compile(r"[A-Za-z0-9_.+-]+-[0-9a-f]{24}\.so\.sha256")
_TEMPORARY = re.compile(r"\..+\.tmp|[A-Za-z0-9_.+-]+-[0-9a-f]{24}\.\d+\.tmp")


# -- directories -------------------------------------------------------------------

def _root() -> Path:
    return Path(os.environ.get("CASSHELL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "casshell"))


def _configured_directory() -> Path:
    tag = f"casadi-{ca.__version__}-{sys.platform}-{platform.machine() or 'unknown'}"
    return _root() / re.sub(r"[^A-Za-z0-9_.+-]", "_", tag)


# -- files ----------------------------------------------------------------------------

def _checksum_file(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def _status(lib: Path) -> str:
    """'ok' if the library is complete (its recorded checksum matches); 'missing';
    'unverified' if it has no checksum (perhaps being written: it is rebuilt, not
    removed); else 'damaged' (empty, unreadable, or the checksum does not match)."""
    try:
        data = lib.read_bytes()
    except FileNotFoundError:
        return "missing"
    except OSError:
        return "damaged"
    if not data:
        return "damaged"
    try:
        text = _checksum_file(lib).read_text()
    except FileNotFoundError:
        return "unverified"
    except (OSError, UnicodeDecodeError):
        return "damaged"
    return "ok" if text.split()[:1] == [hashlib.sha256(data).hexdigest()] else "damaged"


def _discard(lib: Path) -> None:
    for path in (lib, _checksum_file(lib)):
        try:
            path.unlink()
        except OSError:
            pass  # gone already, or a read-only cache: it is rebuilt elsewhere


def _touch(path: Path) -> None:
    """Record a use (the access time) for the size bound."""
    try:
        os.utime(path, ns=(time.time_ns(), path.stat().st_mtime_ns))
    except OSError:
        pass


def _write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path`` and rename it (raises OSError)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise


# -- size bound and management ------------------------------------------------------

def _max_bytes() -> int | None:
    raw = os.environ.get("CASSHELL_CACHE_MAX_MB", "").strip()
    try:
        mb = float(raw) if raw else MAX_MB
    except ValueError:
        mb = MAX_MB
    return int(mb * 2**20) if math.isfinite(mb) and mb > 0 else None


def _entries(directory: Path) -> list[dict]:
    """casshell's libraries and saved functions in ``directory``, with their sizes
    (a library's checksum included) and last use."""
    out = []
    try:
        names = os.listdir(directory)
    except OSError:
        return out
    for fname in names:
        if not _ENTRY.fullmatch(fname):
            continue
        path = directory / fname
        try:
            st = path.stat()
        except OSError:
            continue
        size = st.st_size
        if fname.endswith(".so"):
            try:
                size += _checksum_file(path).stat().st_size
            except OSError:
                pass
        out.append({"name": fname, "path": path, "bytes": size,
                    "last_used": max(st.st_atime, st.st_mtime)})
    return out


def _remove_entry(path: Path) -> bool:
    try:
        path.unlink()
    except OSError:
        return False
    if path.suffix == ".so":
        try:
            _checksum_file(path).unlink()
        except OSError:
            pass
    return True


def _apply_size_bound(directory: Path, keep: str) -> None:
    limit = _max_bytes()
    if limit is None:
        return
    entries = _entries(directory)
    total = sum(e["bytes"] for e in entries)
    for e in sorted(entries, key=lambda e: e["last_used"]):
        if total <= limit:
            break
        if e["name"] != keep and _remove_entry(e["path"]):
            total -= e["bytes"]


def _own_files(directory: Path) -> list[Path]:
    try:
        names = os.listdir(directory)
    except OSError:
        return []
    return [directory / n for n in names
            if _ENTRY.fullmatch(n) or _CHECKSUM.fullmatch(n) or _TEMPORARY.fullmatch(n)]


def _other_directories() -> list[Path]:
    here = _configured_directory()
    try:
        return sorted(p for p in here.parent.glob("casadi-*") if p.is_dir() and p != here)
    except OSError:
        return []


def cache_info() -> dict:
    """The cache directory of this CasADi version, platform and architecture:
    ``{"directory", "files", "bytes", "max_bytes", "entries", "other_directories"}``;
    ``files`` and ``bytes`` count all of casshell's files there (libraries, checksums,
    saved functions, leftover temporaries), ``entries`` lists the libraries and saved
    functions, most recently used first (name, bytes with the checksum, last_used as a
    POSIX time, verified: whether a library's checksum matches, None for other kinds),
    ``other_directories`` those of other versions or architectures (directory, files,
    bytes)."""
    directory = _configured_directory()

    def sizes(d):
        files = _own_files(d)
        total = 0
        for p in files:
            try:
                total += p.stat().st_size
            except OSError:
                pass
        return len(files), total

    files, total = sizes(directory)
    entries = [{"name": e["name"], "bytes": e["bytes"], "last_used": e["last_used"],
                "verified": (_status(e["path"]) == "ok") if e["name"].endswith(".so")
                else None}
               for e in sorted(_entries(directory), key=lambda e: -e["last_used"])]
    others = []
    for d in _other_directories():
        n, b = sizes(d)
        others.append({"directory": str(d), "files": n, "bytes": b})
    return {"directory": str(directory), "files": files, "bytes": total,
            "max_bytes": _max_bytes(), "entries": entries, "other_directories": others}


def cache_clear(all_directories: bool = False) -> int:
    """Remove casshell's libraries (with their checksums), saved functions and leftover
    temporaries from the cache directory (and, with ``all_directories``, from those of
    other CasADi versions and architectures under ``$CASSHELL_CACHE``); other files are
    left alone.  Returns the number of libraries and saved functions removed.  Libraries
    already loaded by running processes stay usable."""
    dirs = [_configured_directory()] + (_other_directories() if all_directories else [])
    removed = 0
    for d in dirs:
        for path in _own_files(d):
            try:
                path.unlink()
            except OSError:
                continue
            removed += bool(_ENTRY.fullmatch(path.name))
        if d != dirs[0]:
            try:
                d.rmdir()  # only if empty
            except OSError:
                pass
    return removed

