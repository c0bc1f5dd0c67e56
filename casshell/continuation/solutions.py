"""The :class:`~casshell.results.Solution` of a state of the box scheme: one function for
every equilibrium the continuation layer holds as unknowns on a mesh (a branch's point,
with contact or not; an equilibrium found by deflation)."""
from __future__ import annotations

import numpy as np

from ..discrete.boxscheme import get_discretisation
from ..discrete.quantities import evaluate_state
from ..results import Solution, versions

__all__ = ["state_solution"]


def state_solution(sc, md, p: dict, n: int, nodes, x, rec, message: str, options: dict,
                   **fields) -> Solution:
    """The Solution of unknowns ``x`` on ``nodes`` (``n`` intervals) of scene ``sc``
    under model ``md`` at parameters ``p``: its arrays evaluated from the state, its
    headline numbers those of ``rec`` (an equilibrium or branch point: energy, d, error,
    energy_mesh, d_mesh, n_negative and the shape check); ``fields``: any other field of
    the Solution, or one of those given otherwise (a solve with contact: its mesh values
    as the headline, no error bar, the thickness and contact)."""
    disc = get_discretisation(sc, md, n)
    q = evaluate_state(disc, np.asarray(nodes), sc.vector(p), np.asarray(x))
    u, data = disc.split(x), q.data
    headline = {"energy": rec.energy, "d": rec.d, "error": rec.error,
                "energy_mesh": rec.energy_mesh, "d_mesh": rec.d_mesh, "converged": True,
                "n_negative": rec.n_negative, "self_intersects": rec.self_intersects,
                "interpenetrates": rec.interpenetrates, "min_gap": rec.min_gap}
    return Solution(scene=sc, model=md, params=dict(p), n=n, s=np.asarray(nodes),
                    rt=u.rt.copy(), zt=q.zt, psit=u.psit.copy(), sm=data["sm"], fs=u.fs.copy(),
                    es=data["es"], ephi=data["ephi"], Ks=data["Ks"], Kphi=data["Kphi"],
                    eta=data["eta"], energy_split_mesh=q.split, versions=versions(),
                    message=message, options=options, **{**headline, **fields})
