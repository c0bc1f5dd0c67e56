"""Strict JSON files: writing (atomic, no NaN tokens), reading (checked), the
validators every loader uses and the versions of the numerical stack.

Files are JSON objects with ``format`` (``"casshell.<kind>"``) and ``version`` keys,
no NaN or infinity tokens (written as null); a file that is not a casshell file of the
kind asked for, or claims a version newer than this casshell reads, is refused with an
:class:`~casshell.errors.InputError` naming the file and the problem.
"""
from __future__ import annotations

import contextlib
import enum
import functools
import json
import math
from pathlib import Path
from typing import Any

import casadi
import numpy as np

from .._version import __version__
from ..errors import InputError
from ..files import atomic_write

FORMAT_VERSION = 2  # of solution and branch files


# ---------------------------------------------------------------- JSON helpers
def _clean(obj: Any) -> Any:
    """A JSON-ready copy: numpy to Python, NaN and infinities to None, records (objects
    with ``to_dict()``) to their dicts."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if hasattr(obj, "to_dict") and not isinstance(obj, type):  # a record (ErrorEstimate, ...)
        return _clean(obj.to_dict())
    return obj


def to_json(obj: Any) -> str:
    """Strict JSON (no NaN tokens: non-finite numbers are written as null)."""
    return json.dumps(_clean(obj), allow_nan=False)


def write_json(path: str | Path, obj: Any) -> Path:
    """Write strict JSON atomically (a temporary file in the same folder, then renamed)."""
    return atomic_write(path, to_json(obj))


def _no_constant(token: str):
    raise ValueError(f"non-finite number {token} (casshell writes null for a missing number)")


def _finite_float(token: str) -> float:
    x = float(token)
    if not math.isfinite(x):
        raise ValueError(f"number {token} overflows a double")
    return x


def strict_loads(text: str) -> Any:
    """JSON as casshell writes it: ``NaN``, ``Infinity`` and numbers that overflow a
    double (``1e999``) are refused (ValueError), not read as non-finite floats."""
    return json.loads(text, parse_constant=_no_constant, parse_float=_finite_float)


def read_json(path: str | Path, kind: str | tuple, newest=None) -> dict:
    """A casshell JSON file of ``kind`` (``"solution"``, ``"branch"``, or a tuple of
    kinds accepted), checked; ``newest``: the newest version this casshell reads (one
    number, a dict or a function of the kind; default :data:`FORMAT_VERSION`)."""
    path = Path(path)
    try:
        data = strict_loads(path.read_text())
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path} is not a JSON file (or is truncated): {exc}") from None
    except ValueError as exc:  # (strict_loads: a non-finite number)
        raise InputError(f"{path}: {exc}") from None
    kinds = (kind,) if isinstance(kind, str) else tuple(kind)
    if not isinstance(data, dict) or data.get("format") not in [f"casshell.{k}" for k in kinds]:
        raise InputError(f"{path} is not a casshell {' or '.join(kinds)} file (no \"format\": "
                         f"\"casshell.{kinds[0]}\")")
    kind = data["format"].split(".", 1)[1]
    check_version(data.get("version"), kind, newest, path)
    return data


def check_version(version, kind: str, newest, source) -> int:
    """The version of a ``kind`` file, refused (InputError) unless 1 <= it <= newest."""
    if callable(newest):
        newest = newest(kind)
    top = newest.get(kind, FORMAT_VERSION) if isinstance(newest, dict) else (
        FORMAT_VERSION if newest is None else newest)
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= top:
        raise InputError(f"{source}: unsupported {kind} file version {version!r} (this casshell "
                         f"reads versions up to {top})")
    return version


def _num(x) -> float:
    if isinstance(x, (bool, str)):  # float("1e3") and float(True) would pass
        raise TypeError(f"{x!r} is not a number")
    return math.nan if x is None else float(x)


def _int(x, name: str, low: int | None = None) -> int:
    """A JSON integer (not a bool, not 1.5), at least ``low``."""
    if isinstance(x, bool) or not isinstance(x, int) or (low is not None and x < low):
        raise ValueError(f"{name} must be an integer{'' if low is None else f' >= {low}'}, "
                         f"not {x!r}")
    return x


def _flag(x, name: str) -> bool:
    if not isinstance(x, bool):
        raise ValueError(f"{name} must be true or false, not {x!r}")
    return x


def _params(data, scene) -> dict:
    """A file's parameter values: a number for every parameter of the scene, no others."""
    if not isinstance(data, dict):
        raise TypeError(f"params must be an object, not {type(data).__name__}")
    names = set(scene.names)
    if set(data) != names:
        extra, missing = sorted(set(data) - names), sorted(names - set(data))
        raise ValueError(f"params do not fit scene {scene.name!r}"
                         + (f": unknown {', '.join(extra)}" if extra else "")
                         + (f"; missing {', '.join(missing)}" if missing else ""))
    return {k: _num(v) for k, v in data.items()}


@contextlib.contextmanager
def loading(source, kind: str):
    """Errors met while reading a casshell file, as InputErrors naming the file."""
    try:
        yield
    except InputError as exc:
        if str(source) in str(exc):
            raise
        raise InputError(f"{source}: {exc}") from None
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
        what = f"missing key {exc}" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
        raise InputError(f"{source}: not a valid casshell {kind} ({what})") from None


# ---------------------------------------------------------------- versions
def versions() -> dict[str, str]:
    """Versions of casshell and of the numerical stack that produced a result."""
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> tuple:
    return tuple({"casshell": __version__, "casadi": casadi.__version__,
                  "ipopt": _ipopt_version(), "numpy": np.__version__}.items())


def _ipopt_version() -> str:
    """IPOPT's version, read from the shared library CasADi ships (libipopt.so.X.Y.Z)."""
    for lib in sorted(Path(casadi.__file__).parent.glob("libipopt*.so.*.*.*")):
        return lib.name.split(".so.")[-1]
    for lib in sorted(Path(casadi.__file__).parent.glob("libipopt*.dylib")):
        return lib.stem.replace("libipopt.", "")
    return "unknown"

