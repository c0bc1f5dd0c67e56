"""The Volvox invagination scene (paper section IV; docs/model.md).

Undeformed: the unit sphere, ``s`` in ``[0, pi]`` from the posterior pole (``s = 0``)
to the anterior pole.  Bend region ``s0 - w < s < s0`` of wedge-shaped cells with
intrinsic curvature ``kb = -k``; the posterior is contracted (``f0 = fp``) up to
``s = sf`` (default ``sf = s0``).  Steps are smoothed with
``H(x) = (1 + tanh(x/delta))/2``.
"""
from __future__ import annotations

import math

import casadi as ca

from ...errors import InputError
from ..scene import POLE, Param, Scene

__all__ = ["volvox", "smooth_step"]


def smooth_step(x, delta):
    """H(x) = (1 + tanh(x/delta))/2, the smoothing of steps (docs/model.md)."""
    return 0.5 * (1 + ca.tanh(x / delta))


def _midline(s):
    return ca.sin(s), -ca.cos(s), s


def _intrinsic(s, p):
    kb = -p["k"]
    d = p["delta"]
    h_bend = smooth_step(s - (p["s0"] - p["w"]), d)
    h_ant = smooth_step(s - p["s0"], d)
    k0s = p["kp"] + (kb - p["kp"]) * h_bend + (p["ka"] - kb) * h_ant
    k0phi = p["kp"] + (p["ka"] - p["kp"]) * h_ant
    f0 = p["fp"] + (p["fa"] - p["fp"]) * smooth_step(s - p["sf"], d)
    return f0, f0, k0s, k0phi


def _derive(p):
    return {"sf": p["s0"]}


def _check(p):
    if p["s0"] - p["w"] <= 0:
        raise InputError(f"bend region starts at s0 - w = {p['s0'] - p['w']:g}: "
                         f"need s0 - w > 0 (s0={p['s0']:g}, w={p['w']:g})")
    if not 0.0 < p["sf"] < math.pi:
        raise InputError(f"parameter sf={p['sf']:g} is outside the midline (0, pi)")


def _features(p):
    return [(p["s0"] - p["w"], p["delta"]), (p["s0"], p["delta"]), (p["sf"], p["delta"])]


def _regions(p):
    return [(r"bend region $s_0 - w < s < s_0$", p["s0"] - p["w"], p["s0"])]


def _label(p):
    return rf"$\kappa_\mathrm{{b}} = {-float(p['k']):g}$, $w = {float(p['w']):g}$"


volvox = Scene(
    name="volvox",
    length=math.pi,
    midline=_midline,
    intrinsic=_intrinsic,
    params=(
        Param("t", 0.15, "shell thickness eps*h (scaled by R)", lower=0.0),
        Param("k", 2.0, "bend curvature k = -kb (continuation parameter)"),
        Param("kp", 1.0, "intrinsic curvature of the posterior"),
        Param("ka", 1.0, "intrinsic curvature of the anterior"),
        Param("fp", 0.8, "intrinsic stretch of the contracted posterior", lower=0.0),
        Param("fa", 1.0, "intrinsic stretch of the anterior", lower=0.0),
        Param("s0", 1.5, "arclength of the anterior end of the bend region",
              lower=0.0, upper=math.pi),
        Param("w", 0.2, "width of the bend region", lower=0.0),
        Param("delta", 0.02, "smoothing width of the steps", lower=0.0),
        Param("sf", None, "end of the posterior contraction (default s0)",
              lower=0.0, upper=math.pi),
    ),
    ends=(POLE, POLE),
    aliases={"kb": ("k", -1.0)},
    derive=_derive,
    check=_check,
    features=_features,
    regions=_regions,
    label=_label,
    description="Volvox invagination: bend region of wedge-shaped cells, contracted posterior",
)
