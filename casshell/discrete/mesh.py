"""Meshes of the undeformed arclength: where the discretisation puts its nodes.

The nodes are NLP parameters (:mod:`casshell.discretisation`), so a mesh that follows
the scene's parameters (a step that moves with ``w``) never rebuilds the NLP.  The
default mesh equidistributes a smooth monitor function that is large near the scene's
sharp features (smoothed steps, ``Scene.features``): a fixed fraction of the intervals
lies within a few smoothing widths of them.  The map from a uniform computational
coordinate to ``s`` is smooth, so errors keep an asymptotic expansion in the spacing
and Richardson extrapolation between nested meshes applies.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Mapping

import numpy as np

from ..errors import InputError
from ..numerics import unique_sorted
from ..problem.scene import Scene

__all__ = ["MeshSpec", "make_mesh", "coarsen", "check_resolution", "MAX_N"]

#: the largest mesh (intervals) casshell solves: a solve at MAX_N peaks at about
#: 1.4 GiB resident and takes about 7 s (docs/model.md, "Limits"); a larger n is
#: refused before anything is allocated
MAX_N = 51200


@dataclass(frozen=True)
class MeshSpec:
    """How to place nodes: ``kind`` is ``"adapted"`` (default) or ``"uniform"``.

    ``feature_fraction`` of the intervals are spent on the features, spread over
    ``feature_spread`` smoothing widths on each side.  At a pole, ``pole_fraction``
    of the intervals are graded like ``s ~ xi^pole_grading`` in the computational
    coordinate xi (1: no grading): the large-bending solution is weakly singular there
    (rt ~ s^0.91, docs/model.md), which on an ungraded mesh leaves an O(h^1.8)
    error term that spoils extrapolation; grading with q = 3 moves it beyond h^4
    (benchmarks/accuracy.py measures the effect).
    """

    kind: str = "adapted"
    feature_fraction: float = 0.5
    feature_spread: float = 3.0
    pole_grading: int = 3
    pole_fraction: float = 0.1

    def __post_init__(self):
        if self.kind not in ("adapted", "uniform"):
            raise InputError(f"mesh kind must be 'adapted' or 'uniform', not {self.kind!r}")
        if not 0.0 <= self.feature_fraction < 0.95:
            raise InputError("feature_fraction must lie in [0, 0.95)")
        if not self.feature_spread > 0:
            raise InputError("feature_spread must be positive")
        if not (isinstance(self.pole_grading, int) and 1 <= self.pole_grading <= 6):
            raise InputError("pole_grading must be an integer from 1 (none) to 6")
        if not 0.0 < self.pole_fraction < 0.4:
            raise InputError("pole_fraction must lie in (0, 0.4)")


def _merged_features(scene: Scene, p: Mapping[str, float]) -> list[tuple[float, float]]:
    """Features inside the midline, coincident ones merged."""
    out: list[tuple[float, float]] = []
    for pos, width in sorted(scene.feature_list(p)):
        if not (0.0 <= pos <= scene.length) or width <= 0:
            continue
        if out and abs(pos - out[-1][0]) < 1e-12:
            out[-1] = (pos, min(width, out[-1][1]))
        else:
            out.append((pos, width))
    return out


def make_mesh(scene: Scene, p: Mapping[str, float], n: int,
              spec: MeshSpec = MeshSpec()) -> np.ndarray:
    """``n + 1`` increasing nodes on ``[0, L]`` for the scene with parameters ``p``."""
    feats = tuple(_merged_features(scene, p)) if spec.kind == "adapted" else ()
    poles = tuple(end == "pole" for end in scene.ends) if spec.kind == "adapted" else (False, False)
    return _mesh(float(scene.length), feats, poles, int(n), spec).copy()


@lru_cache(maxsize=256)
def _mesh(L: float, feats: tuple, poles: tuple, n: int, spec: MeshSpec) -> np.ndarray:
    """The mesh of make_mesh for a length, features and pole ends (cached: a trace or a
    parameter study meets the same few meshes again and again)."""
    q = spec.pole_grading
    graded = q > 1 and any(poles)
    if (not feats or spec.feature_fraction == 0.0) and not graded:
        return np.linspace(0.0, L, n + 1)
    # monitor M(s) = 1 + A sum sech^2((s - pos)/(c width)); A sets the feature fraction.
    # A feature narrower than 1e-12 L is meshed as one of that width: nothing finer is
    # representable around it, and check_resolution (with its true width) refuses it
    feats = tuple((pos, max(wd, 1e-12 * L)) for pos, wd in feats)
    c = spec.feature_spread
    mass = sum(2.0 * c * wd for _, wd in feats)  # integral of the sech^2 bumps
    A = spec.feature_fraction / (1.0 - spec.feature_fraction) * L / mass if feats else 0.0
    # the nodes equidistribute M: cum(s_i) = i cum(L) / n for the exact integral cum of
    # M (tanh terms), inverted by interpolation on a grid that resolves each feature and
    # the graded ends, then polished by Newton's method (cum' = M > 0)
    npole = sum(poles)
    base = L + sum(A * c * wd * (math.tanh((L - pos) / (c * wd)) + math.tanh(pos / (c * wd)))
                   for pos, wd in feats)  # the features' part of cum(L)
    C = spec.pole_fraction / (1.0 - npole * spec.pole_fraction) * base / (L * q) if graded else 0.0

    def cum(s):
        out = s.copy()
        for pos, wd in feats:
            out += A * c * wd * (np.tanh((s - pos) / (c * wd)) + math.tanh(pos / (c * wd)))
        # pole grading: monitor terms C (s/L)^(1/q - 1) at each pole end, integrated
        # exactly (C L q (s/L)^(1/q)); near a pole the nodes go like s ~ xi^q in the
        # computational coordinate, with the map analytic in xi, so a weak singularity
        # rt ~ s^lambda becomes xi^(q lambda) and its error term moves to higher order
        if graded and poles[0]:
            out += C * L * q * (s / L) ** (1.0 / q)
        if graded and poles[1]:
            out += C * L * q * (1.0 - np.clip((L - s) / L, 0.0, None) ** (1.0 / q))
        return out

    def monitor(s):
        out = np.ones_like(s)
        for pos, wd in feats:
            out += A * _sech2((s - pos) / (c * wd))
        with np.errstate(divide="ignore"):
            if graded and poles[0]:
                out += C * (s / L) ** (1.0 / q - 1.0)
            if graded and poles[1]:
                out += C * (np.clip((L - s) / L, 0.0, None)) ** (1.0 / q - 1.0)
        return out

    grid = [np.linspace(0.0, L, 2001)]
    for pos, wd in feats:
        grid.append(np.clip(pos + c * wd * np.linspace(-10, 10, 401), 0.0, L))
    if graded:  # resolve the graded ends: geometric points down to 1e-14 L
        tiny = L * np.logspace(-14, -3, 60)
        grid += [tiny, L - tiny]
    s = unique_sorted(np.concatenate(grid))
    cs = cum(s)
    target = np.linspace(cs[0], cs[-1], n + 1)
    nodes = np.interp(target, cs, s)
    inner = slice(1, n)
    for _ in range(8):
        x = nodes[inner]
        step = (cum(x) - target[inner]) / monitor(x)
        new = np.clip(x - step, 0.5 * x, L - 0.5 * (L - x))  # stays inside (0, L)
        nodes[inner] = new
        if np.max(np.abs(step)) <= 1e-15 * L:
            break
    nodes[0], nodes[-1] = 0.0, L
    return nodes


def _sech2(x: np.ndarray) -> np.ndarray:
    """sech(x)^2 = 4 e^(-2|x|) / (1 + e^(-2|x|))^2, without overflow for large |x| (a
    tiny smoothing width)."""
    with np.errstate(over="ignore", invalid="ignore"):
        e = np.exp(-2.0 * np.abs(x))
    return np.where(np.isfinite(x), 4.0 * e / (1.0 + e) ** 2, 0.0)


def coarsen(nodes: np.ndarray) -> np.ndarray:
    """Every other node: the nested coarse mesh used for error estimates."""
    if (len(nodes) - 1) % 2:
        raise InputError("coarsening needs an even number of intervals")
    return nodes[::2].copy()


def check_resolution(scene: Scene, p: Mapping[str, float], nodes: np.ndarray,
                     per_width: float = 2.0, factor: int = 1, remesh=None) -> None:
    """Refuse a mesh whose spacing at a sharp feature exceeds width/per_width.

    ``nodes`` may be a nested coarse mesh of the one asked for, ``factor`` times
    coarser (the n/2 mesh of an error estimate: factor 2); the advice then names the
    ``n`` to ask for.  ``remesh(n)``, the checked mesh for a requested ``n``, lets the
    advice be verified (the spacing at a step is nearly, not exactly, proportional to
    1/n); an ``n`` beyond :data:`MAX_N` is not advised."""
    h = np.diff(nodes)
    for pos, wd in _merged_features(scene, p):
        i = int(np.clip(np.searchsorted(nodes, pos) - 1, 0, len(h) - 1))
        if h[i] > wd / per_width:
            with np.errstate(divide="ignore", over="ignore"):
                excess = np.float64(h[i]) / (wd / per_width)
            raise InputError(
                f"mesh too coarse for the step at s = {pos:.4g} (smoothing width {wd:g}): "
                f"spacing {h[i]:.3g} there, need <= {wd / per_width:.3g}; "
                + _advice(scene, p, per_width, factor, remesh, len(h), excess))


def _advice(scene, p, per_width, factor, remesh, intervals, excess) -> str:
    """The smallest ``n`` (a multiple of ``2 factor``) that resolves every step, or why
    there is none within MAX_N."""
    asked = intervals * factor
    step = 2 * factor
    none = (f"no mesh up to the largest n = {MAX_N} resolves it (n = {asked} was asked); "
            f"use a larger smoothing width")
    estimate = asked * excess
    if not estimate <= MAX_N:  # also inf and NaN
        return none
    n = max(int(math.ceil(estimate / step)) * step, asked + step)
    for _ in range(64):  # verify the estimate, growing it a few per cent at a time
        if n > MAX_N:
            return none
        if remesh is None:
            break
        try:
            check_resolution(scene, p, remesh(n), per_width)
            break
        except InputError:
            n = int(math.ceil(n * 1.02 / step)) * step
    return f"use n >= {n} (not {asked}), or a larger smoothing width"
