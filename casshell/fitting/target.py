"""Measured midlines: the points a fit is asked to match.

A target is a list of points (r, z) of a meridional section's midline, in units of the
undeformed radius, in any order and spacing, optionally with a weight per point (1 /
its uncertainty, relative).  :func:`read_target` accepts

* an (m, 2) or (m, 3) array, or a mapping with ``r``, ``z`` (and ``weight``) lists;
* a CSV file of two or three columns (r, z[, weight]) with a header line or without;
* a JSON file: ``{"r": [...], "z": [...], "weight": [...]}``, a list of [r, z(, w)]
  pairs, or a saved casshell Solution (its nodes);
* a :class:`~casshell.results.Solution` (its nodes).

Points on the other half of the section (r < 0) are mirrored (``half="auto"``: all
points taken as |r|; ``"right"``/``"left"``: only those with r >= 0 / r <= 0, the
others refused).  Bad targets get one :class:`~casshell.errors.InputError` that says
what is wrong.
"""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..results import Solution

__all__ = ["Target", "read_target", "HALVES"]

HALVES = ("auto", "right", "left")
_FAR = 10.0  # points farther than this (undeformed radii) from the axis origin are refused


@dataclass
class Target:
    """Points (m x 2: r >= 0, z) with weights (m,), and where they came from."""

    points: np.ndarray
    weights: np.ndarray
    source: str = "array"
    weighted: bool = False  # the weights were given (else all 1)

    def __len__(self) -> int:
        return len(self.points)

    def to_dict(self) -> dict:
        return {"r": self.points[:, 0].tolist(), "z": self.points[:, 1].tolist(),
                "weight": self.weights.tolist(), "source": self.source,
                "weighted": self.weighted}


def _from_rows(rows, source: str) -> np.ndarray:
    try:
        a = np.array([[float(v) for v in row] for row in rows], dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"target {source}: every point needs 2 or 3 numbers (r, z[, weight]): "
                         f"{exc}") from None
    return a


def _csv(text: str, source: str) -> np.ndarray:
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"target {source}: no rows")

    def numeric(row):
        try:
            [float(c) for c in row]
            return True
        except ValueError:
            return False
    if not numeric(rows[0]):  # a header
        rows = rows[1:]
    if not rows:
        raise InputError(f"target {source}: a header but no numbers")
    bad = [i for i, r in enumerate(rows) if not numeric(r)]
    if bad:
        raise InputError(f"target {source}: row {bad[0] + 2} is not numbers: {rows[bad[0]]}")
    return _from_rows([[c for c in r if c.strip()] for r in rows], source)


def _json(data, source: str) -> np.ndarray:
    if isinstance(data, dict) and data.get("format") == "casshell.solution":
        return np.column_stack([data["rt"], data["zt"]])
    if isinstance(data, dict):
        if "r" not in data or "z" not in data:
            raise InputError(f"target {source}: a JSON object needs lists 'r' and 'z'")
        cols = [data["r"], data["z"]] + ([data["weight"]] if "weight" in data else [])
        if len({len(c) for c in cols if isinstance(c, list)}) != 1 or \
                not all(isinstance(c, list) for c in cols):
            raise InputError(f"target {source}: 'r', 'z' (and 'weight') must be lists of one length")
        return _from_rows(list(zip(*cols)), source)
    if isinstance(data, list):
        return _from_rows(data, source)
    raise InputError(f"target {source}: JSON must be an object with r, z or a list of points")


def read_target(target, half: str = "auto", weights=None) -> Target:
    """The :class:`Target` of ``target`` (module docstring); ``half``: ``"auto"``,
    ``"right"`` or ``"left"`` (module docstring); ``weights`` (m,) override the file's."""
    if half not in HALVES:
        raise InputError(f"half must be one of {', '.join(HALVES)}, not {half!r}")
    source = "array"
    if isinstance(target, Target):
        a = np.column_stack([target.points, target.weights]) if target.weighted else target.points
        source = target.source
    elif isinstance(target, Solution):
        a, source = np.column_stack([target.rt, target.zt]), "a casshell Solution"
    elif isinstance(target, (str, Path)):
        path = Path(target)
        source = str(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise InputError(f"cannot read target {path}: {exc.strerror or exc}") from None
        if path.suffix.lower() == ".json" or text.lstrip()[:1] in "[{":
            try:
                data = json.loads(text)
            except ValueError as exc:
                raise InputError(f"target {path}: not valid JSON: {exc}") from None
            a = _json(data, source)
        else:
            a = _csv(text, source)
    elif isinstance(target, dict):
        a = _json(target, "mapping")
    else:
        try:
            a = np.asarray(target, dtype=float)
        except (TypeError, ValueError):
            raise InputError("target must be points (m x 2 or m x 3), a file or a Solution") from None
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise InputError(f"target {source}: points must be m x 2 (r, z) or m x 3 (r, z, weight), "
                         f"not shape {a.shape}")
    if not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
        raise InputError(f"target {source}: point {i} is not finite: {a[i].tolist()}")
    pts = a[:, :2].copy()
    w = a[:, 2].copy() if a.shape[1] == 3 else np.ones(len(a))
    weighted = a.shape[1] == 3
    if weights is not None:
        w = np.asarray(weights, dtype=float).ravel()
        weighted = True
        if w.shape != (len(pts),):
            raise InputError(f"weights must be one per point ({len(pts)}), not {w.shape}")
    if np.any(~np.isfinite(w)) or np.any(w <= 0):
        raise InputError(f"target {source}: weights must be finite and > 0")
    if half == "right" and np.any(pts[:, 0] < 0):
        raise InputError(f"target {source}: half='right' but {int(np.sum(pts[:, 0] < 0))} "
                         "point(s) have r < 0")
    if half == "left" and np.any(pts[:, 0] > 0):
        raise InputError(f"target {source}: half='left' but {int(np.sum(pts[:, 0] > 0))} "
                         "point(s) have r > 0")
    pts[:, 0] = np.abs(pts[:, 0])
    far = np.hypot(pts[:, 0], pts[:, 1]) > _FAR
    if np.any(far):
        raise InputError(f"target {source}: {int(far.sum())} point(s) lie more than {_FAR:g} "
                         "undeformed radii from the origin: the target must be in units of the "
                         "undeformed radius (fit a scale factor for an uncertain one)")
    if len(np.unique(np.round(pts, 12), axis=0)) < 3:
        raise InputError(f"target {source}: fewer than 3 distinct points")
    return Target(pts, w, source, weighted)


def enough_points(target: Target, unknowns: int) -> None:
    """InputError unless there are more points than fitted unknowns."""
    if len(target) <= unknowns:
        raise InputError(f"the target has {len(target)} point(s) for {unknowns} fitted unknowns "
                         "(the free parameters and the offset, and the scale if fitted): it "
                         "needs more points than unknowns")


def finite_number(value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, not {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, not {value!r}")
    return v
