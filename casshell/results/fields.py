"""The declared fields of a result: how each is written to its file and read back.

A result type (:class:`~casshell.results.base.ResultBase`) is a dataclass; its file is
its header, its provenance and then one key per field, in declaration order.  How a
field is written and read is its :class:`Codec`: given in the class's ``codecs``
(a dict of field name to codec), or else inferred from the field's annotation
(``float``, ``int``, ``bool``, ``str``, ``dict``, ``list``, ``tuple``, ``np.ndarray``,
``ErrorEstimate`` and ``X | None`` of these).  A field declared with ``compare=False``
(a live object such as a solver's system) is neither written nor compared.  Reading,
a key absent from the file gives the field's default, or is an error where the field
has none.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .jsonio import _flag, _int, _num
from .records import ErrorEstimate

__all__ = ["Codec", "NUMBER", "TEXT", "FLAG", "OBJECT", "LIST", "ARRAY", "ESTIMATE",
           "integer", "optional", "records", "record", "arrays", "numbers", "estimates",
           "parameter", "codec_of"]


@dataclass(frozen=True)
class Codec:
    """How one field is written and read: ``write(value, result)`` gives its JSON-ready
    value (None: the field is not written under its own key, another field's codec
    writes it); ``read(value, fields, name)`` the field from the file's value at
    ``key`` (default: the field's name), given the fields read before it (the
    provenance first) and its name (for messages)."""

    write: Callable[[Any, Any], Any] | None
    read: Callable[[Any, dict, str], Any]
    key: str | None = None


def _same(v, result):
    return v


def _checked(v, name) -> dict:
    if not isinstance(v, dict):
        raise TypeError(f"{name} must be an object, not {type(v).__name__}")
    return v


def _object(v, kw, name) -> dict:
    return dict(_checked(v, name))


def _list(v, kw, name) -> list:
    if not isinstance(v, list):
        raise TypeError(f"{name} must be a list, not {type(v).__name__}")
    return list(v)


def _text(v, kw, name) -> str:
    if not isinstance(v, str):
        raise TypeError(f"{name} must be a string, not {type(v).__name__}")
    return v


def _array(v, kw, name) -> np.ndarray:
    return np.asarray([_num(x) for x in _list(v, kw, name)], dtype=float)


NUMBER = Codec(_same, lambda v, kw, name: _num(v))
TEXT = Codec(_same, _text)
FLAG = Codec(_same, lambda v, kw, name: _flag(v, name))
OBJECT = Codec(lambda v, r: dict(v), _object)
LIST = Codec(lambda v, r: list(v), _list)
TUPLE = Codec(lambda v, r: list(v), lambda v, kw, name: tuple(_list(v, kw, name)))
ARRAY = Codec(lambda v, r: np.asarray(v).tolist(), _array)
ESTIMATE = Codec(lambda v, r: v.to_dict(), lambda v, kw, name: ErrorEstimate.from_dict(
    _object(v, kw, name)))


def integer(low: int | None = None) -> Codec:
    """An integer (not a bool), at least ``low``."""
    return Codec(lambda v, r: int(v), lambda v, kw, name: _int(v, name, low))


def optional(codec: Codec) -> Codec:
    """``codec``, or None (JSON null)."""
    return Codec(lambda v, r: None if v is None else codec.write(v, r),
                 lambda v, kw, name: None if v is None else codec.read(v, kw, name), codec.key)


def records(cls, *keys: str) -> Codec:
    """A list of records of ``cls`` (each with ``to_dict(*args)`` and the classmethod
    ``from_dict(data, *args)``), ``args`` the result's fields ``keys``."""
    return Codec(lambda v, r: [p.to_dict(*(getattr(r, k) for k in keys)) for p in v],
                 lambda v, kw, name: [cls.from_dict(_checked(p, name), *(kw[k] for k in keys))
                                      for p in _list(v, kw, name)])


def record(cls, *keys: str) -> Codec:
    """One record of ``cls`` (as :func:`records`)."""
    return Codec(lambda v, r: v.to_dict(*(getattr(r, k) for k in keys)),
                 lambda v, kw, name: cls.from_dict(_checked(v, name), *(kw[k] for k in keys)))


def _floats(v, kw, name) -> np.ndarray:
    """An array of floats of any shape from nested lists of numbers (null: NaN)."""
    a = np.asarray(v, dtype=object)
    if not all(x is None or (isinstance(x, (int, float)) and not isinstance(x, bool))
               for x in a.ravel()):
        raise TypeError(f"{name} must hold numbers (nested lists of equal lengths)")
    return a.astype(float)


def arrays() -> Codec:
    """A dict of name to array of floats (of any shape)."""
    return Codec(lambda v, r: {k: np.asarray(a).tolist() for k, a in v.items()},
                 lambda v, kw, name: {str(k): _floats(a, kw, f"{name}.{k}")
                                      for k, a in _object(v, kw, name).items()})


def numbers() -> Codec:
    """A dict of name to number."""
    return Codec(lambda v, r: dict(v),
                 lambda v, kw, name: {str(k): _num(x) for k, x in _object(v, kw, name).items()})


def estimates() -> Codec:
    """A dict of name to :class:`ErrorEstimate`."""
    return Codec(lambda v, r: {k: e.to_dict() for k, e in v.items()},
                 lambda v, kw, name: {str(k): ErrorEstimate.from_dict(_object(e, kw, name))
                                      for k, e in _object(v, kw, name).items()})


def parameter() -> Codec:
    """The name of a parameter of the result's scene."""
    def read(v, kw, name):
        if v not in kw["scene"].names:
            raise ValueError(f"{name} {v!r} is not a parameter of scene {kw['scene'].name!r}")
        return v
    return Codec(_same, read)


_BY_TYPE = {"float": NUMBER, "int": integer(), "bool": FLAG, "str": TEXT, "dict": OBJECT,
            "list": LIST, "tuple": TUPLE, "np.ndarray": ARRAY, "ErrorEstimate": ESTIMATE}


def codec_of(cls, f: dataclasses.Field) -> Codec:
    """The codec of field ``f`` of result type ``cls`` (module docstring)."""
    given = getattr(cls, "codecs", {}).get(f.name)
    if given is not None:
        return given
    kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    kind = kind.replace(" ", "")
    if kind.endswith("|None") and kind[:-5] in _BY_TYPE:
        return optional(_BY_TYPE[kind[:-5]])
    if kind in _BY_TYPE:
        return _BY_TYPE[kind]
    raise TypeError(f"{cls.__name__}.{f.name}: no codec for a field of type {f.type!r} "
                    f"(declare it in {cls.__name__}.codecs)")
