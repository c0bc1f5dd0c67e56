"""The results of the two-parameter analyses: fold curves and their cusps
(:mod:`casshell.continuation.foldcurve`), cusp curves and Maxwell curves
(:mod:`casshell.continuation.maxwell`), each a :class:`~casshell.results.ResultBase`
(saved and loaded as ``casshell.foldcurve``, ``casshell.cuspcurve`` and
``casshell.maxwellcurve`` files).  Error bars are
:class:`~casshell.results.ErrorEstimate`: ``value`` that of the first parameter (k),
``value2`` of the second (w).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..results import ErrorEstimate, ResultBase, _int, _num
from ..results.fields import Codec, integer, optional, parameter, record, records

_SECANT_ITER = 30  # most secant steps of a search

__all__ = ["FoldCurvePoint", "Cusp", "FoldCurve", "CuspCurve", "MaxwellCurvePoint",
           "MaxwellCurve"]


def _dicts(v, kw, name) -> list[dict]:
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise TypeError(f"{name} must be a list of objects")
    return [dict(e) for e in v]


#: the codecs the curves share: the varied parameters, the levels, how the ends ended
_ENDS = Codec(lambda v, r: [dict(e) for e in v], _dicts)
_CURVE = {"param": parameter(), "param2": parameter(), "param3": parameter(),
          "levels": integer(1), "ends": _ENDS}


@dataclass
class FoldCurvePoint:
    """A point of a fold curve: ``d`` (the parametrisation), ``value`` (param, k),
    ``value2`` (param2, w), ``energy``: best estimates, errors in ``error`` (keys
    value, value2, energy, d), the finest mesh's in ``*_mesh``."""

    d: float
    value: float
    value2: float
    energy: float
    error: ErrorEstimate = field(default_factory=ErrorEstimate)
    value_mesh: float = math.nan
    value2_mesh: float = math.nan
    piece: int = 0

    def to_dict(self, param: str, param2: str) -> dict:
        e = self.error
        return {"d": self.d, param: self.value, param2: self.value2, "energy": self.energy,
                "error": {param: e.value, param2: e.value2, "energy": e.energy, "d": e.d,
                          "method": e.method},
                f"{param}_mesh": self.value_mesh, f"{param2}_mesh": self.value2_mesh,
                "piece": self.piece}

    @classmethod
    def from_dict(cls, data: dict, param: str, param2: str):
        e = data.get("error") or {}
        return cls(d=_num(data["d"]), value=_num(data[param]), value2=_num(data[param2]),
                   energy=_num(data["energy"]),
                   error=ErrorEstimate.bars(str(e.get("method", "none")), value=_num(e.get(param)),
                                            value2=_num(e.get(param2)),
                                            energy=_num(e.get("energy")), d=_num(e.get("d"))),
                   value_mesh=_num(data.get(f"{param}_mesh")),
                   value2_mesh=_num(data.get(f"{param2}_mesh")),
                   piece=_int(data.get("piece", 0), "piece", 0))


@dataclass
class Cusp(FoldCurvePoint):
    """The cusp of a fold curve (where its two folds meet): the extremum of param2."""


@dataclass(eq=False)
class FoldCurve(ResultBase):
    """The fold curves of ``scene``/``model`` in (param, param2): ``points`` by piece
    (``FoldCurvePoint.piece``; piece 0 runs through the cusp) and by arclength, the cusp
    (None if piece 0 has no extremum inside its range), and ``ends``: how each piece's
    two ends ended (dicts of piece, reason, d, value, value2; reasons of
    :func:`_walk`).  ``options``: the call's (through, lo, hi, step, stop, others)."""

    kind = "foldcurve"
    version = 1
    codecs = {**_CURVE, "points": records(FoldCurvePoint, "param", "param2"),
              "cusp": optional(record(Cusp, "param", "param2"))}

    scene: object
    model: object
    param: str
    param2: str
    params: dict
    n: int
    points: list
    cusp: Cusp | None
    seconds: float = 0.0
    levels: int = 1
    ends: list = field(default_factory=list)
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    def column(self, name: str, piece: int | None = None) -> np.ndarray:
        """A field of the points (of one piece if given)."""
        return np.array([getattr(p, name) for p in self.points
                         if piece is None or p.piece == piece], dtype=float)

    @property
    def pieces(self) -> int:
        return 1 + max((p.piece for p in self.points), default=-1)

    def folds_at(self, v2: float) -> list[tuple[float, float]]:
        """(d, param) of the folds at param2 = v2 on the finest mesh, solved exactly on
        the curve (the secant method in d between the computed points that bracket v2;
        only for a curve computed in this process)."""
        fine, fam = getattr(self, "_fine", None), getattr(self, "_family", None)
        _fold_at = getattr(self, "_fold_at", None)  # (fold_curve's solver, set with them)
        if fine is None or _fold_at is None:
            raise InputError("exact folds need the fold curve computed in this process")
        out = []

        def on(p):  # a computed point at v2 (a piece's end at lo or hi)
            return abs(p.v2 - v2) <= 1e-10 * (1 + abs(v2))

        def add(p):
            if not any(abs(p.d - d) < 1e-9 and abs(p.k - k) < 1e-9 for d, k in out):
                out.append((p.d, p.k))

        for piece in fine:
            for p in piece:
                if on(p):
                    add(p)
            for a, b in zip(piece[:-1], piece[1:]):
                if (a.v2 - v2) * (b.v2 - v2) > 0 or a.v2 == b.v2 or on(a) or on(b):
                    continue
                coord = a.coord if a.coord == b.coord else "d"
                pa, pb = a, b
                for _ in range(_SECANT_ITER):
                    if pb.v2 == pa.v2:
                        break
                    c = pb.at(coord) - (pb.v2 - v2) * (pb.at(coord) - pa.at(coord)) / (pb.v2 - pa.v2)
                    pc = _fold_at(fam, c, pb.v2, pb.v2 + 1e-5, pb, coord=coord)
                    if pc is None:
                        break
                    pa, pb = pb, pc
                    if abs(pb.v2 - v2) <= 1e-13 or abs(pb.at(coord) - pa.at(coord)) <= 1e-14:
                        break
                if on(pb):
                    add(pb)
        return out

    summary = ResultBase.to_dict


#: a cusp curve's file holds the values of param3 in its rows of cusps
_VALUES = Codec(None, lambda v, kw, name: [_num(r[kw["param3"]]) for r in _dicts(v, kw, name)],
                key="cusps")
_CUSPS = Codec(lambda v, r: [{r.param3: x, **({} if c is None else c.to_dict(r.param, r.param2))}
                             for x, c in zip(r.values, v)],
               lambda v, kw, name: [Cusp.from_dict(row, kw["param"], kw["param2"]) if "d" in row
                                    else None for row in _dicts(v, kw, name)])


@dataclass(eq=False)
class CuspCurve(ResultBase):
    """The cusp of the fold curves in (param, param2) as a third parameter ``param3``
    varies: ``values`` of param3 and their :class:`Cusp` (None where it was not found;
    ``ends`` says why the continuation stopped on each side).  ``options``: the call's
    (through, delta)."""

    kind = "cuspcurve"
    version = 1
    codecs = {**_CURVE, "values": _VALUES, "cusps": _CUSPS}

    scene: object
    model: object
    param: str
    param2: str
    param3: str
    params: dict
    n: int
    values: list
    cusps: list
    levels: int = 1
    seconds: float = 0.0
    ends: list = field(default_factory=list)
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.array([math.nan if c is None else getattr(c, name) for c in self.cusps])

    summary = ResultBase.to_dict


@dataclass
class MaxwellCurvePoint:
    """A point of a Maxwell curve: ``value`` (param, k) at ``value2`` (param2, w), the
    common ``energy``, the d of the two equilibria (``d_low`` < ``d_high``): best
    estimates, errors in ``error`` (value, energy), the finest mesh's value in
    ``value_mesh``."""

    value: float
    value2: float
    energy: float
    d_low: float
    d_high: float
    error: ErrorEstimate = field(default_factory=ErrorEstimate)
    value_mesh: float = math.nan

    def to_dict(self, param: str, param2: str) -> dict:
        return {param: self.value, param2: self.value2, "energy": self.energy,
                "d_low": self.d_low, "d_high": self.d_high,
                "error": {param: self.error.value, "energy": self.error.energy,
                          "method": self.error.method},
                f"{param}_mesh": self.value_mesh}

    @classmethod
    def from_dict(cls, data: dict, param: str, param2: str) -> "MaxwellCurvePoint":
        e = data.get("error") or {}
        return cls(_num(data[param]), _num(data[param2]), _num(data["energy"]),
                   _num(data["d_low"]), _num(data["d_high"]),
                   ErrorEstimate.bars(str(e.get("method", "none")), value=_num(e.get(param)),
                                      energy=_num(e.get("energy"))),
                   _num(data.get(f"{param}_mesh")))


@dataclass(eq=False)
class MaxwellCurve(ResultBase):
    """The Maxwell curve of ``scene``/``model`` in (param, param2), its points ordered by
    param2, and how its two ends ended (``ends``: dicts of side, reason, value2).
    ``options``: the call's (through, lo, hi, step, stop, merge)."""

    kind = "maxwellcurve"
    version = 1
    codecs = {**_CURVE, "points": records(MaxwellCurvePoint, "param", "param2")}

    scene: object
    model: object
    param: str
    param2: str
    params: dict
    n: int
    points: list
    levels: int = 1
    seconds: float = 0.0
    ends: list = field(default_factory=list)
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in self.points], dtype=float)

    summary = ResultBase.to_dict
