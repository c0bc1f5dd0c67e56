"""The result of a fit (:func:`casshell.fit`): every local optimum found, best first, each
with its parameters' best estimates and error bars, and a comparison of theories.
Saved and loaded as ``casshell.fit`` and ``casshell.fitcomparison`` files."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from ..problem.models import get_model
from ..results import ResultBase
from ..results.fields import Codec, records

__all__ = ["FitOptimum", "FitResult", "FitComparison"]


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class FitOptimum:
    """One local optimum of the misfit.

    ``values``: the free parameters' best estimates (extrapolated over the nested
    meshes n, n/2, n/4), ``error``: their discretisation error bars, ``values_mesh``:
    on the finest mesh; ``std``, ``intervals`` (95 %; None where the data do not
    determine the parameter) and ``correlation`` (over ``names``: the free parameters,
    then ``z0`` and ``scale`` if fitted) from the Gauss-Newton covariance at the finest
    mesh's optimum; ``undetermined``: the combinations of unknowns the data cannot fix;
    ``nuisance``: the offset z0 (and scale) fitted; ``rms`` of the weighted residuals,
    ``noise`` estimated from them (None with absolute weights; with them ``p_value``,
    the chi^2 test of the residual against the given noise), ``aic``, ``bic``;
    the equilibrium: ``d``, ``energy`` (best estimates) and their errors, the finest
    mesh's (``*_mesh``), whether it passes through the sheet itself (``interpenetrates``,
    ``min_gap``: the fit is contact-free, as the paper's equilibria), ``n_negative``
    (0: stable), ``lowest`` (None: not examined; False: another equilibrium at the
    fitted parameters has a lower energy, listed in ``lower``); ``start``: where this
    fit started; the cost (``solves``, ``iterations``, ``seconds``); ``curve``: the
    fitted midline (``r``, ``z`` at the nodes, in the target's units) and the
    residuals (``distance`` per target point, ``s`` of its foot)."""

    values: dict
    error: dict
    values_mesh: dict
    std: dict
    intervals: dict
    correlation: list
    names: list
    singular_values: list
    undetermined: list
    nuisance: dict
    rms: float
    noise: float
    rss: float
    p_value: float
    dof: int
    aic: float
    bic: float
    d: float
    energy: float
    d_error: float
    energy_error: float
    d_mesh: float
    energy_mesh: float
    interpenetrates: bool
    min_gap: float
    n_negative: int
    lowest: bool | None
    lower: list
    start: dict
    solves: int
    iterations: int
    seconds: float
    stopped: str
    curve: dict

    @property
    def stable(self) -> bool:
        return self.n_negative == 0

    def to_dict(self) -> dict:
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> "FitOptimum":
        kw = {}
        for f in fields(cls):
            v = data[f.name]
            kw[f.name] = math.nan if v is None and f.type == "float" else v
        return cls(**kw)

    def line(self) -> str:
        """One line: the parameters with their intervals, the residual, the equilibrium."""
        vals = ", ".join(
            f"{k} = {v:.6g}" + (f" [{self.intervals[k][0]:.6g}, {self.intervals[k][1]:.6g}]"
                                if self.intervals.get(k) else " (not determined)")
            for k, v in self.values.items())
        eq = ("stable" if self.stable else f"unstable ({self.n_negative} negative)")
        if math.isfinite(self.p_value) and self.p_value < 1e-3:
            eq += f"; misfit beyond the given noise (chi^2 p = {self.p_value:.1e})"
        if self.interpenetrates:
            eq += f", passes through the sheet (gap {self.min_gap:.3g})"
        if self.lowest is False:
            eq += ", not the lowest in energy"
        elif self.lowest:
            eq += ", the lowest in energy"
        rms = f"rms {self.rms:.3g}" if math.isfinite(self.noise) else \
            f"rms {self.rms:.3g} sigma"  # (weighted by the given 1/sigma)
        return f"{vals}; {rms}; d = {self.d:.6g}, {eq}"


@dataclass(kw_only=True, eq=False)
class FitResult(ResultBase):
    """A fit of one model's equilibria to a target: ``optima`` best first (the lowest
    misfit; distinct local optima from the starts), ``target`` (r, z, weight,
    source), ``free`` the fitted parameters, ``params`` the others (held)."""

    kind = "fit"
    version = 1
    codecs = {"optima": records(FitOptimum)}

    scene: object
    model: object
    params: dict
    n: int
    free: tuple
    target: dict
    optima: list
    seconds: float = 0.0
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)

    @property
    def best(self) -> FitOptimum:
        return self.optima[0]

    def summary(self) -> dict:
        return {"model": self.model.name, "free": list(self.free),
                "optima": [o.to_dict() for o in self.optima], "seconds": self.seconds}


def _fits_write(v, r):
    return [f.to_dict() for f in v]


def _fits_read(v, kw, name):
    return [FitResult.from_dict(d, kw["scene"], get_model(d["model"])) for d in v]


@dataclass(kw_only=True, eq=False)
class FitComparison(ResultBase):
    """Fits of several models to one target and their comparison (``table``: per model
    the best optimum's rms, AIC, BIC and its parameters; ``better``: the model of the
    lowest AIC)."""

    kind = "fitcomparison"
    version = 1
    codecs = {"fits": Codec(_fits_write, _fits_read)}

    scene: object
    model: object
    params: dict
    n: int
    fits: list
    seconds: float = 0.0
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)

    @property
    def table(self) -> list[dict]:
        """Per model: rms, AIC, BIC (and their differences from the lowest), the rms
        over the noise of the best model (estimated from its residual, or the given
        one: a value well above 1 is a residual above the noise), the chi^2 p-value
        with a given noise, the parameters."""
        rows = []
        for f in self.fits:
            b = f.best
            rows.append({"model": f.model.name, "rms": b.rms, "aic": b.aic, "bic": b.bic,
                         "unknowns": len(b.names), "values": b.values, "p_value": b.p_value})
        best = min(rows, key=lambda r: r["aic"])
        noise = next(f.best.noise for f in self.fits if f.model.name == best["model"])
        noise = 1.0 if not math.isfinite(noise) else noise  # (absolute weights: rms is
        for r in rows:                                     #  already in units of sigma)
            r["delta_aic"] = r["aic"] - best["aic"]
            r["delta_bic"] = r["bic"] - min(q["bic"] for q in rows)
            r["rms_over_noise"] = r["rms"] / noise if noise > 0 else math.inf
        return rows

    @property
    def better(self) -> str:
        return min(self.table, key=lambda r: r["aic"])["model"]

    def summary(self) -> dict:
        return {"table": self.table, "better": self.better,
                "fits": [f.summary() for f in self.fits], "seconds": self.seconds}
