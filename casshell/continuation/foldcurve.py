"""Fold curves in two parameters, and their cusps.

A fold of the branch in ``param`` (k) at a fixed second parameter ``param2`` (w) is
where the branch, parametrised by d, has k'(d) = 0.  In the (d, param2) plane the folds
of all values of param2 lie on one smooth curve param2_f(d): the two folds of an S-curve
are its two sides, and the cusp where they are born is its extremum (the critical
width w* is the minimum of w_f(d)).  So the fold curve is computed at a sequence of d:

* at each d, param2 is the root of g(param2) = k'(d; param2) by the secant method; one
  evaluation of g is a Newton solve of the equilibrium at fixed d with k free (from the
  nearest point already found, interpolated to this param2's mesh) and one bordered
  solve [J, F_k; grad d, 0] tau = e for the exact k'(d) = tau_k (the minimally augmented
  fold condition, with param2 found by secant rather than by its derivative);
* the march in d starts at the two folds of a one-parameter trace at ``through``
  (param2 = 0.8 by default), crosses the cusp between them and goes outwards on both
  sides until param2 leaves ``[lo, hi]``;
* the cusp is the extremum of param2_f(d): parabola vertices through the three
  extreme points, each vertex solved again, until d moves by less than 1e-6.

Every point and the cusp are computed on the nested meshes n, n/2, n/4 at the same d
(the coarse meshes every other node of the finer, at each level's own param2) and
extrapolated like solve()'s values (``extrapolate``), with error bars.
"""
from __future__ import annotations

from .curves import Cusp, CuspCurve, FoldCurve, FoldCurvePoint
from .cusps import cusp_curve
from .family import Probe, ShellFamily, checked_curve_input, start_on
from .foldlevels import cusp_of, fold_curve
from .foldwalk import FoldSystem, _extremum, _fold_at, _march, _piece, _walk

__all__ = ["FoldCurve", "FoldCurvePoint", "Cusp", "CuspCurve", "fold_curve", "cusp_of",
           "cusp_curve", "ShellFamily", "Probe", "FoldSystem", "checked_curve_input",
           "start_on", "_extremum", "_fold_at", "_march", "_piece", "_walk"]
