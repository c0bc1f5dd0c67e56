"""Solution branches: points, folds, coexisting equilibria, the lowest-energy path.

A :class:`Branch` is what a trace returns: every point of a solution curve in
(parameter, state) space with its energy, ``d``, stability and cost, the folds
located on it, and (in memory, and on disk when asked) the full states so that
equilibria between points can be computed exactly.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["BranchPoint", "Fold", "Branch", "Maxwell"]


@dataclass
class BranchPoint:
    """One equilibrium on a branch.  ``value`` is the continued parameter;
    ``n_negative`` the number of negative eigenvalues of the reduced Hessian (0:
    stable, -1: undetermined), ``min_eig`` its eigenvalue of smallest magnitude;
    ``dvalue`` the parameter component of the unit tangent (its sign changes at folds)."""

    value: float
    energy: float
    energy_split: dict
    d: float
    converged: bool
    iterations: int
    seconds: float
    n_negative: int
    min_eig: float
    dvalue: float = math.nan
    residual: float = math.nan
    self_intersects: bool = False
    interpenetrates: bool = False
    min_gap: float = math.nan

    @property
    def stable(self) -> bool:
        return self.n_negative == 0


@dataclass
class Fold:
    """A fold (limit point) located on a branch: the parameter turns back here."""

    value: float
    d: float
    energy: float
    after: int  # index of the branch point just after the fold
    n_negative: tuple = (-1, -1)  # stability on either side


@dataclass
class Maxwell:
    """Parameter value where the lowest-energy equilibrium switches between branches."""

    value: float
    energy: float
    d_from: float
    d_to: float


@dataclass
class Branch:
    """A traced solution curve (see module docstring)."""

    scene: str
    model: str
    param: str
    params: dict
    n: int
    method: str
    points: list = field(default_factory=list)
    folds: list = field(default_factory=list)
    stopped: str = ""
    seconds: float = 0.0
    states: list = field(default_factory=list, repr=False)  # (x, lam) per point
    nodes: np.ndarray | None = field(default=None, repr=False)
    versions: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    # ------------------------------------------------------------- access
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.points])

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in self.points], dtype=float)

    def segments(self) -> list[tuple[int, int]]:
        """Index ranges [i, j] of the pieces between folds (monotone in the parameter)."""
        cuts = [0] + [f.after for f in self.folds] + [len(self.points)]
        return [(a, b - 1) for a, b in zip(cuts[:-1], cuts[1:]) if b - 1 > a]

    def is_multivalued(self) -> bool:
        return len(self.folds) > 0

    # ------------------------------------------------------------- output
    def summary(self) -> dict:
        """JSON-ready dict: points, folds (the parameter's name as key)."""
        key = self.param
        pts = [{key: p.value, "d": p.d, "energy": p.energy, "energy_split": p.energy_split,
                "stable": p.stable, "n_negative": p.n_negative, "min_eig": p.min_eig,
                "self_intersects": p.self_intersects, "interpenetrates": p.interpenetrates,
                "converged": p.converged, "iterations": p.iterations, "seconds": p.seconds}
               for p in self.points]
        folds = [{key: f.value, "d": f.d, "energy": f.energy, "n_negative": list(f.n_negative)}
                 for f in self.folds]
        return {"scene": self.scene, "model": self.model, "param": self.param,
                "params": dict(self.params), "n": self.n, "method": self.method,
                "points": pts, "folds": folds, "stopped": self.stopped,
                "seconds": self.seconds, "versions": dict(self.versions),
                "options": dict(self.options)}

    def save(self, path: str | Path, states: bool = False) -> Path:
        """Write the branch as JSON; with ``states`` also every point's unknowns."""
        data = {
            "scene": self.scene, "model": self.model, "param": self.param,
            "params": self.params, "n": self.n, "method": self.method,
            "points": [asdict(p) for p in self.points],
            "folds": [asdict(f) for f in self.folds], "stopped": self.stopped,
            "seconds": self.seconds, "versions": self.versions, "options": self.options,
            "nodes": None if self.nodes is None else np.asarray(self.nodes).tolist(),
        }
        if states:
            data["states"] = [[np.asarray(x).tolist(), np.asarray(l).tolist()] for x, l in self.states]
        path = Path(path)
        path.write_text(json.dumps(data, allow_nan=True))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Branch":
        data = json.loads(Path(path).read_text())
        pts = [BranchPoint(**p) for p in data.pop("points")]
        folds = [Fold(**{**f, "n_negative": tuple(f["n_negative"])}) for f in data.pop("folds")]
        states = [(np.asarray(x), np.asarray(l)) for x, l in data.pop("states", [])]
        nodes = data.pop("nodes")
        return cls(**data, points=pts, folds=folds, states=states,
                   nodes=None if nodes is None else np.asarray(nodes))
