"""Solution branches: points, folds, bifurcations, Maxwell points, saved and reloaded.

A :class:`Branch` is what a trace returns: every point of a solution curve in
(parameter, state) space with its energy, ``d``, stability and cost, the folds located
on it, and (in memory, and on disk when asked) the full states, so that equilibria
between points can be computed exactly.  It keeps its scene, model, mesh and options:
anything that analyses it needs nothing else.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..discrete.layout import Layout
from ..display import params_text, pm
from ..errors import InputError
from ..results import (FORMAT_VERSION, ErrorEstimate, Result, ResultBase, _clean, _int, _num,
                       _params, loading, model_of, scene_of, write_json)
from ..results.base import _source_key
from .options import TraceOptions

__all__ = ["BranchPoint", "Fold", "Bifurcation", "Branch", "Maxwell", "EXTRAS", "declare_extra"]

#: the per-analysis data a branch may carry (``Branch.extras``), each declared by the
#: analysis that adds it: name -> what it holds.  Saved under its name at the top level
#: of the branch's file.
EXTRAS: dict[str, str] = {}


def declare_extra(name: str, doc: str) -> str:
    """Declare a key of ``Branch.extras`` (module-level, by the analysis that fills it)."""
    if EXTRAS.setdefault(name, doc) != doc:
        raise ValueError(f"branch extra {name!r} is already declared: {EXTRAS[name]}")
    return name


declare_extra("contact", "with contact (casshell.continuation.contacttrace): the spec, the "
              "events, per point the gaps in contact, the total force and the largest "
              "pressure (and, saved with states, the contact states)")
declare_extra("switched", "a branch traced from a bifurcation of another "
              "(casshell.switch_branch): where it crosses its parent (from, value, which, side)")
declare_extra("azimuthal", "the non-axisymmetric modes at every point (trace option modes, "
              "casshell.stability_along), or why not (examined, why)")


def _error_dict(err: ErrorEstimate, key: str) -> dict:
    """A point's or fold's error bars in a file: the parameter's under its name."""
    out = err.to_dict()
    return {key: out.pop("value"), "d": out.pop("d"), "energy": out.pop("energy"), **out}


def _error_of(err: dict | None, key: str) -> ErrorEstimate:
    """The error bars read back (older files hold the parameter's, d's and energy's bars
    and the method only: the rest stays unset)."""
    err = dict(err or {})
    value = err.pop(key, None)
    err.pop("value", None)
    return ErrorEstimate.from_dict({**err, "value": value})


@dataclass(kw_only=True)
class BranchPoint(Result):
    """One equilibrium on a branch (see :class:`casshell.results.Result`).  ``value``
    is the continued parameter; ``n_negative`` the number of negative eigenvalues of
    the reduced Hessian (0: stable, -1: undetermined); ``min_eig`` its eigenvalue of
    smallest magnitude (NaN: not computed); ``dvalue`` the parameter component of the
    unit tangent (its sign changes at folds); ``residual`` the largest KKT residual."""

    value: float
    min_eig: float = math.nan
    dvalue: float = math.nan
    residual: float = math.nan
    value_mesh: float = math.nan  # the parameter value on the finest mesh

    def to_dict(self, key: str) -> dict:
        return {key: self.value, "d": self.d, "energy": self.energy,
                "error": _error_dict(self.error, key),
                f"{key}_mesh": self.value_mesh, "d_mesh": self.d_mesh,
                "energy_mesh": self.energy_mesh,
                "energy_split_mesh": dict(self.energy_split_mesh), "stable": self.stable,
                "n_negative": self.n_negative, "min_eig": self.min_eig, "dvalue": self.dvalue,
                "residual": self.residual, "stationarity": self.stationarity,
                "self_intersects": self.self_intersects, "interpenetrates": self.interpenetrates,
                "min_gap": self.min_gap, "converged": self.converged,
                "iterations": self.iterations, "seconds": self.seconds}

    @classmethod
    def from_dict(cls, data: dict, key: str) -> "BranchPoint":
        return cls(value=_num(data[key]), d=_num(data["d"]), energy=_num(data["energy"]),
                   error=_error_of(data.get("error"), key),
                   value_mesh=_num(data.get(f"{key}_mesh", data[key])),
                   d_mesh=_num(data.get("d_mesh", data["d"])),
                   energy_mesh=_num(data.get("energy_mesh", data["energy"])),
                   energy_split_mesh={k: _num(v) for k, v in data.get("energy_split_mesh", {}).items()},
                   n_negative=_int(data.get("n_negative", -1), "n_negative", -1),
                   min_eig=_num(data.get("min_eig")),
                   dvalue=_num(data.get("dvalue")), residual=_num(data.get("residual")),
                   stationarity=_num(data.get("stationarity")),
                   self_intersects=bool(data.get("self_intersects", False)),
                   interpenetrates=bool(data.get("interpenetrates", False)),
                   min_gap=_num(data.get("min_gap")), converged=bool(data.get("converged", True)),
                   iterations=_int(data.get("iterations", 0), "iterations"),
                   seconds=_num(data.get("seconds", 0.0)))


@dataclass
class Fold:
    """A fold (limit point) located on a branch: the parameter turns back here.
    ``after`` is the index of the branch point just after it; ``n_negative`` the
    stability on either side."""

    value: float
    d: float
    energy: float
    after: int
    n_negative: tuple = (-1, -1)
    error: ErrorEstimate = field(default_factory=ErrorEstimate)  # value, d, energy bars
    value_mesh: float = math.nan  # the fold on the finest mesh
    d_mesh: float = math.nan
    energy_mesh: float = math.nan
    min_eig: float = math.nan  # smallest eigenvalue of the reduced Hessian there (~0)

    def __post_init__(self):
        for name, best in (("value_mesh", self.value), ("d_mesh", self.d),
                           ("energy_mesh", self.energy)):
            if math.isnan(getattr(self, name)):
                setattr(self, name, best)

    def to_dict(self, key: str) -> dict:
        return {key: self.value, "d": self.d, "energy": self.energy, "after": self.after,
                "n_negative": list(self.n_negative), f"{key}_mesh": self.value_mesh,
                "d_mesh": self.d_mesh, "energy_mesh": self.energy_mesh, "min_eig": self.min_eig,
                "error": _error_dict(self.error, key)}

    @classmethod
    def from_dict(cls, data: dict, key: str) -> "Fold":
        return cls(_num(data[key]), _num(data["d"]), _num(data["energy"]),
                   _int(data["after"], "after"),
                   tuple(_int(v, "n_negative", -1) for v in data.get("n_negative", (-1, -1))),
                   _error_of(data.get("error"), key),
                   _num(data.get(f"{key}_mesh")), _num(data.get("d_mesh")),
                   _num(data.get("energy_mesh")), _num(data.get("min_eig")))


@dataclass
class Bifurcation(Fold):
    """A bifurcation point located on a branch: another branch crosses it here (the
    inertia changes without a fold, a symmetry-breaking or transcritical point; or,
    with ``turns``, the branch folds without an inertia change: it meets its parent
    branch at a pitchfork).  ``after``, ``n_negative``, the values and error bars as
    for a :class:`Fold`; ``located`` False: only known to lie between the points (the
    inertia changed by two at once, or its location failed): the values are those of
    the point after it."""

    turns: bool = False
    located: bool = True

    def to_dict(self, key: str) -> dict:
        return {**super().to_dict(key), "turns": self.turns, "located": self.located}

    @classmethod
    def from_dict(cls, data: dict, key: str) -> "Bifurcation":
        f = Fold.from_dict(data, key)
        return cls(**{**vars(f), "turns": bool(data.get("turns", False)),
                      "located": bool(data.get("located", True))})


@dataclass
class Maxwell:
    """Parameter value where the lowest-energy equilibrium switches between branches."""

    value: float
    energy: float
    d_from: float
    d_to: float
    error: ErrorEstimate = field(default_factory=ErrorEstimate)  # value and energy bars

    def to_dict(self, key: str) -> dict:
        return {key: self.value, "energy": self.energy, "d_from": self.d_from, "d_to": self.d_to,
                "error": {key: self.error.value, "energy": self.error.energy,
                          "method": self.error.method}}


@dataclass(repr=False, eq=False)
class Branch(ResultBase):
    """A traced solution curve (see module docstring).  ``scene`` and ``model`` are the
    objects traced, ``nodes`` the (finest) mesh, ``options`` the
    :class:`~casshell.continuation.trace.TraceOptions`; ``states`` holds (x, lam) per
    point when traced with shapes.  An extrapolated trace (``levels`` > 1) also holds
    the same branch on the coarser nested meshes in ``levels`` (one-mesh branches with
    their own nodes, states and folds), from which its points' and folds' values and
    error bars come.  ``extras``: the data analyses add (keys declared in
    :data:`EXTRAS`; ``contact``, ``switched`` and ``azimuthal`` are also attributes)."""

    kind: ClassVar[str] = "branch"
    version: ClassVar[int] = FORMAT_VERSION

    scene: Any
    model: Any
    param: str
    params: dict
    n: int
    method: str
    points: list = field(default_factory=list)
    folds: list = field(default_factory=list)
    stopped: str = ""
    seconds: float = 0.0
    bifurcations: list = field(default_factory=list)  # Bifurcation points located on it
    states: list = field(default_factory=list)
    nodes: np.ndarray | None = None
    versions: dict = field(default_factory=dict)
    options: Any = None
    levels: list = field(default_factory=list)  # the same branch on the coarser meshes
    complete: bool = True  # reached its stop value (or the model's constriction limit)
    derived: tuple = ()  # parameters re-derived from param along the branch (Volvox: sf)
    extras: dict = field(default_factory=dict)  # per-analysis data (EXTRAS)

    def __post_init__(self):
        self.extras = dict(self.extras)  # (a copied branch gets its own)
        unknown = sorted(set(self.extras) - set(EXTRAS))
        if unknown:
            raise ValueError(f"undeclared branch extras {unknown} (declare_extra)")

    def _extra(name: str):
        def get(self):
            return self.extras.get(name)

        def put(self, value):
            if value is None:
                self.extras.pop(name, None)
            else:
                self.extras[name] = value

        return property(get, put, doc=EXTRAS[name] + "; None without")

    contact = _extra("contact")
    switched = _extra("switched")
    azimuthal = _extra("azimuthal")
    del _extra

    # ------------------------------------------------------------- access
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.points])

    def mesh_values(self) -> np.ndarray:
        """The parameter values of the points on the finest mesh (where its states are)."""
        return np.array([p.value_mesh if math.isfinite(p.value_mesh) else p.value
                         for p in self.points])

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in self.points], dtype=float)

    def pieces(self) -> list[tuple[int, int, int]]:
        """The pieces between folds as (k, first point, last point), ``k`` counting every
        piece, also those of one point: the same k is the same piece on two meshes with
        the same folds.  A bifurcation where the branch turns back in the parameter
        (``turns``) cuts it like a fold."""
        cuts = [0] + sorted([f.after for f in self.folds]
                            + [b.after for b in self.bifurcations if b.turns]) + [len(self.points)]
        return [(k, a, c - 1) for k, (a, c) in enumerate(zip(cuts[:-1], cuts[1:])) if c - 1 >= a]

    def segments(self) -> list[tuple[int, int]]:
        """Index ranges [i, j] of the pieces between folds (monotone in the parameter)
        that have two points or more."""
        return [(i, j) for _, i, j in self.pieces() if j > i]

    def is_multivalued(self) -> bool:
        return len(self.folds) > 0

    def __repr__(self) -> str:
        v = self.values()
        span = f"{v.min():.4g}..{v.max():.4g}" if len(v) else "no points"
        bif = f", {len(self.bifurcations)} bifurcations" if self.bifurcations else ""
        folds = "".join(f", fold at {self.param} = {pm(f.value, f.error.value)} "
                        f"(d = {pm(f.d, f.error.d)})" for f in self.folds[:3])
        more = f" (+{len(self.folds) - 3} more)" if len(self.folds) > 3 else ""
        return (f"Branch({self.scene.name}, {self.model.name}, {self.param} {span}, "
                f"n={self.n}, {len(self.points)} points, {len(self.folds)} folds{folds}{more}"
                f"{bif}, {self.seconds:.2f} s: {self.stopped})")

    def _display_rows(self) -> list[tuple[str, str]]:
        v, key = self.values(), self.param
        fixed = params_text(self.scene, {k: x for k, x in self.params.items() if k != key})
        rows = [("scene, model", f"{self.scene.name}, {self.model.name}"),
                ("parameters", fixed),
                (f"traced in {key}", f"{v.min():.6g} to {v.max():.6g}" if len(v) else "no points"),
                ("points", f"{len(self.points)} on n = {self.n} "
                           f"({len(self.levels) + 1} nested meshes)")]
        if self.points:
            p = self.points[-1]
            rows.append((f"last point ({key} = {p.value:.6g})",
                         f"d = {pm(p.d, p.error.d)}, E = {pm(p.energy, p.error.energy)}"))
        for i, f in enumerate(self.folds):
            rows.append((f"fold {i + 1}", f"{key} = {pm(f.value, f.error.value)}, "
                                          f"d = {pm(f.d, f.error.d)}"))
        if self.contact is not None:
            rows.append(("contact", f"{len(self.contact.get('events', []))} event(s)"))
        rows.append(("stopped", self.stopped))
        return rows

    # ------------------------------------------------------------- output
    def summary(self) -> dict:
        """JSON-ready dict: points and folds keyed by the parameter's name."""
        key = self.param
        opts = self.options.to_dict() if hasattr(self.options, "to_dict") else dict(self.options or {})
        return _clean({"levels_n": [self.n] + [lv.n for lv in self.levels],
            "format": "casshell.branch", "version": FORMAT_VERSION,
            "scene": self.scene.name, **_source_key(self.scene, self.model), "model": self.model.name,
            "param": key,
            "params": dict(self.params), "derived": list(self.derived), "n": self.n,
            "method": self.method, "complete": self.complete,
            "points": [p.to_dict(key) for p in self.points],
            "folds": [f.to_dict(key) for f in self.folds], "stopped": self.stopped,
            "bifurcations": [b.to_dict(key) for b in self.bifurcations],
            "seconds": self.seconds, "versions": dict(self.versions), "options": opts,
            "nodes": None if self.nodes is None else np.asarray(self.nodes),
            **{k: (dict(v) if k != "contact" else {q: u for q, u in v.items() if q != "states"})
               for k, v in self.extras.items()}})

    def to_data(self, states: bool = False) -> dict:
        """The JSON-ready content of :meth:`save` (levels included)."""
        data = self.summary()
        if states:
            data["states"] = [[np.asarray(x), np.asarray(lam)] for x, lam in self.states]
            if self.contact is not None and "states" in self.contact:
                data["contact"] = dict(data["contact"], states=self.contact["states"])
        data["levels"] = [lv.to_data(states) for lv in self.levels]
        return _clean(data)

    def save(self, path: str | Path, states: bool = False, extra: dict | None = None) -> Path:
        """Write the branch as strict JSON, atomically; with ``states`` also every
        point's unknowns; ``extra``: more keys (ignored by :meth:`load`)."""
        data = self.to_data(states)
        data.update(_clean(extra or {}))
        return write_json(path, data)

    def to_dict(self) -> dict:
        """The content of :meth:`save` without states."""
        return self.to_data(False)

    @classmethod
    def from_dict(cls, data: dict, scene=None, model=None, source: str = "data") -> "Branch":
        return cls.from_data(data, scene, model, source)

    @classmethod
    def from_data(cls, data: dict, scene=None, model=None, source: str = "data") -> "Branch":
        with loading(source, "branch"):
            sc = scene_of(data["scene"], scene, data.get("scene_source"))
            key = data["param"]
            if key not in sc.names:
                raise ValueError(f"param {key!r} is not a parameter of scene {sc.name!r}")
            n = _int(data["n"], "n", 1)
            nodes = data.get("nodes")
            nodes = None if nodes is None else np.asarray([_num(v) for v in nodes], dtype=float)
            if nodes is not None and nodes.shape != (n + 1,):
                raise InputError(f"{source}: nodes has {nodes.size} values, the mesh n = {n} "
                                 f"needs {n + 1}")
            if nodes is not None and not np.all(np.diff(nodes) > 0):
                raise InputError(f"{source}: the nodes do not increase")
            if not isinstance(data["points"], list):
                raise TypeError("points must be a list")
            points = [BranchPoint.from_dict(p, key) for p in data["points"]]
            states = [_state(st, n) for st in data.get("states", [])]
            if states and len(states) != len(points):
                raise InputError(f"{source}: {len(states)} states for {len(points)} points")
            folds = [Fold.from_dict(f, key) for f in data.get("folds", [])]
            if any(not 0 < f.after < len(points) for f in folds):
                raise ValueError("a fold's 'after' is not the index of a point")
            bifs = [Bifurcation.from_dict(b, key) for b in data.get("bifurcations", [])]
            if any(not 0 < b.after < len(points) for b in bifs):
                raise ValueError("a bifurcation's 'after' is not the index of a point")
            derived = tuple(data.get("derived", ()))
            if any(k not in sc.names for k in derived):
                raise ValueError(f"derived {list(derived)} are not parameters of {sc.name!r}")
            md = model_of(data["model"], model, data.get("model_source"))
            return cls(scene=sc, model=md, param=key, params=_params(data["params"], sc), n=n,
                       method=str(data.get("method", "arclength")), points=points,
                       folds=folds, bifurcations=bifs, stopped=str(data.get("stopped", "")),
                       seconds=_num(data.get("seconds", 0.0)),
                       complete=bool(data.get("complete", True)),
                       states=states, nodes=nodes, versions=dict(data.get("versions", {})),
                       options=TraceOptions.from_dict(data.get("options") or {}),
                       derived=derived,
                       extras={k: data[k] for k in EXTRAS if data.get(k) is not None},
                       levels=[cls.from_data(lv, sc, md, source) for lv in data.get("levels", [])])


def _state(st, n: int) -> tuple[np.ndarray, np.ndarray]:
    """One saved state (x, lam) of a branch on n intervals, its sizes checked."""
    layout = Layout(n)
    x, lam = st
    x = np.asarray([_num(v) for v in x], dtype=float)
    lam = np.asarray([_num(v) for v in lam], dtype=float)
    if x.shape != (layout.nx,) or lam.shape != (layout.m,):
        raise ValueError(f"a state has {x.size} unknowns and {lam.size} multipliers; the mesh "
                         f"n = {n} needs {layout.nx} and {layout.m}")
    return x, lam
