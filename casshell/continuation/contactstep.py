"""The corrector and the step of traces with contact (:mod:`.contacttrace`).

:class:`ContactContinuer` is the continuation core's :class:`~.core.Continuer` with one
change to its corrector (the bordered Newton iteration of
:meth:`~.core.Continuer.correct`): the contact forces are kept positive
(:func:`safeguard`).  The smoothed complementarity
``gap/h + nu - sqrt((gap/h)^2 + nu^2 + 2 s^2) = 0`` holds only where ``nu > 0`` (and
``gap > 0``, ``(gap/h) nu = s^2``), and its linearisation at a negative force is a poor
model of it: Newton updates that made forces negative (adhesive, which no solution is)
sent the corrector bouncing between such states until its iteration limit.  Such a
force is set instead to the one the condition gives its gap at the updated
coordinates, ``s^2 h / gap`` (where that gap is open; else the force is kept).  The
equations and the acceptance of a converged point are the same: only the path of the
iteration changes (the forces are left out of Newton's step tests anyway).  The
corrector also gives up where it cycles (``newton(..., cycling=CYCLING)``: a residual
that repeats the one two, three or four iterations before, to 1 %), instead of going round the
cycle to its iteration limit: the same failure, found sooner.

:func:`next_step` is the first step of the curve after a change of the candidates:
the one the curve would have taken next.
"""
from __future__ import annotations

import math

import numpy as np

from .core import Continuer, State

__all__ = ["ContactContinuer", "safeguard", "next_step", "CYCLING"]

CYCLING = 0.01  # a residual this close (relative) to one 2, 3 or 4 iterations before: a cycle

GROW, SHRINK = 1.5, 0.7  # Continuer.follow's step rule: after <= 3 and >= 6 iterations


def safeguard(system, w: np.ndarray, dw: np.ndarray) -> np.ndarray:
    """The Newton update dw at w of a :class:`~.contact.ContactSystem` with smoothing, its
    forces that w + dw would make negative or zero replaced by the smoothed condition's
    force of their gap at the updated coordinates (module docstring); dw itself where
    no force would become negative (a new array otherwise)."""
    s = system
    if not s.mc or s.smoothing is None:
        return dw
    nu = w[s.sNu]
    bad = nu + dw[s.sNu] <= 0
    if not bad.any():
        return dw
    h, _ = s.geometry.thickness(s.base.pvec(float(w[-1] + dw[-1])))
    gh = s._gaps(w[s.sP] + dw[s.sP], h, None, 2)[0] / h[s._hnode]
    fb = np.where(gh > 0, s.smoothing**2 / np.maximum(gh, 1e-300), nu)
    out = np.array(dw, dtype=float)
    out[s.sNu] = np.where(bad, fb - nu, dw[s.sNu])
    return out


class ContactContinuer(Continuer):
    """:class:`~.core.Continuer` whose corrector keeps the contact forces positive and
    gives up where it cycles (module docstring)."""

    cycling = CYCLING

    def update(self, w: np.ndarray, dw: np.ndarray) -> np.ndarray:
        return safeguard(self.system, w, dw)


def next_step(fol, W: np.ndarray, at: State, min_step: float, max_step: float,
              default: float) -> float:
    """The first step of the curve continued from ``at``, a state of the followed curve
    ``fol`` (W: its continuer's metric): the step the curve would have taken next, the
    chord of the step that reached ``at`` grown or shrunk by the rule of
    :meth:`~.core.Continuer.follow` on its iterations, within [min_step, max_step];
    ``default`` where ``at`` is the curve's first state."""
    i = next((j for j, s in enumerate(fol.states) if s is at), 0)
    if i == 0:
        return default
    dw = fol.states[i].w - fol.states[i - 1].w
    ds = math.sqrt(float(dw @ (W * dw)))
    if at.iterations <= 3:
        ds *= GROW
    elif at.iterations >= 6:
        ds *= SHRINK
    return float(min(max(ds, min_step), max_step))
