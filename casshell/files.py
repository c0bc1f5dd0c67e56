"""Output files: checked before anything is computed, written atomically.

Every file casshell writes (solutions, branches, figures, reports) goes through
:func:`atomic_write` or :func:`atomic_path`: the data go to a temporary file in the
target's folder, which is renamed over the target only when complete, so that an
interrupted or failed write never leaves a truncated file under the target's name.
:func:`check_writable` and :func:`check_folder` find out, before a computation, whether
its output can be written at all (by writing a probe file there: permission bits alone
do not say, e.g. for root, on a read-only file system or in ``/proc``).  Failures are
:class:`~casshell.errors.InputError` naming the path.
"""
from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from .errors import InputError

__all__ = ["atomic_write", "atomic_path", "check_writable", "check_folder"]


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def _probe(folder: Path, what: str) -> None:
    """Create and remove a temporary file in ``folder`` (InputError naming ``what``)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".casshell-probe-", suffix=".tmp")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise InputError(f"cannot write {what}: {_reason(exc)}") from None


def check_writable(path: str | Path | None) -> None:
    """Refuse, before computing, a file path that cannot be written: a folder, a file in
    a folder that does not exist, or one where no file can be created."""
    if path is None:
        return
    if not str(path).strip():
        raise InputError("an output file needs a name (an empty one was given)")
    p = Path(path)
    if p.is_dir():
        raise InputError(f"cannot write {path}: it is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"cannot write {path}: folder {parent} does not exist")
    if p.exists() and not p.is_file():
        raise InputError(f"cannot write {path}: it is not a regular file")
    _probe(parent, str(path))


def check_folder(path: str | Path) -> Path:
    """An output folder, created if needed, in which files can be written (InputError
    otherwise)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"cannot write into {path}: it exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder {path}: {_reason(exc)}") from None
    _probe(p, f"into the folder {path}")
    return p


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """A temporary path beside ``path`` (same suffix) to write to; renamed to ``path``
    when the block ends without an error, removed otherwise."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".",
                                   prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
        os.close(fd)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {_reason(exc)}") from None
    try:
        yield Path(tmp)
        os.chmod(tmp, _mode(path))
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {_reason(exc)}") from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _mode(path: Path) -> int:
    """The permissions the file gets: those of the file it replaces, else what the
    umask gives a new file (a temporary file is private: 0600)."""
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` atomically (module docstring)."""
    path = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_path(path) as tmp:
        try:
            tmp.write_bytes(raw)
        except OSError as exc:
            raise InputError(f"cannot write {path}: {_reason(exc)}") from None
    return path
