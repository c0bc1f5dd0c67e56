"""What a discrete solution reports: energy (eq:E2) and its split, the deformed shape,
d, the midpoint strains, and the contact check of the shape."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import contact_check, deformed_thickness
from ..problem.scene import POLE

__all__ = ["State", "evaluate_state", "light_state"]


@dataclass
class State:
    """The quantities of one discrete solution (x on ``nodes``): ``data`` holds the
    midpoint geometry and strains (None for a light state: energy and d alone)."""

    x: np.ndarray
    zt: np.ndarray | None
    d: float
    energy: float
    split: dict | None = None
    data: dict | None = None
    contact: dict | None = None


def light_state(disc, nodes: np.ndarray, pvec: np.ndarray, x: np.ndarray,
                energies: np.ndarray) -> State:
    """E and d from the cell energies of Newton's last evaluation (the same sum as
    :func:`evaluate_state`'s, without the post-processing)."""
    t = float(pvec[disc.scene.names.index("t")])
    return State(x=x, zt=None, d=disc.d(nodes, x), energy=2 * math.pi * t * float(np.sum(energies)))


def evaluate_state(disc, nodes: np.ndarray, pvec: np.ndarray, x: np.ndarray,
                   contact: bool = True) -> State:
    """Energy (eq:E2) and its split, zt, d and the midpoint data of the unknowns x, and
    (``contact``) the self-intersection/interpenetration check of the shape."""
    scene = disc.scene
    data = disc.postprocess(nodes, pvec, x)
    zt, z0 = disc.deformed_z(nodes, x)
    split = {k: 2 * math.pi * float(np.sum(data["w_" + k])) for k in ("stretch", "couple", "bend")}
    check = None
    if contact:
        p = dict(zip(scene.names, pvec))
        g = scene.evaluate(nodes, p)
        check = contact_check(disc.split(x).rt, zt,
                              deformed_thickness(p["t"], g["f0s"], g["f0phi"]),
                              tuple(end == POLE for end in scene.ends))
    return State(x=x, zt=zt, d=float(zt[0] - z0), energy=sum(split.values()), split=split,
                 data=data, contact=check)
