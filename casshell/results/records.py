"""The records every result shares: the solver's :class:`Status`, the
:class:`ErrorEstimate` of estimated numbers, the equilibrium fields of :class:`Result`."""
from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass, field, fields

from .jsonio import _int, _num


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
    estimate of the extrapolated value's error), ``"contact-3"`` (a solve with contact:
    the value on n, its error bar the larger of the differences n against n/2 and n/2
    against n/4, no order assumed), ``"contact-2"`` (the same from n/2 alone; a trace
    with contact on two meshes) or
    ``"none"`` (one mesh, or nested
    solves on different equilibria: no error bar, NaN).  Of the analyses:
    ``"against-best"`` (an energy on another discretisation: its difference from the
    best estimate plus that estimate's bar), ``"bracket"`` (a crossing interpolated
    between two computed points: the bracket's width), ``"bisection"`` (a value located
    by bisection: half the final bracket), ``"halving"`` (the 3D body: the changes when
    its mesh is halved along and across the shell, added; an estimate) and ``"sum"``
    (a difference of two results: their error bars added).  ``energy_mesh``, ``d_mesh``:
    the estimated errors of the plain second-order values on the finest mesh,
    ``|X_n - X_{n/2}| / 3``.  ``levels``: ``(n, energy, d)`` of each nested solve,
    finest first.  ``shape_gap``: the largest tangent-angle difference between the
    nested solutions (small: one equilibrium).  For a point of a traced branch or a
    fold, ``value`` is the error bar of the continued parameter's value where the
    nested solves were parametrised by d (near folds) and the value was extrapolated;
    ``value2``, that of a second parameter (a fold curve's point, a cusp, the critical
    width: ``value`` is k there, ``value2`` w)."""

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
    value2: float = math.nan  # error bar of a second parameter's value (fold curves)

    def get(self, key: str, default=None):
        """The error bar ``key`` as an older dict of error bars gave it: None (or
        ``default``) where there is none (NaN)."""
        v = getattr(self, key) if key in _NAMES else None
        if isinstance(v, float) and not math.isfinite(v):
            return default
        return default if v is None else v

    def __getitem__(self, key: str):
        """An error bar by name, as an older dict of error bars held it (NaN: none)."""
        if key not in _NAMES:
            raise KeyError(key)
        return getattr(self, key)

    @classmethod
    def bars(cls, method: str = "none", **values) -> "ErrorEstimate":
        """Error bars from numbers that may be None (none: NaN)."""
        return cls(method=str(method), **{k: math.nan if v is None else float(v)
                                          for k, v in values.items()})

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
                v = _int(v, "order")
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



_NAMES = frozenset(f.name for f in fields(ErrorEstimate))
