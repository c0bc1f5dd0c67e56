"""The computed midline as a smooth curve, and the distances of measured points from it.

A discrete state gives the deformed midline at the nodes: positions ``(rt, zt)`` and
tangent angles ``psit``, and per interval the stretch ``fs`` (``rt' = fs cos psit``,
``zt' = fs sin psit``).  :class:`Midline` joins the nodes by cubic Hermite segments
whose end tangents are ``h fs (cos psit, sin psit)`` (h the interval's undeformed
length): the curve interpolates positions and tangent directions, so it is accurate
to O(h^4) where a polyline through the nodes is only O(h^2) (the sagitta).

The misfit of a measured point P is its signed distance from the curve along the
curve's normal at the foot point C(u*) (:meth:`Midline.feet`: the nearest of 8
samples per segment, then Newton on (C(u) - P) . C'(u) = 0).  Since the foot is
stationary, the distance's derivative with respect to anything that moves the curve
is the normal component of the curve's motion at the foot, at fixed u
(:meth:`Midline.motion`): no derivative of u* is needed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Midline", "Feet"]

_SAMPLES = 8  # samples per segment for the nearest-sample start of the foot search


def _basis(u):
    """Hermite basis h00, h10, h01, h11 and their derivatives at u (arrays)."""
    u2, u3 = u * u, u * u * u
    h = (2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2)
    dh = (6 * u2 - 6 * u, 3 * u2 - 4 * u + 1, -6 * u2 + 6 * u, 3 * u2 - 2 * u)
    ddh = (12 * u - 6, 6 * u - 4, -12 * u + 6, 6 * u - 2)
    return h, dh, ddh


@dataclass
class Feet:
    """The foot points of measured points on a :class:`Midline`: segment ``j``,
    parameter ``u`` in [0, 1], the foot ``C`` (m x 2), the unit normal there ``normal``
    (the tangent turned by +90 degrees) and the signed distances ``distance`` =
    normal . (P - C)."""

    j: np.ndarray
    u: np.ndarray
    C: np.ndarray
    normal: np.ndarray
    distance: np.ndarray


class Midline:
    """The cubic Hermite curve through nodes ``(r, z)`` with tangent angles ``psi`` and
    segment tangent lengths ``L`` (one per segment)."""

    def __init__(self, r, z, psi, L):
        self.P = np.column_stack([np.asarray(r, float), np.asarray(z, float)])
        self.psi = np.asarray(psi, float)
        self.L = np.asarray(L, float)
        self.T = np.column_stack([np.cos(self.psi), np.sin(self.psi)])

    @property
    def segments(self) -> int:
        return len(self.L)

    def _parts(self, j):
        L = self.L[j][:, None]
        return self.P[j], L * self.T[j], self.P[j + 1], L * self.T[j + 1]

    def at(self, j: np.ndarray, u: np.ndarray, derivatives: int = 0):
        """C(u) on segments j (and C', C'' with ``derivatives``)."""
        a, ta, b, tb = self._parts(j)
        h, dh, ddh = _basis(u[:, None])
        C = h[0] * a + h[1] * ta + h[2] * b + h[3] * tb
        if not derivatives:
            return C
        d1 = dh[0] * a + dh[1] * ta + dh[2] * b + dh[3] * tb
        d2 = ddh[0] * a + ddh[1] * ta + ddh[2] * b + ddh[3] * tb
        return C, d1, d2

    def sample(self, per: int = _SAMPLES):
        """Points of the curve, ``per`` per segment and the last node: (points, j, u)."""
        j = np.repeat(np.arange(self.segments), per)
        u = np.tile(np.arange(per) / per, self.segments)
        j = np.append(j, self.segments - 1)
        u = np.append(u, 1.0)
        return self.at(j, u), j, u

    def feet(self, points: np.ndarray, iterations: int = 8) -> Feet:
        """The foot points of ``points`` (m x 2)."""
        pts, js, us = self.sample()
        _, i = cKDTree(pts).query(points)
        j, u = js[i].copy(), us[i].copy()
        for _ in range(iterations):
            C, d1, d2 = self.at(j, u, 1)
            e = C - points
            g = np.sum(e * d1, axis=1)
            H = np.sum(d1 * d1, axis=1) + np.sum(e * d2, axis=1)
            step = np.where(H > 0, -g / np.where(H > 0, H, 1.0), -np.sign(g) * 0.25)
            u = u + np.clip(step, -0.5, 0.5)
            # past a segment's end: onto the next segment (the curve's ends clamp)
            up = (u > 1.0) & (j < self.segments - 1)
            down = (u < 0.0) & (j > 0)
            j = np.where(up, j + 1, np.where(down, j - 1, j))
            u = np.where(up, u - 1.0, np.where(down, u + 1.0, u))
            u = np.clip(u, 0.0, 1.0)
        C, d1, _ = self.at(j, u, 1)
        t = d1 / np.linalg.norm(d1, axis=1)[:, None]
        normal = np.column_stack([-t[:, 1], t[:, 0]])
        return Feet(j, u, C, normal, np.sum(normal * (points - C), axis=1))

    def motion(self, feet: Feet, dr, dz, dpsi, dL) -> np.ndarray:
        """The normal component of the curve's motion at the feet (fixed u) for nodal
        motions dr, dz, dpsi and segment changes dL (each an array, or a matrix with one
        column per direction): shape (m,) or (m, k)."""
        j, u = feet.j, feet.u
        h, _, _ = _basis(u)
        cols = np.ndim(dr) == 2
        dr, dz, dpsi, dL = (np.asarray(a, float).reshape(len(a), -1) for a in (dr, dz, dpsi, dL))
        L = self.L[j][:, None]
        dTa = np.stack([-np.sin(self.psi[j]), np.cos(self.psi[j])], axis=1)
        dTb = np.stack([-np.sin(self.psi[j + 1]), np.cos(self.psi[j + 1])], axis=1)
        Ta, Tb = self.T[j], self.T[j + 1]
        n = feet.normal
        # the normal components of each part's motion
        Pa = n[:, :1] * dr[j] + n[:, 1:] * dz[j]
        Pb = n[:, :1] * dr[j + 1] + n[:, 1:] * dz[j + 1]
        na = np.sum(n * Ta, axis=1)[:, None]
        nb = np.sum(n * Tb, axis=1)[:, None]
        nda = np.sum(n * dTa, axis=1)[:, None]
        ndb = np.sum(n * dTb, axis=1)[:, None]
        ta = dL[j] * na + L * nda * dpsi[j]
        tb = dL[j] * nb + L * ndb * dpsi[j + 1]
        out = h[0][:, None] * Pa + h[1][:, None] * ta + h[2][:, None] * Pb + h[3][:, None] * tb
        return out if cols else out[:, 0]
