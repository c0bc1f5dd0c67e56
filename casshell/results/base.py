"""One base for every result: provenance, strict versioned files, one loader.

A result type is a dataclass that derives from :class:`ResultBase` and declares

* ``kind`` (its file's ``"format": "casshell.<kind>"``) and ``version`` (the newest
  version of that file this casshell writes and reads; older ones are read too, newer
  ones refused);
* the provenance fields (:data:`PROVENANCE`): ``scene`` and ``model`` (the objects),
  ``params``, the mesh ``n``, ``options`` (what the computation was asked), ``versions``
  (:func:`~casshell.results.jsonio.versions`) and ``seconds``;
* every estimated number with its error bar in an
  :class:`~casshell.results.records.ErrorEstimate`;
* its other fields, each with the :class:`~casshell.results.fields.Codec` that writes
  and reads it (inferred from its annotation, or given in ``codecs``;
  :mod:`casshell.results.fields`).

The base gives ``to_dict()`` (JSON-ready: ``format``, ``version``, the provenance keys
from :meth:`ResultBase.provenance`, then the declared fields) and the classmethod
``from_dict(data, scene, model, source)``, which checks every field
(:func:`~casshell.results.jsonio.loading` turns the errors into
:class:`~casshell.errors.InputError` naming the file; an older version's content is
first brought up to date by ``upgrade``); a kind whose file is not one key per field
defines them itself.  It gives :meth:`ResultBase.save` (strict JSON, atomically), the classmethod
:meth:`ResultBase.load` and equality (:func:`equal`: arrays and floats exactly, NaN
equal to NaN).  Every kind is registered in :data:`KINDS`, so that :func:`load` returns
the right type for any casshell file.

A scene is stored by name when it is a built-in one; a custom scene by name and, where
it can be found, the importable ``"module:qualname"`` of its object or factory
(``scene_source``: found in the module that defines its midline, or declared with
:func:`define_source`).  Loading imports it (a factory is called without
arguments); when it cannot be imported, or is not the scene named, loading says so
(InputError) and asks for ``scene=``.  Importing it runs that module's code: load only
files you trust.  A model is stored by name; one not registered under its name
(:func:`casshell.register`) also by its source (``model_source``), found in the module
of its class or declared alike.
"""
from __future__ import annotations

import dataclasses
import enum
import importlib
import math
import numbers
import re
import sys
import weakref
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .. import display
from ..errors import InputError
from ..problem.models import MODELS, EnergyModel, get_model
from ..problem.scene import Scene
from ..problem.scenes import SCENES
from .fields import codec_of
from .jsonio import _int, _num, check_version, loading, read_json, write_json

__all__ = ["ResultBase", "KINDS", "PROVENANCE", "load", "equal", "define_source",
           "scene_source", "model_source"]

#: the provenance fields of every result
PROVENANCE = ("scene", "model", "params", "n", "options", "versions", "seconds")

#: kind -> "module:qualname" of its type (imported on first use by :func:`load`)
KINDS: dict[str, str] = {
    "solution": "casshell.results.solution:Solution",
    "branch": "casshell.continuation.branch:Branch",
    "foldcurve": "casshell.continuation.curves:FoldCurve",
    "cuspcurve": "casshell.continuation.curves:CuspCurve",
    "maxwellcurve": "casshell.continuation.curves:MaxwellCurve",
    "criticalwidth": "casshell.continuation.critical:CriticalWidth",
    "equilibria": "casshell.continuation.deflation:Equilibria",
    "energyprofile": "casshell.continuation.profile:EnergyProfile",
    "deflatedbranches": "casshell.continuation.defcon:DeflatedBranches",
    "stability": "casshell.azimuthal.results:Stability",
    "branchstability": "casshell.azimuthal.results:BranchStability",
    "solid3d": "casshell.solid.api:Solid3D",
    "trace3d": "casshell.solid.trace:Trace3D",
    "fit": "casshell.fitting.result:FitResult",
    "fitcomparison": "casshell.fitting.result:FitComparison",
    "shellcomparison": "casshell.solid.compare:ShellComparison",
}
_CLASSES: dict[str, type] = {}


class ResultBase:
    """The base of every result (module docstring)."""

    kind: ClassVar[str] = ""
    version: ClassVar[int] = 1

    # ------------------------------------------------------------- rich display
    def _display_rows(self) -> list[tuple[str, str]] | None:
        """(name, value) rows of the HTML table a notebook shows (None: no table)."""
        return None

    def _repr_html_(self) -> str | None:
        rows = self._display_rows()
        return None if rows is None else display.table(type(self).__name__, rows)

    def _repr_png_(self) -> bytes | None:
        """A small figure (:mod:`casshell.display`), or None."""
        return display.png(self)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        kind = cls.__dict__.get("kind")
        if kind:
            ref = f"{cls.__module__}:{cls.__qualname__}"
            if KINDS.setdefault(kind, ref) != ref:
                raise TypeError(f"result kind {kind!r} is already {KINDS[kind]}, not {ref}")
            _CLASSES[kind] = cls

    # ------------------------------------------------------------- the protocol
    #: field name -> its :class:`~casshell.results.fields.Codec`, where the annotation
    #: does not say (:mod:`casshell.results.fields`)
    codecs: ClassVar[dict] = {}
    #: properties also written to the file, for its readers (not read back)
    derived: ClassVar[tuple] = ()

    @classmethod
    def layout(cls) -> list:
        """(name, codec, field) of every field written after the provenance, in
        declaration order (the fields declared ``compare=False`` left out)."""
        if "_layout" not in cls.__dict__:
            cls._layout = [(f.name, codec_of(cls, f), f) for f in dataclasses.fields(cls)
                           if f.name not in PROVENANCE and f.compare]
        return cls._layout

    def to_dict(self) -> dict:
        """The file's content: ``format``, ``version``, the provenance keys, then every
        declared field (:mod:`casshell.results.fields`) and the :attr:`derived`
        properties (JSON as :func:`~casshell.results.jsonio.to_json` writes it: NaN as
        null, records by their ``to_dict``)."""
        out = {**self.header(), **self.provenance()}
        for name, codec, _ in self.layout():
            if codec.write is not None:
                out[codec.key or name] = codec.write(getattr(self, name), self)
        for name in self.derived:
            out[name] = getattr(self, name)
        return out

    @classmethod
    def upgrade(cls, data: dict, version: int) -> dict:
        """The content of an older version's file as the current version's (none older
        unless a kind says)."""
        return data

    @classmethod
    def from_dict(cls, data: dict, scene=None, model=None, source: str = "data"):
        """The result from a file's content, every field checked (InputError naming
        ``source``); ``scene``, ``model``: the objects to use instead of the named ones."""
        with loading(source, cls.kind):
            version = checked_header(cls, data, source)
            if version < cls.version:
                data = cls.upgrade(dict(data), version)
            known = read_provenance(data, scene, model, source)
            init = {f.name for f in dataclasses.fields(cls) if f.init}
            kw = {k: v for k, v in known.items() if k in init}
            for name, codec, f in cls.layout():
                key = codec.key or name
                if key in data:
                    value = codec.read(data[key], known, name)
                elif f.default is not dataclasses.MISSING:
                    value = f.default
                elif f.default_factory is not dataclasses.MISSING:
                    value = f.default_factory()
                else:
                    raise KeyError(key)
                known[name] = kw[name] = value
            return cls(**kw)

    def header(self) -> dict:
        """``format`` and ``version`` of this result's file."""
        return {"format": f"casshell.{self.kind}", "version": self.version}

    def provenance(self) -> dict:
        """The provenance keys of a file (module docstring)."""
        opts = self.options
        opts = opts.to_dict() if hasattr(opts, "to_dict") else dict(opts or {})
        model = getattr(self, "model", None)  # (None: a result of no shell model, the 3D body)
        return {"scene": self.scene.name, **_source_key(self.scene, model),
                "model": None if model is None else model.name,
                "params": dict(self.params), "n": self.n, "options": opts,
                "versions": dict(self.versions), "seconds": self.seconds}

    # ------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write the result as strict JSON (full float precision), atomically."""
        return write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path, scene=None, model=None):
        """Read a saved result of this kind; ``scene`` (and ``model``) are needed for a
        custom one that the file cannot name importably."""
        return cls.from_dict(read_json(path, cls.kind, cls.version), scene, model,
                             source=str(path))

    def __eq__(self, other) -> bool:
        return equal(self, other)

    __hash__ = None


_SWEEP_LOADER = "casshell.sweeps.runner:load_sweep"


def _resolve(ref: str):
    """The object ``"module:qualname"`` names (its module imported by name, as the
    package root loads its public names: a registry, not an import of a higher layer)."""
    module, _, qual = ref.partition(":")
    obj = importlib.import_module(module)
    for part in qual.split("."):
        obj = getattr(obj, part)
    return obj


def kind_class(kind: str) -> type:
    """The result type of ``kind`` (its module imported by name, :data:`KINDS`)."""
    if kind not in _CLASSES:
        _resolve(KINDS[kind])
    return _CLASSES[kind]


def load(path: str | Path, scene=None, model=None):
    """Any saved casshell result at ``path``, as its type (a ``.nc`` file: a sweep,
    :func:`casshell.load_sweep`); ``scene``, ``model``: the objects to use where the
    file's scene or model cannot be imported (a custom one)."""
    if Path(path).suffix == ".nc":
        return _resolve(_SWEEP_LOADER)(path)
    data = read_json(path, tuple(KINDS), lambda kind: kind_class(kind).version)
    cls = kind_class(data["format"].split(".", 1)[1])
    return cls.from_dict(data, scene, model, source=str(path))


# ---------------------------------------------------------------- provenance
def checked_header(cls, data, source) -> int:
    """The version of a ``cls.kind`` file's data (its format and version checked)."""
    if not isinstance(data, dict):
        raise TypeError(f"a {cls.kind} is an object, not {type(data).__name__}")
    if data.get("format") != f"casshell.{cls.kind}":
        raise InputError(f"{source} is not a casshell {cls.kind} (format "
                         f"{data.get('format')!r})")
    return check_version(data.get("version"), cls.kind, cls.version, source)


def read_provenance(data: dict, scene=None, model=None, source: str = "data") -> dict:
    """The provenance fields of a file's data as constructor keywords (checked)."""
    sc = scene_of(data["scene"], scene, data.get("scene_source"))
    params = data["params"]
    if not isinstance(params, dict):
        raise TypeError(f"params must be an object, not {type(params).__name__}")
    known = set(sc.names) | set(getattr(sc, "aliases", {}))
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"params {', '.join(unknown)} are not parameters of scene {sc.name!r}")
    opts, vers = data.get("options") or {}, data.get("versions") or {}
    if not isinstance(opts, dict) or not isinstance(vers, dict):
        raise TypeError("options and versions must be objects")
    named = data["model"]
    return {"scene": sc, "model": None if named is None else model_of(named, model,
                                                                     data.get("model_source")),
            "params": {k: _num(v) for k, v in params.items()}, "n": _int(data["n"], "n", 1),
            "options": dict(opts), "versions": {str(k): str(v) for k, v in vers.items()},
            "seconds": _num(data.get("seconds", 0.0))}


_SOURCES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_REF = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


def define_source(obj, ref: str) -> None:
    """Declare where a custom scene (or energy model) ``obj`` is defined: ``ref`` is
    ``"module:qualname"`` of the object or of a factory that returns it when called
    without arguments (for objects made by a factory, which :func:`scene_source` cannot
    find by itself)."""
    if not isinstance(ref, str) or not _REF.match(ref):
        raise InputError(f"a source is 'module:qualname', not {ref!r}")
    _SOURCES[obj] = ref


def _source(obj, builtin: dict, modules) -> str | None:
    """Where a custom object is defined: None if it is the built-in (registered) one of
    its name; declared; or a top-level name of one of ``modules`` bound to it."""
    if builtin.get(obj.name) is obj:
        return None
    try:
        if obj in _SOURCES:
            return _SOURCES[obj]
    except TypeError:  # not weak-referenceable
        pass
    for mod in dict.fromkeys(modules):
        if not mod or mod == "__main__" or mod not in sys.modules:
            continue
        for name, value in vars(sys.modules[mod]).items():
            if value is obj:
                return f"{mod}:{name}"
    return None


def scene_source(scene) -> str | None:
    """``"module:qualname"`` of a custom scene (module docstring): declared, or found in
    the module of its midline or intrinsic functions; None for a built-in scene, or where
    none is known (then loading needs ``scene=``)."""
    return _source(scene, SCENES, [getattr(getattr(scene, f, None), "__module__", None)
                                   for f in ("midline", "intrinsic")])


def model_source(model) -> str | None:
    """``"module:qualname"`` of an energy model that is not registered under its name
    (declared, or found in the module of its class); None otherwise."""
    return _source(model, MODELS, [type(model).__module__])


def _source_key(scene, model=None) -> dict:
    out = {}
    ref = scene_source(scene)
    if ref is not None:
        out["scene_source"] = ref
    ref = None if model is None else model_source(model)
    if ref is not None:
        out["model_source"] = ref
    return out


def _import(ref: str, name: str, cls: type, what: str):
    """The object of class ``cls`` named ``name`` that ``ref`` imports (InputError)."""
    why = None
    if not isinstance(ref, str) or not _REF.match(ref):
        why = f"{ref!r} is not 'module:qualname'"
    else:
        module, _, qual = ref.partition(":")
        try:
            obj = importlib.import_module(module)
            for part in qual.split("."):
                obj = getattr(obj, part)
        except Exception as exc:  # noqa: BLE001 - any failure of user code to import
            why = f"it cannot be imported ({type(exc).__name__}: {exc})"
        else:
            if not isinstance(obj, cls) and callable(obj):
                try:
                    obj = obj()
                except Exception as exc:  # noqa: BLE001 - any failure of a user factory
                    why = f"calling it failed ({type(exc).__name__}: {exc})"
        if why is None:
            if not isinstance(obj, cls):
                why = f"it is a {type(obj).__name__}, not a {cls.__name__}"
            elif obj.name != name:
                why = f"it is the {what} {obj.name!r}"
    if why is not None:
        raise InputError(f"the file holds the custom {what} {name!r} defined at {ref!r}, but "
                         f"{why}: pass {what.split()[-1]}=<the {cls.__name__} object>")
    return obj


def scene_of(name: str, scene=None, ref: str | None = None):
    """The scene a file names: ``scene`` if given (it must have that name), else the
    built-in one, else the one its source ``ref`` imports (module docstring)."""
    if scene is not None:
        if getattr(scene, "name", None) != name:
            raise InputError(f"the file holds scene {name!r}, not {getattr(scene, 'name', scene)!r}")
        return scene
    if ref is not None:
        return _import(ref, name, Scene, "scene")
    if name not in SCENES:
        raise InputError(f"the file holds the custom scene {name!r}: pass scene=<the Scene object>")
    return SCENES[name]


def model_of(name: str, model=None, ref: str | None = None):
    """The energy model a file names: ``model`` if given, else the one registered under
    its name, else the one its source ``ref`` imports."""
    if model is None and ref is not None and name not in MODELS:
        return _import(ref, name, EnergyModel, "energy model")
    return get_model(model if model is not None else name)


# ---------------------------------------------------------------- equality
def _named(x) -> bool:
    return isinstance(x, (Scene, EnergyModel))


def _number(x) -> bool:
    return x is None or (isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)))


def equal(a: Any, b: Any) -> bool:
    """Whether two results (or their parts) ``a`` and ``b`` are the same: dataclasses field by field
    (same type), arrays by shape and values exactly, floats exactly with NaN equal to
    NaN (and to None, JSON's missing number), lists and tuples alike, scenes and models
    by name."""
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)) or \
                isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
            x, y = np.asarray(a), np.asarray(b)
            if x.shape != y.shape:
                return False
            if x.dtype.kind in "fc" and y.dtype.kind in "fc":
                return bool(np.array_equal(x, y, equal_nan=True))
            return all(equal(p, q) for p, q in zip(x.tolist(), y.tolist()))
        return False
    if _named(a) or _named(b):
        return type(a) is type(b) and a.name == b.name
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(equal(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a) if f.compare)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(
            equal(p, q) for p, q in zip(a, b))
    if isinstance(a, enum.Enum) or isinstance(b, enum.Enum):
        return a == b
    if _number(a) and _number(b):
        x = math.nan if a is None else float(a)
        y = math.nan if b is None else float(b)
        return x == y or (math.isnan(x) and math.isnan(y))
    return bool(a == b)

