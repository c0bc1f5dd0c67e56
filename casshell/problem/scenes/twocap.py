"""The two-cap scene: a sphere invaginating at both poles, mirror-symmetric about the
equator.

Undeformed: the unit sphere, ``s`` in ``[0, pi]`` between two poles.  Intrinsic
geometry: contracted caps ``s < s0`` and ``s > pi - s0`` (in-plane stretch ``fp``),
each with a bend band of width ``w`` next to it (meridional curvature ``-k``, as
Volvox's bend region), unit stretch and curvature elsewhere; steps smoothed by
:func:`~casshell.problem.scenes.volvox.smooth_step` over ``delta``.

The problem is symmetric under the reflection s -> pi - s, and so is its discretisation
on a mirror-symmetric mesh: the symmetric equilibria form a branch that can lose
stability to an antisymmetric mode (one cap invaginating more than the other) without
a fold, a symmetry-breaking pitchfork (at w = 1, classical, k = 3.97 and 4.05:
between them the symmetric state is unstable and two mirror-image asymmetric ones are
stable; ``casshell.switch_branch``).  Past k = 5.3 (w = 0.6) the two folds press on
each other in the equatorial plane (contact).
"""
from __future__ import annotations

import math

import casadi as ca

from ..scene import POLE, Param, Scene
from .volvox import smooth_step

__all__ = ["two_cap"]


def _midline(s):
    return ca.sin(s), -ca.cos(s), s


def _intrinsic(s, p):
    H = lambda x: smooth_step(x, p["delta"])  # noqa: E731
    a, w, L = p["s0"], p["w"], math.pi
    band = H(s - (a - w)) - H(s - a) + H(s - (L - a)) - H(s - (L - a + w))
    cap = 1 - H(s - a) + H(s - (L - a))
    f0 = 1 + (p["fp"] - 1) * cap
    return f0, f0, 1 + (-p["k"] - 1) * band, 0 * s + 1


def _features(p):
    return [(x, p["delta"]) for x in (p["s0"] - p["w"], p["s0"], math.pi - p["s0"],
                                      math.pi - p["s0"] + p["w"])]


two_cap = Scene(
    name="two-cap",
    length=math.pi,
    midline=_midline,
    intrinsic=_intrinsic,
    ends=(POLE, POLE),
    params=(Param("t", 0.15, "shell thickness (scaled by R)", lower=0),
            Param("k", 0.0, "bend curvature of both bands (continuation parameter)"),
            Param("fp", 0.8, "intrinsic stretch of the contracted caps", lower=0),
            Param("s0", 1.2, "arclength of each cap's end from its pole", lower=0,
                  upper=math.pi / 2),
            Param("w", 0.6, "width of each bend band (at most s0)", lower=0,
                  upper=math.pi / 2),
            Param("delta", 0.02, "smoothing width of the steps", lower=0)),
    features=_features,
    description="unit sphere invaginating at both poles, mirror-symmetric about the equator",
)
