"""What the sheet may not pass through: the contact part of a problem.

A :class:`ContactSpec` says which non-penetration conditions hold (docs/model.md,
"Contact"): the sheet against itself (parts far apart along the midline keep the sum
of their half thicknesses apart), against the axis of symmetry (a face does not cross
it: the sheet keeps half its thickness from its own mirror image), and against a rigid
spherical wall, an obstacle the sheet lies inside.  The deformed thickness is the
leading-order ``h0 = t / (f0s f0phi)`` (casshell.geometry).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["ContactSpec", "contact_spec"]


@dataclass(frozen=True)
class ContactSpec:
    """Which contact conditions hold.

    Attributes
    ----------
    self_contact : bool
        The sheet does not pass through itself (node against segment, one-sided: each
        node against the segments after it along the midline that are far apart from
        it, more than ``pi`` times the larger thickness along the deformed midline).
    axis : bool
        Its faces stay off the axis away from the poles: ``rt >= h0/2`` at the nodes
        farther than ``pi h0`` along the deformed midline from a pole.
    wall : float or None
        The radius of a rigid spherical wall round the shell, centred on the axis at
        ``z = wall_centre``: the outer face stays inside it (at the nodes off the
        axis).  The shell's translation along the axis is then an unknown while a
        node is a candidate for the wall.
    wall_centre : float
        Where the wall's centre is on the axis (the undeformed frame).
    margin : float
        Conditions whose gap is below ``margin`` times the local thickness are
        candidates (checked at every point; the others are far from contact).
    tol : float
        The gap accepted below zero, relative to the local thickness (the rounding and
        the solver's tolerance: the geometric check of every returned shape uses it).
    """

    self_contact: bool = True
    axis: bool = True
    wall: float | None = None
    wall_centre: float = 0.0
    margin: float = 0.25
    tol: float = 1e-8

    def __post_init__(self):
        if self.wall is not None and not (isinstance(self.wall, (int, float))
                                          and math.isfinite(self.wall) and self.wall > 0):
            raise InputError(f"contact wall radius must be a positive number, not {self.wall!r}")
        if not (math.isfinite(self.wall_centre)):
            raise InputError("contact wall_centre must be finite")
        if not (self.margin > 0 and math.isfinite(self.margin)):
            raise InputError(f"contact margin must be positive, not {self.margin!r}")
        if not (0 < self.tol < 1e-2):
            raise InputError(f"contact tol must lie in (0, 1e-2), not {self.tol!r}")
        if not (self.self_contact or self.axis or self.wall is not None):
            raise InputError("a ContactSpec needs at least one condition (self_contact, "
                             "axis or wall)")


def contact_spec(contact) -> ContactSpec | None:
    """The spec of a ``contact`` argument: None/False (no contact), True (self-contact
    and the axis), or a ContactSpec."""
    if contact is None or contact is False:
        return None
    if contact is True:
        return ContactSpec()
    if isinstance(contact, ContactSpec):
        return contact
    raise InputError(f"contact must be True, False or a casshell.ContactSpec, not "
                     f"{type(contact).__name__}")
