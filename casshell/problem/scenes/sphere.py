"""The sphere scene: a spherical shell with uniform intrinsic geometry.

Undeformed: the unit sphere, ``s`` in ``[0, pi]`` between two poles.  Intrinsic
geometry uniform: ``f0s = f0phi = f``, ``k0s = k0phi = k0``.  It has exact solutions
to test against (:func:`sphere_exact`).
"""
from __future__ import annotations

import math

import casadi as ca

from ...errors import InputError
from ..models import get_model
from ..scene import POLE, Param, Scene

__all__ = ["sphere", "sphere_exact", "sphere_in_wall_pressure"]


def _midline(s):
    return ca.sin(s), -ca.cos(s), s


def _intrinsic(s, p):
    one = 0 * s + 1  # broadcast the uniform values over s
    return p["f"] * one, p["f"] * one, p["k0"] * one, p["k0"] * one


sphere = Scene(
    name="sphere",
    length=math.pi,
    midline=_midline,
    intrinsic=_intrinsic,
    params=(
        Param("t", 0.15, "shell thickness (scaled by R)", lower=0.0),
        Param("f", 1.0, "uniform intrinsic stretch", lower=0.0),
        Param("k0", 1.0, "uniform intrinsic curvature", lower=None),
    ),
    ends=(POLE, POLE),
    description="unit sphere with uniform intrinsic stretch f and curvature k0",
)


def sphere_exact(model: str, t: float, f: float, k0: float) -> dict[str, float]:
    """Exact equilibrium of the sphere scene: radius and energy.

    The deformed shape is the sphere of radius ``f``: the strains ``es = ephi = 0``
    vanish and the curvature strains are uniform, ``Ks = Kphi = K = (1 - f k0)/f**3``
    (eq:KsKphi).  In the classical model (eq:edens2) this shape is an equilibrium for
    every ``k0`` (stress resultants ``n_s = n_phi = 0``, moments ``m_s = m_phi``), with
    ``E = 4 pi * e2d = 2 pi t**3 K**2``.

    In the large-bending model (eq:edensk) a sphere is an equilibrium only if
    ``K = 0`` (``k0 = 1/f``, zero energy: the paper's pure-stretch example): for
    ``K != 0`` the coupling terms give ``n_s != n_phi`` on a uniform sphere, which no
    spherical shape can balance, and the equilibrium is not a sphere.  That case
    raises :class:`InputError`.
    """
    K = (1.0 - f * k0) / f**3
    if model == "classical":
        return {"radius": f, "energy": 2.0 * math.pi * t**3 * K**2}
    if model == "large-bending":
        if K != 0.0:
            raise InputError("the large-bending sphere scene has a spherical equilibrium "
                             "only for k0 = 1/f")
        return {"radius": f, "energy": 0.0}
    raise InputError(f"unknown model {model!r}")


def sphere_in_wall_pressure(model, t: float, f: float, k0: float, wall: float) -> float:
    """The contact pressure on the sphere scene held by a rigid spherical wall of radius
    ``wall`` (centred at the undeformed centre) that it presses against (f large enough):
    the shell is the sphere of midline radius R = wall - h0/2 (h0 = t/f^2, its outer
    face on the wall), with ``es = ephi = R/f - 1`` and ``Ks = Kphi = K = (1 - f k0)/f^3``
    (psit' = 1 on any sphere), so ``E(R) = 4 pi e2d`` and the pressure on the deformed
    midsurface is ``p = -E'(R) / (4 pi R^2) = -(de2d/des + de2d/dephi) / (f R^2)``.
    Classical model only: in the large-bending model a pressed uniform sphere is not an
    equilibrium (its energy is anisotropic between s and phi where eta != 0)."""
    md = get_model(model)
    if md.name != "classical":
        raise InputError("the pressed sphere is an equilibrium of the classical model only")
    R = wall - t / (2 * f**2)
    es, ep = ca.SX.sym("es"), ca.SX.sym("ep")
    K = (1 - f * k0) / f**3
    parts = md.parts(es, ep, K, K, t, {})
    g = ca.Function("g", [es, ep], [ca.gradient(parts[0] + parts[1] + parts[2], ca.vertcat(es, ep))])
    d = [float(v) for v in g(R / f - 1, R / f - 1).full().ravel()]
    return -(d[0] + d[1]) / (f * R**2)
