"""Extrapolation of second-order results from nested meshes, and their error bars.

The box scheme is second order with an error expansion in even powers of the spacing
(smooth meshes, graded at the poles), so from results ``X_n``, ``X_{n/2}``, ``X_{n/4}``
on nested meshes:

* Richardson (two levels): ``R2 = X_n + (X_n - X_{n/2}) / 3`` removes the h^2 term;
  ``|X_n - X_{n/2}| / 3`` estimates the error of ``X_n`` and bounds that of ``R2``;
* Romberg (three levels): ``R3 = R2 + (R2 - R2c) / 15`` (``R2c`` from n/2 and n/4)
  removes the h^4 term too; ``|R3 - R2|`` (the two-level value's error) is its
  conservative error bar.

The nested solves must be the same equilibrium: their tangent angles at the common
nodes differ by O(h^2); a difference above ``SAME_BRANCH_TOL`` means two branches, and
then there is no extrapolation and no error bar.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..results import ErrorEstimate

__all__ = ["richardson", "romberg", "Level", "estimate", "best_value", "extrapolate", "ORDER", "SAME_BRANCH_TOL"]

ORDER = 2  # formal order of the box scheme
SAME_BRANCH_TOL = 0.05  # max tangent-angle difference (rad) of nested solves of one equilibrium


def richardson(fine: float, coarse: float) -> float:
    """Two-level extrapolation of a second-order value from n and n/2 intervals."""
    return fine + (fine - coarse) / (2**ORDER - 1)


def romberg(fine: float, coarse: float, quarter: float) -> float:
    """Three-level extrapolation from n, n/2 and n/4 intervals (h^2 and h^4 removed)."""
    r2, r2c = richardson(fine, coarse), richardson(coarse, quarter)
    return r2 + (r2 - r2c) / (2**(2 * ORDER) - 1)


@dataclass(frozen=True)
class Level:
    """One nested solve: mesh size, energy, d, the nodal tangent angles and, for a
    point of a branch or a fold, the continued parameter's value (None: fixed)."""

    n: int
    energy: float
    d: float
    psit: np.ndarray
    value: float | None = None


def _gap(fine: Level, coarse: Level) -> float:
    return float(np.max(np.abs(fine.psit[::2] - coarse.psit)))


def estimate(fine: Level, coarse: Level | None = None,
             quarter: Level | None = None) -> tuple[float, float, ErrorEstimate, str]:
    """(best energy, best d, error estimate, message) from the nested levels (the best
    parameter value, for levels that carry one: :func:`best_value`).

    ``coarse`` None: one level (no error bar).  ``quarter`` None or on another
    equilibrium: two levels.  The message says why there is no error bar, if so."""
    if coarse is None:
        return fine.energy, fine.d, ErrorEstimate(levels=((fine.n, fine.energy, fine.d),)), ""
    gap = _gap(fine, coarse)
    levels = ((fine.n, fine.energy, fine.d), (coarse.n, coarse.energy, coarse.d))
    if not gap <= SAME_BRANCH_TOL:
        msg = (f"the coarse solve (n={coarse.n}) found another equilibrium (tangent angles "
               f"differ by up to {gap:.2g} rad): no error estimate; refine the mesh or start "
               f"from a guess")
        return fine.energy, fine.d, ErrorEstimate(levels=levels, shape_gap=gap), msg
    keys = ("energy", "d") + (("value",) if fine.value is not None else ())
    factor = 2**ORDER - 1
    r2 = {k: richardson(getattr(fine, k), getattr(coarse, k)) for k in keys}
    mesh_err = {k: abs(getattr(fine, k) - getattr(coarse, k)) / factor for k in keys}
    common = dict(energy_mesh=mesh_err["energy"], d_mesh=mesh_err["d"],
                  richardson_energy=r2["energy"], richardson_d=r2["d"], shape_gap=gap)
    qgap = _gap(coarse, quarter) if quarter is not None else math.nan
    if quarter is not None and qgap <= SAME_BRANCH_TOL:
        best = {k: romberg(getattr(fine, k), getattr(coarse, k), getattr(quarter, k))
                for k in keys}
        err = ErrorEstimate(method="romberg-3", energy=abs(best["energy"] - r2["energy"]),
                            d=abs(best["d"] - r2["d"]), quarter_shape_gap=qgap,
                            value=abs(best["value"] - r2["value"]) if "value" in keys else math.nan,
                            best_value=best.get("value", math.nan),
                            levels=levels + ((quarter.n, quarter.energy, quarter.d),), **common)
        return best["energy"], best["d"], err, ""
    err = ErrorEstimate(method="richardson-2", energy=mesh_err["energy"], d=mesh_err["d"],
                        value=mesh_err.get("value", math.nan), best_value=r2.get("value", math.nan),
                        quarter_shape_gap=qgap, levels=levels, **common)
    return r2["energy"], r2["d"], err, ""


def extrapolate(values) -> tuple[float, float, str]:
    """(best, error bar, method) of one quantity from its values on nested meshes, finest
    first (one, two or three levels; the error bars as in :func:`estimate`)."""
    v = [float(x) for x in values]
    if len(v) >= 3:
        best, r2 = romberg(v[0], v[1], v[2]), richardson(v[0], v[1])
        return best, abs(best - r2), "romberg-3"
    if len(v) == 2:
        return richardson(v[0], v[1]), abs(v[0] - v[1]) / (2**ORDER - 1), "richardson-2"
    return v[0], math.nan, "none"


def best_value(fine: Level, err: ErrorEstimate) -> float:
    """The best estimate of the continued parameter of levels from :func:`estimate`."""
    return err.best_value if math.isfinite(err.best_value) else fine.value
