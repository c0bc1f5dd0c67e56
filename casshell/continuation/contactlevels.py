"""Error bars of a trace with contact from the same trace on coarser meshes (n/2, n/4):
:func:`with_coarse` (docs/model.md, section 7b, "Error bars and limits")."""
from __future__ import annotations

from ..results import ErrorEstimate
from .analysis import along_segments, contact_bar, contact_chain

__all__ = ["with_coarse", "nested_meshes"]


def nested_meshes(n: int, count: int) -> list[int]:
    """Up to ``count`` coarser meshes of n for the error bars of a result with contact:
    n/2, n/4, ..., each half of the one before, while that one is even and the half is
    an even mesh of at least 16 intervals (as :func:`~casshell.solvers.cascade.check_n`
    asks)."""
    out, m = [], n
    for _ in range(count):
        if m % 2 or m // 2 < 16 or (m // 2) % 2:
            break
        m //= 2
        out.append(m)
    return out


def with_coarse(br, coarse, quarter=None) -> None:
    """Error bars of a branch with contact from the same trace on coarser meshes
    (``coarse`` on n/2, ``quarter`` on n/4 or None), kept in ``br.levels``: its folds,
    contact events and points get :func:`~.analysis.contact_bar` of their values on
    the meshes that have as many folds (:func:`~.analysis.contact_chain`; method
    ``"contact-2"`` from n/2 alone, ``"contact-3"`` from both).  Events are matched in
    order where their kinds agree, else at the first contact only; every point gets
    the values of the coarser traces interpolated at its own on the same segment (none
    where one does not reach it, beside a fold that moved)."""

    br.levels = [coarse] + ([quarter] if quarter is not None else [])
    chain = contact_chain(br)
    method = f"contact-{len(chain) + 1}"
    if chain:
        for fs in zip(br.folds, *(lv.folds for lv in chain)):
            fs[0].error = ErrorEstimate(method=method, value=contact_bar([f.value for f in fs]),
                                        d=contact_bar([f.d for f in fs]),
                                        energy=contact_bar([f.energy for f in fs]))
        for k, i, j in br.pieces():
            for pt in br.points[i:j + 1]:
                hits = [[c for c in along_segments(lv, pt.value) if c[0] == k] for lv in chain]
                if all(hits):
                    pt.error = ErrorEstimate(
                        method=method, d=contact_bar([pt.d] + [h[0][2] for h in hits]),
                        energy=contact_bar([pt.energy] + [h[0][3] for h in hits]))
    levels = chain or br.levels[:1]  # (events: matched on their own)
    method = f"contact-{len(levels) + 1}"
    ev = br.contact["events"]
    others = [lv.contact["events"] for lv in levels]
    kinds = [e["kind"] for e in ev]
    if all(kinds == [e["kind"] for e in ec] for ec in others):
        for e, *cs in zip(ev, *others):
            e["error"] = {"value": contact_bar([e["value"]] + [c["value"] for c in cs]),
                          "d": contact_bar([e["d"]] + [c["d"] for c in cs]), "method": method}
    else:  # node by node the meshes differ: the first contact is still the same event
        br.contact["events_note"] = (f"the coarser traces (n = "
                                     f"{', '.join(str(lv.n) for lv in levels)}) have other "
                                     f"events: an error bar for the first contact only")
        first = [next((q for q in e_list if q["kind"] == "contact"), None)
                 for e_list in [ev] + others]
        if all(q is not None for q in first):
            first[0]["error"] = {"value": contact_bar([q["value"] for q in first]),
                                 "d": contact_bar([q["d"] for q in first]), "method": method}
