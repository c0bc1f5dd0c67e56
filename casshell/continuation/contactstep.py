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
coordinates, ``s^2 h / gap`` (where that gap is open; else the force is kept).  So is a
force that an update leaves below ``CORNER`` times the smoothing (1e-2) at a gap open
after it: near the corner of the condition, where ``gap/h`` and ``nu`` are both of the
order of ``s``, Newton's method converges only linearly in such a force (its error
falling by about 0.3 an iteration: the condition's curvature, of order 1/s, makes its
quadratic phase start only within about ``s`` of the solution), while a force that
small moves the sheet little and follows from its gap; on the Volvox contact traces this
took the corrector's iterations from 256 / 408 to 246 / 296 and the points from 109 /
132 to 109 / 113 (w = 0.8 / 0.9, n = 400).  The
equations and the acceptance of a converged point are the same: only the path of the
iteration changes (the forces are left out of Newton's step tests anyway).  The
corrector also gives up where it cycles (``newton(..., cycling=CYCLING)``: two
residuals in a row that repeat those two, three or four iterations before, to 1 %),
instead of going round the cycle to its iteration limit: the same failure, found
sooner.

:func:`next_step` is the first step of the curve after a change of the candidates:
the one the curve would have taken next; :func:`carried_tangent` its first tangent where
the state was carried over to the new equations as it was.
"""
from __future__ import annotations

import math

import numpy as np

from .contactfactor import up
from .core import Continuer, State

__all__ = ["ContactContinuer", "safeguard", "next_step", "carried_tangent", "CYCLING", "CORNER"]

CYCLING = 0.01  # two residuals this close (relative) to those 2, 3 or 4 iterations before: a cycle

GROW, SHRINK = 1.5, 0.7  # Continuer.follow's step rule: after <= 3 and >= 6 iterations

CORNER = 100.0  # a force below this times the smoothing, at an open gap, is the corner's
#                 (safeguard: set to its gap's smoothed force after each update)


def safeguard(system, w: np.ndarray, dw: np.ndarray) -> np.ndarray:
    """The Newton update dw at w of a :class:`~.contact.ContactSystem` with smoothing, its
    forces that w + dw would make negative or zero, or leave below ``CORNER`` times the
    smoothing at a gap open there, replaced by the smoothed condition's force of their
    gap at the updated coordinates (module docstring: a negative force at a closed gap
    is kept as it was); dw itself where no force changes (a new array otherwise)."""
    s = system
    if not s.mc or s.smoothing is None:
        return dw
    nu = w[s.sNu]
    new = nu + dw[s.sNu]
    bad = new <= 0
    small = new < CORNER * s.smoothing
    if not small.any():
        return dw
    h = s.thickness_at_gaps(float(w[-1] + dw[-1]))[0]  # (the system's next evaluation
    gh = s._gaps(w[s.sP] + dw[s.sP], h, None, 2)[0] / h[s._hnode]  # reads them again)
    fb = s.smoothing**2 / np.maximum(gh, 1e-300)
    change = (small & (gh > 0)) | bad
    if not change.any():
        return dw
    out = np.array(dw, dtype=float)
    out[s.sNu] = np.where(change, np.where(gh > 0, fb, nu) - nu, dw[s.sNu])
    return out


class ContactContinuer(Continuer):
    """:class:`~.core.Continuer` whose corrector keeps the contact forces positive and
    gives up where it cycles (module docstring)."""

    cycling = CYCLING
    #: the tangents, predictors of the next point, to 1e-10 rather than rounding: the
    #: refinements from the last Newton iterate's factorisation are a tenth of a trace
    #: with contact, and the points they lead to are solved to the tolerances anyway
    #: (a fold's location still to rounding, Continuer.locate_fold)
    tangent_tol = 1e-10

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


def carry(new, old, v: np.ndarray) -> np.ndarray:
    """A vector of the unknowns of the ContactSystem ``old`` (a state, a tangent; the
    parameter last) in those of ``new``, a system of the same shell: the shell's, the
    parameter, the points' coordinates and multipliers and the gaps' forces both have,
    the translation if both have it; zero elsewhere."""
    out = np.zeros(new.size + 1)
    out[:new.N], out[-1] = v[:new.N], v[-1]
    for p, a in new._where.items():
        b = old._where.get(p)
        if b is not None:
            for s_new, s_old in ((new.sP, old.sP), (new.sPi, old.sPi)):
                out[s_new.start + 2 * a:s_new.start + 2 * a + 2] = \
                    v[s_old.start + 2 * b:s_old.start + 2 * b + 2]
    theirs = {g.key(): b for b, g in enumerate(old.gaps)}
    for a, g in enumerate(new.gaps):
        if g.key() in theirs:
            out[new.sNu.start + a] = v[old.sNu.start + theirs[g.key()]]
    if new.o and old.o:
        out[new.sZ] = v[old.sZ]
    return out


def carried_tangent(new, old, st: State, tau: np.ndarray) -> np.ndarray:
    """The first tangent of the curve after a change of candidates at a state ``st``
    that the new equations accepted as carried over (:func:`.contacttrace._polish`):
    the tangent ``tau`` of the old equations there in the new unknowns
    (:func:`carry`), the coordinates' from their gradient (dP = D dz + u dzeta), the new
    candidates' forces, which change as s^2 over their gaps, not at all (its W-norm, of
    the shell's unknowns and the parameter, stays 1): a predictor's direction, without
    the factorisation and solves of a tangent (the next state's is solved again)."""
    out = carry(new, old, tau)
    if new.k:
        out[new.sP] = up(st.kkt.Dl @ out[:new.N]) + new.uz * (out[new.sZ][0] if new.o else 0.0)
    return out
