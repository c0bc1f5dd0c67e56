"""Fold curves in two parameters, and their cusps.

A fold of the branch in ``param`` (k) at a fixed second parameter ``param2`` (w) is
where the branch, parametrised by d, has k'(d) = 0.  In the (d, param2) plane the folds
of all values of param2 lie on one smooth curve param2_f(d): the two folds of an S-curve
are its two sides, and the cusp where they are born is its extremum (the critical
width w* is the minimum of w_f(d)).  The fold curve is the zero set of
g(c, param2) = k'(c), c the branch coordinate (d, or the mean radius r where d is
nearly stationary along the branch), and is followed as such:

* one evaluation of g is a Newton solve of the equilibrium at fixed (c, param2) with k
  free (from the nearest solve already made, moved along its branch tangent) and one
  bordered solve [J, F_k; grad c, 0] tau = e for the exact k'(c) = tau_k (the
  minimally augmented fold condition); its derivatives in c and param2 are differences
  of such solves (:class:`~casshell.continuation.foldwalk.FoldSystem`);
* this one-unknown system (z = c, mu = param2) is continued by the package's one
  predictor-corrector, :class:`~casshell.continuation.core.Continuer` (pseudo-arclength
  in the (c, param2) plane, its step control), so the walk passes turning points of
  the curve in param2; the continuer's fold detection locates them: the cusp is the
  fold of the curve in param2 between the two starting folds;
* the walk starts at the two folds of a one-parameter trace at ``through``
  (param2 = 0.8 by default), crosses the cusp between them and goes outwards on both
  sides until param2 leaves ``[lo, hi]`` (the last point solved at lo or hi), or the
  solves at fixed (c, param2) become singular (a branch point of the one-parameter
  branches).

Every point and the cusp are computed on the nested meshes n, n/2, n/4 at the same c
(the coarse meshes every other node of the finer, at each level's own param2: a fold
at fixed c by the secant method in param2, the coarse cusps as parabola vertices) and
extrapolated like solve()'s values (``extrapolate``), with error bars.

The code: :mod:`~casshell.continuation.family` (the systems at each param2, a probe),
:mod:`~casshell.continuation.foldwalk` (the walk on one mesh),
:mod:`~casshell.continuation.foldlevels` (:func:`fold_curve`, :func:`cusp_of`: the
meshes and their extrapolation), :mod:`~casshell.continuation.cusps`
(:func:`cusp_curve`); this module gathers their public names.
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
