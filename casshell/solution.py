"""The result of one equilibrium solve: shape, strains, energy, d, error and cost.

A :class:`Solution` is a plain dataclass of numbers and arrays.  It saves to and
loads from JSON losslessly (floats are written with ``repr`` precision), and its
``summary()`` is a small JSON-ready dict for the command line and reports.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

__all__ = ["Solution", "versions"]

_ARRAYS = ("s", "rt", "zt", "psit", "sm", "fs", "es", "ephi", "Ks", "Kphi", "eta")


def versions() -> dict[str, str]:
    """Versions of casshell and of the numerical stack that produced a result."""
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> tuple:
    import casadi

    from . import __version__

    return tuple({"casshell": __version__, "casadi": casadi.__version__,
                  "ipopt": _ipopt_version(), "numpy": np.__version__}.items())


def _ipopt_version() -> str:
    """IPOPT's version, read from the shared library CasADi ships (libipopt.so.X.Y.Z)."""
    from pathlib import Path

    import casadi

    for lib in sorted(Path(casadi.__file__).parent.glob("libipopt*.so.*.*.*")):
        return lib.name.split(".so.")[-1]
    for lib in sorted(Path(casadi.__file__).parent.glob("libipopt*.dylib")):
        return lib.stem.replace("libipopt.", "")
    return "unknown"


@dataclass
class Solution:
    """An equilibrium of a scene under an energy model.

    Nodal arrays (``s`` undeformed arclength of the nodes): ``rt, zt, psit``.
    Midpoint arrays (``sm``): ``fs`` and the strains ``es, ephi, Ks, Kphi`` and
    ``eta`` (eq:EsEphi, eq:KsKphi, eq:eta).  ``energy`` is E of eq:E2 (C = 1) and
    ``energy_split`` its stretching/coupling/bending parts; ``d`` the displacement of
    the ``s = 0`` end with the ``s = L`` end held (MODEL.md section 4).
    ``error_estimate`` gives the estimated absolute error of ``energy`` and ``d``
    (``method`` says how), ``converged``/``status``/``iterations`` the solver outcome
    and ``solve_seconds`` the wall time of all solves that produced this result;
    ``stationarity`` is casshell's own relative KKT residual of the discrete problem;
    ``self_intersects``/``interpenetrates``/``min_gap`` the contact check of the shape
    (:mod:`casshell.geometry`; the model has no contact, MODEL.md section 6).
    """

    scene: str
    model: str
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
    energy: float
    energy_split: dict
    d: float
    converged: bool
    status: str
    iterations: int
    solve_seconds: float
    error_estimate: dict = field(default_factory=dict)
    mesh: str = "adapted"
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    message: str = ""
    stationarity: float = float("nan")
    self_intersects: bool = False
    interpenetrates: bool = False
    min_gap: float = float("nan")

    # -------------------------------------------------------------- summaries
    def summary(self) -> dict:
        """The scalar results as a JSON-ready dict."""
        return {
            "scene": self.scene, "model": self.model, "params": dict(self.params),
            "n": self.n, "mesh": self.mesh, "energy": self.energy,
            "energy_split": dict(self.energy_split), "d": self.d,
            "converged": self.converged, "status": self.status,
            "iterations": self.iterations, "solve_seconds": self.solve_seconds,
            "error_estimate": dict(self.error_estimate),
            "max_abs_eta": float(np.max(np.abs(self.eta))) if len(self.eta) else 0.0,
            "stationarity": self.stationarity,
            "self_intersects": self.self_intersects, "interpenetrates": self.interpenetrates,
            "min_gap": self.min_gap,
            "message": self.message, "options": dict(self.options),
            "versions": dict(self.versions),
        }

    def to_dict(self) -> dict:
        out = asdict(self)
        for k in _ARRAYS:
            out[k] = np.asarray(getattr(self, k)).tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "Solution":
        kw = {f.name: data[f.name] for f in fields(cls) if f.name in data}
        for k in _ARRAYS:
            kw[k] = np.asarray(kw[k], dtype=float)
        return cls(**kw)

    def save(self, path: str | Path) -> Path:
        """Write the whole solution as JSON (arrays as lists, full float precision)."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), allow_nan=True))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Solution":
        return cls.from_dict(json.loads(Path(path).read_text()))

    def __repr__(self) -> str:
        err = self.error_estimate
        return (f"Solution({self.scene}, {self.model}, n={self.n}, E={self.energy:.10g}"
                f" ± {err.get('energy', math.nan):.1e}, d={self.d:.10g}"
                f" ± {err.get('d', math.nan):.1e}, converged={self.converged},"
                f" {self.solve_seconds * 1e3:.1f} ms)")
