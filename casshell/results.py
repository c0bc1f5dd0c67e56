"""Results: typed, self-describing, saved as strict versioned JSON.

A :class:`Solution` (one equilibrium) and a :class:`casshell.continuation.branch.BranchPoint`
(one point of a traced branch) share :class:`Result`: the headline ``energy`` and ``d``
are casshell's best estimates (the three-level extrapolation from nested meshes where it
exists), with their error bars in ``error`` (an :class:`ErrorEstimate`); the plain
second-order values on the mesh are ``energy_mesh`` and ``d_mesh``, next to the mesh
arrays they belong to.  The solver outcome is a :class:`Status` (solver and reason).

A result keeps the :class:`~casshell.problem.scene.Scene` and energy model it was
computed for (objects, so that custom scenes can be analysed further) and its options.
Files are JSON with ``format`` and ``version`` keys, no NaN or infinity tokens (written
as null), and loading ignores keys it does not know; a file that is not a casshell file,
claims a newer version or whose arrays do not fit its mesh is refused with an
:class:`~casshell.errors.InputError` naming the file and the problem.
"""
from __future__ import annotations

import contextlib
import enum
import functools
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import casadi
import numpy as np

from ._version import __version__
from .discrete.mesh import MeshSpec
from .errors import InputError
from .files import atomic_write
from .problem.models import get_model
from .problem.scenes import SCENES

__all__ = ["Result", "Solution", "ErrorEstimate", "Status", "Solver", "Reason", "versions",
           "FORMAT_VERSION", "to_json", "write_json", "read_json"]

FORMAT_VERSION = 2

_NODAL = ("s", "rt", "zt", "psit")
_MIDPOINT = ("sm", "fs", "es", "ephi", "Ks", "Kphi", "eta")


# ---------------------------------------------------------------- JSON helpers
def _clean(obj: Any) -> Any:
    """A JSON-ready copy: numpy to Python, NaN and infinities to None."""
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


def read_json(path: str | Path, kind: str | tuple) -> dict:
    """A casshell JSON file of ``kind`` (``"solution"``, ``"branch"``, or a tuple of
    kinds accepted), checked."""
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
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise InputError(f"{path}: unsupported {kind} file version {version!r} (this casshell "
                         f"reads versions up to {FORMAT_VERSION})")
    return data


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


# ---------------------------------------------------------------- status
class Solver(str, enum.Enum):
    """Which solver produced a result."""

    NEWTON = "newton"
    IPOPT = "ipopt"


class Reason(str, enum.Enum):
    """Why a solve ended."""

    CONVERGED = "converged"
    ROUNDING_FLOOR = "converged at the rounding floor"
    NOT_CONVERGED = "not converged"


@dataclass(frozen=True)
class Status:
    """The outcome of a solve: the solver, the reason it ended and the solver's own
    word (IPOPT's return status; empty for Newton)."""

    solver: Solver
    reason: Reason
    detail: str = ""

    @property
    def converged(self) -> bool:
        return self.reason in (Reason.CONVERGED, Reason.ROUNDING_FLOOR)

    def __str__(self) -> str:
        extra = f" ({self.detail})" if self.detail else ""
        return f"{self.solver.value}: {self.reason.value}{extra}"

    def to_dict(self) -> dict:
        return {"solver": self.solver.value, "reason": self.reason.value, "detail": self.detail}

    @classmethod
    def from_dict(cls, data: dict) -> "Status":
        return cls(Solver(data["solver"]), Reason(data["reason"]), data.get("detail", ""))


# ---------------------------------------------------------------- error estimate
@dataclass(frozen=True)
class ErrorEstimate:
    """Error bars of a result's headline values, and how they were obtained.

    ``method``: ``"romberg-3"`` (three nested meshes: the h^2 and h^4 terms removed; the
    error bar is the difference from the two-level value, an upper estimate),
    ``"richardson-2"`` (two meshes; the error bar is the Richardson correction, an upper
    estimate of the extrapolated value's error), ``"contact-2"`` (a solve with contact:
    the value on n, its error bar the difference from n/2, no order assumed) or
    ``"none"`` (one mesh, or nested
    solves on different equilibria: no error bar, NaN).  ``energy_mesh``, ``d_mesh``:
    the estimated errors of the plain second-order values on the finest mesh,
    ``|X_n - X_{n/2}| / 3``.  ``levels``: ``(n, energy, d)`` of each nested solve,
    finest first.  ``shape_gap``: the largest tangent-angle difference between the
    nested solutions (small: one equilibrium).  For a point of a traced branch or a
    fold, ``value`` is the error bar of the continued parameter's value where the
    nested solves were parametrised by d (near folds) and the value was extrapolated."""

    method: str = "none"
    energy: float = math.nan
    d: float = math.nan
    energy_mesh: float = math.nan
    d_mesh: float = math.nan
    levels: tuple = ()
    richardson_energy: float = math.nan
    richardson_d: float = math.nan
    shape_gap: float = math.nan
    quarter_shape_gap: float = math.nan
    order: int = 2
    value: float = math.nan  # error bar of a branch point's or fold's parameter value
    best_value: float = math.nan  # its extrapolated value (where the levels vary it)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["levels"] = [list(lv) for lv in self.levels]
        return out

    @classmethod
    def from_dict(cls, data: dict | None) -> "ErrorEstimate":
        data = dict(data or {})
        kw = {}
        for f in fields(cls):
            if f.name not in data:
                continue
            v = data[f.name]
            if f.name == "levels":
                v = tuple((int(a), _num(b), _num(c)) for a, b, c in v)
            elif f.name == "method":
                v = str(v)
            elif f.name == "order":
                v = int(v)
            else:
                v = _num(v)
            kw[f.name] = v
        return cls(**kw)


# ---------------------------------------------------------------- results
@dataclass(kw_only=True)
class Result:
    """What every equilibrium result reports (module docstring): best ``energy`` (E of
    eq:E2, C = 1) and ``d`` with ``error``; ``energy_mesh``, ``d_mesh`` and
    ``energy_split_mesh`` (stretch/couple/bend) on the finest mesh; ``stationarity``,
    casshell's relative KKT residual; ``n_negative``, the number of negative
    eigenvalues of the reduced Hessian at the returned point (0: a minimum, stable to
    axisymmetric perturbations; -1: undetermined, or not converged); the contact check
    of the shape (``self_intersects``, ``interpenetrates``, ``min_gap``: the model has no
    contact); ``seconds``, the wall time that produced it."""

    energy: float
    d: float
    error: ErrorEstimate = field(default_factory=ErrorEstimate)
    energy_mesh: float = math.nan
    d_mesh: float = math.nan
    energy_split_mesh: dict = field(default_factory=dict)
    converged: bool = True
    iterations: int = 0
    seconds: float = 0.0
    stationarity: float = math.nan
    self_intersects: bool = False
    interpenetrates: bool = False
    min_gap: float = math.nan
    n_negative: int = -1

    @property
    def stable(self) -> bool:
        return self.n_negative == 0

    def headline(self) -> dict:
        """The headline numbers: best values with their error bars."""
        return {"energy": self.energy, "d": self.d,
                "error": {"energy": self.error.energy, "d": self.error.d}}


def _nodal_or_none(data: dict, key: str, n: int, source: str):
    """An optional nodal array of a saved solution (n + 1 values), or None."""
    if data.get(key) is None:
        return None
    out = np.asarray([_num(v) for v in data[key]], dtype=float)
    if out.shape != (n + 1,):
        raise InputError(f"{source}: {key} has {out.size} values, the mesh n = {n} needs {n + 1}")
    return out


def _scene_of(name: str, scene):
    if scene is not None:
        if getattr(scene, "name", None) != name:
            raise InputError(f"the file holds scene {name!r}, not {getattr(scene, 'name', scene)!r}")
        return scene
    if name not in SCENES:
        raise InputError(f"the file holds the custom scene {name!r}: pass scene=<the Scene object>")
    return SCENES[name]


def _model_of(name: str, model):
    return get_model(model if model is not None else name)


@dataclass(kw_only=True, repr=False)
class Solution(Result):
    """An equilibrium of a scene under an energy model (see :class:`Result`).

    Nodal arrays (``s``, the undeformed arclength of the nodes): ``rt, zt, psit``.
    Midpoint arrays (``sm``): ``fs`` and the strains ``es, ephi, Ks, Kphi`` and ``eta``
    (eq:EsEphi, eq:KsKphi, eq:eta).  ``d`` is the displacement of the ``s = 0`` end
    with the ``s = L`` end held (docs/model.md).  ``scene`` and ``model`` are the
    objects solved; ``status`` the solver's outcome; ``message`` what a user should
    know (warnings, why there is no error bar, several equilibria).
    ``other_equilibria``: equilibria the nested coarse solves found other than this one
    (``{"n", "energy", "d", "lower_energy"}``, mesh values on their meshes); where
    there are several, :func:`casshell.trace` finds them all."""

    scene: Any
    model: Any
    params: dict
    n: int
    s: np.ndarray
    rt: np.ndarray
    zt: np.ndarray
    psit: np.ndarray
    sm: np.ndarray
    fs: np.ndarray
    es: np.ndarray
    ephi: np.ndarray
    Ks: np.ndarray
    Kphi: np.ndarray
    eta: np.ndarray
    status: Status = Status(Solver.NEWTON, Reason.CONVERGED)
    mesh: Any = None  # the MeshSpec
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    message: str = ""
    other_equilibria: tuple = ()
    #: with contact: the deformed thickness h0 at the nodes, and ``contact``: the spec,
    #: the contact pressure at the nodes (force per unit area of the deformed
    #: midsurface), the gaps in contact with their ring forces, the total force
    thickness: np.ndarray | None = None
    contact: dict | None = None

    @property
    def scene_name(self) -> str:
        return self.scene.name

    @property
    def solve_seconds(self) -> float:
        return self.seconds

    def summary(self) -> dict:
        """The scalar results as a JSON-ready dict (headline values first)."""
        return _clean({
            "energy": self.energy, "d": self.d, "error": self.error.to_dict(),
            "energy_mesh": self.energy_mesh, "d_mesh": self.d_mesh,
            "energy_split_mesh": dict(self.energy_split_mesh),
            "scene": self.scene.name, "model": self.model.name, "params": dict(self.params),
            "n": self.n, "mesh": _mesh_dict(self.mesh),
            "converged": self.converged, "status": self.status.to_dict(),
            "iterations": self.iterations, "seconds": self.seconds,
            "max_abs_eta": float(np.max(np.abs(self.eta))) if len(self.eta) else 0.0,
            "stationarity": self.stationarity, "n_negative": self.n_negative,
            "stable": self.stable, "other_equilibria": [dict(o) for o in self.other_equilibria],
            "self_intersects": self.self_intersects, "interpenetrates": self.interpenetrates,
            "min_gap": self.min_gap, "message": self.message, "options": dict(self.options),
            "versions": dict(self.versions),
            **({} if self.contact is None else {"contact": {
                k: v for k, v in self.contact.items() if k != "pressure"}}),
        })

    def to_dict(self) -> dict:
        out = self.summary()
        out = {"format": "casshell.solution", "version": FORMAT_VERSION, **out}
        for k in _NODAL + _MIDPOINT:
            out[k] = _clean(np.asarray(getattr(self, k)))
        if self.thickness is not None:
            out["thickness"] = _clean(np.asarray(self.thickness))
        if self.contact is not None:
            out["contact_pressure"] = _clean(np.asarray(self.contact["pressure"]))
        return out

    @classmethod
    def from_dict(cls, data: dict, scene=None, model=None, source: str = "data") -> "Solution":
        with loading(source, "solution"):
            if not isinstance(data, dict):
                raise TypeError(f"a solution is an object, not {type(data).__name__}")
            n = _int(data["n"], "n", 1)
            arrays = {k: np.asarray([_num(v) for v in data[k]], dtype=float)
                      for k in _NODAL + _MIDPOINT}
            for k in _NODAL:
                if arrays[k].shape != (n + 1,):
                    raise InputError(f"{source}: {k} has {arrays[k].size} values, the mesh "
                                     f"n = {n} needs {n + 1}")
            for k in _MIDPOINT:
                if arrays[k].shape != (n,):
                    raise InputError(f"{source}: {k} has {arrays[k].size} values, the mesh "
                                     f"n = {n} needs {n}")
            mesh = data.get("mesh")
            sc = _scene_of(data["scene"], scene)
            return cls(
                scene=sc, model=_model_of(data["model"], model),
                params=_params(data["params"], sc), n=n, **arrays,
                energy=_num(data["energy"]), d=_num(data["d"]),
                error=ErrorEstimate.from_dict(data.get("error")),
                energy_mesh=_num(data.get("energy_mesh")), d_mesh=_num(data.get("d_mesh")),
                energy_split_mesh={k: _num(v) for k, v in data.get("energy_split_mesh", {}).items()},
                converged=_flag(data["converged"], "converged"),
                status=Status.from_dict(data["status"]),
                iterations=_int(data.get("iterations", 0), "iterations"),
                seconds=_num(data.get("seconds", 0.0)),
                stationarity=_num(data.get("stationarity")),
                self_intersects=bool(data.get("self_intersects", False)),
                interpenetrates=bool(data.get("interpenetrates", False)),
                min_gap=_num(data.get("min_gap")),
                n_negative=_int(data.get("n_negative", -1), "n_negative", -1),
                other_equilibria=tuple(_other(o) for o in data.get("other_equilibria", ())),
                mesh=MeshSpec(**mesh) if isinstance(mesh, dict) else MeshSpec(),
                options=dict(data.get("options", {})), versions=dict(data.get("versions", {})),
                message=str(data.get("message", "")),
                thickness=_nodal_or_none(data, "thickness", n, source),
                contact=None if data.get("contact") is None else {
                    **dict(data["contact"]),
                    "pressure": _nodal_or_none(data, "contact_pressure", n, source)})

    def save(self, path: str | Path) -> Path:
        """Write the whole solution as strict JSON (full float precision), atomically."""
        return write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path, scene=None, model=None) -> "Solution":
        """Read a saved solution; ``scene`` (and ``model``) are needed for custom ones."""
        return cls.from_dict(read_json(path, "solution"), scene, model, source=str(path))

    def __repr__(self) -> str:
        e = self.error
        return (f"Solution({self.scene.name}, {self.model.name}, n={self.n}, "
                f"E={self.energy:.10g} ± {e.energy:.1e}, d={self.d:.10g} ± {e.d:.1e}, "
                f"{self.status}, {self.seconds * 1e3:.1f} ms)")


def _other(o: dict) -> dict:
    """One entry of ``other_equilibria`` read back."""
    return {"n": int(o["n"]), "energy": _num(o["energy"]), "d": _num(o["d"]),
            "lower_energy": bool(o.get("lower_energy", False))}


def _mesh_dict(mesh) -> dict | None:
    return None if mesh is None else dict(vars(mesh))
