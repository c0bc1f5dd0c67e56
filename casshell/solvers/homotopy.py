"""A minimiser from the undeformed shape: Newton's method, continued in the intrinsic
geometry when a direct Newton solve fails.

The per-interval data (intrinsic stretches, curvatures, moduli) are blended,
``geo(a) = (1 - a) geo_rest + a geo``, from ``a = 0``, where the undeformed shape is the
minimiser (E = 0), to ``a = 1``: first in one step (Newton from the undeformed shape),
then in halved steps with secant predictors, loosely converged on the way.  Blending
the moduli keeps the energy positive definite (a convex combination of positive
definite forms).  The end point must be a minimum (no negative curvature of the
reduced Hessian).
"""
from __future__ import annotations

import time

import numpy as np

from .newton import FixedProblem, NewtonResult

__all__ = ["homotopy", "rest_geometry"]


def rest_geometry(disc, nodes: np.ndarray, geo: np.ndarray) -> np.ndarray | None:
    """Per-interval data of the scene with its intrinsic geometry replaced by the
    undeformed one (f0 = 1, k0 = the discrete curvatures of the undeformed midline):
    the undeformed shape is then the minimiser, E = 0.  None if the model's moduli are
    not defined there (|eta| beyond 0.9 of the model's limit)."""
    rows, model = disc.rows, disc.model
    _, _, psi = disc.scene.midline(nodes)
    psi = np.asarray(psi, dtype=float).ravel()
    rest = geo.copy()
    h, r, t = (geo[rows.row(k)] for k in ("h", "r", "t"))
    rest[rows.row("f0s")] = rest[rows.row("f0phi")] = 1.0
    rest[rows.row("k0s")] = k0s = np.diff(psi) / h
    rest[rows.row("k0phi")] = np.sin(0.5 * (psi[1:] + psi[:-1])) / r
    rest[rows.row("eta")] = eta = k0s * t / 2
    if model.moduli:
        if model.eta_limit is not None and not np.max(np.abs(eta)) < 0.9 * model.eta_limit:
            return None
        for name, values in model.numeric_moduli(eta).items():
            rest[rows.row(name)] = values
    return rest


def homotopy(disc, nodes: np.ndarray, pvec: np.ndarray,
             min_step: float = 1 / 16) -> NewtonResult | None:
    """A minimiser by Newton's method from the undeformed shape (module docstring), or
    None (a fold on the way, no convergence, or a saddle at the end); the caller then
    runs IPOPT."""
    t0 = time.perf_counter()
    prob = FixedProblem(disc, nodes, pvec)
    geo1 = prob.geo
    geo0 = rest_geometry(disc, nodes, geo1)
    if geo0 is None:
        return None
    z = prob.z_from(disc.initial_guess(nodes), np.zeros(disc.layout.m))
    a, step, its = 0.0, 1.0, 0
    prev = None
    while a < 1.0:
        b = min(1.0, a + step)
        pred = z if prev is None else z + (z - prev[1]) * (b - a) / (a - prev[0])
        out = prob.run(pred, (1 - b) * geo0 + b * geo1, max_iter=8 if b == 1.0 else 4,
                       loose_tol=None if b == 1.0 else 1e-3)
        if out is None:
            step *= 0.5
            if step < min_step:
                return None
            continue
        prev, (z, k) = (a, z), out
        a = b
        its += k
        if k <= 2:
            step = min(2 * step, 1.0)
    K = prob.K
    P = K.evaluate(z, geo1, None, prob.c, prob.xfix)
    if K.negative_curvature(P) != 0:
        return None
    return prob.result(z, its, t0, P)
