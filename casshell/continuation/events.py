"""Stop conditions of a trace: events evaluated at every accepted point.

An event is any callable ``event(point, branch) -> str | None``: given the newest
:class:`~casshell.continuation.branch.BranchPoint` (on the finest mesh: its values are
the mesh values while the trace runs) and the branch so far, it returns the reason to
stop, or None to go on.  Pass events as ``trace(..., stop_when=[...])``; the trace then
ends at that point with ``branch.stopped`` set to the reason and ``branch.complete``
False.  The built-in ones:
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["d_reaches", "after_folds", "self_intersects", "eta_reaches"]


def d_reaches(value: float):
    """Stop where d crosses ``value`` (from either side)."""
    value = float(value)

    def event(point, branch):
        pts = branch.points
        if len(pts) >= 2 and (pts[-2].d_mesh - value) * (point.d_mesh - value) <= 0:
            return f"d reached {value:g} at {branch.param} = {point.value_mesh:.8g}"
        return None

    return event


def after_folds(count: int):
    """Stop after ``count`` folds."""
    count = int(count)

    def event(point, branch):
        if len(branch.folds) >= count:
            return f"stopped after {len(branch.folds)} folds, at {branch.param} = {point.value_mesh:.8g}"
        return None

    return event


def self_intersects():
    """Stop at the first shape that self-intersects or interpenetrates."""
    def event(point, branch):
        if point.self_intersects or point.interpenetrates:
            return (f"the shape first passes through itself at {branch.param} = "
                    f"{point.value_mesh:.8g} (min gap {point.min_gap:.3g})")
        return None

    event.contact_free = True  # it asks where the contact-free branch first crosses
    return event


def eta_reaches(level: float):
    """Stop where max|eta| of the scene reaches ``level`` (cells approaching
    constriction)."""
    level = float(level)

    def event(point, branch):
        p = {**branch.params, branch.param: point.value_mesh}
        eta = float(np.max(np.abs(branch.scene.eta(branch.scene.sample(p), p))))
        if eta >= level and math.isfinite(eta):
            return f"max|eta| = {eta:.6g} reached {level:g} at {branch.param} = {point.value_mesh:.8g}"
        return None

    return event
