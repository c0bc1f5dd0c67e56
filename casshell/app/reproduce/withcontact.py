"""The stage "Fig. 5g with contact" of ``casshell reproduce``: the branches traced with
contact, the critical widths with contact where a contact-free cusp touches, and the
verdicts on what contact changes (docs/model.md, section 7b)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ... import viz as plots
from ...api import trace
from ...continuation import analysis
from ...continuation.contacttrace import contact_solution
from ...continuation.events import d_reaches
from ...errors import InputError, SolverError
from ...numerics import finite_or_zero
from ...viz.contact import contact_diagram, contact_figure, contact_zone_spacing
from .settings import _NEAR_CONTACT, MODELS, Settings

__all__ = ["branches_with_contact", "critical_with_contact", "critical_bar", "verdicts"]


def branches_with_contact(out: Path, st: Settings, progress, fig5g: dict, free: list) -> dict:
    """Fig. 5g with contact: the branches of both models traced with contact (one mesh,
    n_contact), against the contact-free ones: their folds (do the jumps survive?),
    where contact starts and the range of d in contact, every point's geometric check,
    and whether the least invaginated of coexisting equilibria has the lowest energy."""
    res, branches = {}, []
    for model in MODELS:
        res[model] = {}
        for w in st.contact_widths:
            br = trace("volvox", model, "k", 0.0, 12.0, n=st.n_contact, params={"w": w}, levels=1,
                       contact=True, progress=progress)
            checks = analysis.lowest_d_has_lowest_energy(br)
            fails = [c["value"] for c in checks if not c["holds"]]
            touching = [p for p, c in zip(br.points, br.contact["points"]) if c["in_contact"]]
            first = next((e for e in br.contact["events"] if e["kind"] == "contact"), None)
            switch = [{"k": m.value, "d_from": m.d_from, "d_to": m.d_to}
                      for m in analysis.maxwell_points(br)]  # (interpolated)
            res[model][f"{w:g}"] = {
                "folds": [{"k": f.value, "d": f.d} for f in br.folds],
                "multivalued": bool(br.folds),  # as the contact-free single_valued
                "first_contact": None if first is None else {"k": first["value"], "d": first["d"]},
                "events": len(br.contact["events"]),
                "d_in_contact": [min(p.d for p in touching), max(p.d for p in touching)]
                if touching else None,
                "min_gap": min(p.min_gap for p in br.points),
                "self_intersecting_points": int(sum(p.self_intersects for p in br.points)),
                "lowest_d_lowest_energy": {"coexisting_values": len(checks),
                                           "holds": len(checks) - len(fails),
                                           "fails_for_k_in": [min(fails), max(fails)] if fails else None},
                "maxwell": switch,
                "points": len(br.points), "stopped": br.stopped, "seconds": br.seconds}
            br.save(out / "branches" / f"branch_contact_{model}_w{w:g}.json")
            branches.append(br)

    fig = contact_diagram(free, branches, MODELS)
    path = plots.save(fig, out / "fig5g_contact.png")
    last = [b for b in branches if b.model.name == "classical"][-1]
    if st.n_contact_shape and st.n_contact_shape != last.n:  # (fine enough for the
        last = trace("volvox", "classical", "k", 0.0, 12.0, n=st.n_contact_shape,  # pressure)
                     params={"w": float(last.params["w"])}, levels=1, contact=True,
                     progress=progress)
    sol = contact_solution(last, -1)
    sol.save(out / f"solution_contact_classical_w{float(last.params['w']):g}_k{sol.params['k']:g}.json")
    spath = plots.save(contact_figure(sol), out / "fig5g_contact_shape.png")
    return {"figure": str(path), "shape_figure": str(spath), "n": st.n_contact, "branches": res,
            "shape": {"w": float(last.params["w"]), "k": sol.params["k"], "d": sol.d,
                      "energy": sol.energy, "in_contact": sol.contact["in_contact"],
                      "force": sol.contact["force"],
                      "pressure_width": sol.contact["pressure_width"], "n": sol.n,
                      "spacing": contact_zone_spacing(sol)}}


def critical_with_contact(model: str, w_cusp: float, n: int, tol: float = 1e-6) -> dict:
    """The critical width with contact where the contact-free cusp touches: the width
    above which contact starts only after the first fold (the d of the first contact
    above that of the first fold of the contact-free branch), from the contact-free cusp
    (one mesh, n): the root of the gap between the two d (continuous in w; Brent's method
    to ``tol``, where the bisection on its sign took twice the traces)."""
    memo: dict = {}

    def side(w):
        if w not in memo:
            free = trace("volvox", model, "k", 0.0, 12.0, n=n,
                         params={"w": w}, levels=1, progress=False,
                         contact=False, stop_when=[d_reaches(1.3)])
            if not free.folds:
                memo[w] = (-_SATURATED, None, None)
            else:
                d1 = free.folds[0].d
                br = trace("volvox", model, "k", 0.0, 12.0, n=n,
                           params={"w": w}, levels=1, contact=True,
                           progress=False, stop_when=[d_reaches(d1 + _SATURATED)])
                first = next((e["d"] for e in br.contact["events"] if e["kind"] == "contact"),
                             None)
                # no contact before the trace's end: not after the fold (as before)
                memo[w] = (-_SATURATED if first is None else first - d1, d1, first)
        return memo[w]

    lo, hi = w_cusp, w_cusp + 0.005
    for _ in range(6):  # a width above it, where the branch with contact folds first
        if side(hi)[0] > 0:
            break
        lo, hi = hi, hi + 0.005
    else:
        return {"w": None, "note": "no width with contact after the first fold found"}
    if side(lo)[0] > 0:  # (contact after the fold already at the cusp)
        root = lo
    else:
        root = brentq(lambda w: side(w)[0], lo, hi, xtol=tol, rtol=4 * np.finfo(float).eps)
    _, d1, first = side(root)
    return {"w": root, "bracket": [max(lo, root - tol), min(hi, root + tol)], "d_fold": d1,
            "d_contact": first, "n": n, "traces": 2 * len(memo)}


_SATURATED = 0.05  # how far in d past the fold a trace with contact looks for contact


def critical_bar(model: str, w_cusp: float, n: int, tol: float) -> dict:
    """:func:`_contact_critical` on n, with the difference from the same on n/2 (plus
    the bisection's brackets) as its error bar; none if n/2 is too coarse for the
    scene."""
    out = critical_with_contact(model, w_cusp, n, tol)
    if out["w"] is None:
        return out
    try:
        half = critical_with_contact(model, w_cusp, n // 2, tol)
    except (InputError, SolverError) as exc:
        out.update(error=math.nan, note=f"no error bar: n = {n // 2}: {exc}")
        return out
    if half["w"] is None or half["w"] - w_cusp < 2 * tol:  # (none, or at the search's end)
        out.update(error=math.nan, note=f"no error bar: the n = {n // 2} bisection found no "
                                        f"width above the contact-free cusp")
    else:
        out.update(error=abs(out["w"] - half["w"]) + tol, w_half=half["w"])
    return out


def _ordered(diff: float, bar: float) -> str:
    """yes / no / open: whether diff > 0 beyond its error bar."""
    return "yes" if diff > bar else "no" if diff < -bar else "open"


def _with_bar(w: float, row: dict) -> str:
    err = row.get("error", math.nan)
    return (f"{w:.6f} ± {err:.1e} (n = {row['n']}, error bar from n/2)" if math.isfinite(err)
            else f"{w:.6f} (n = {row['n']}, {row.get('note', 'one mesh')})")


def verdicts(contact: dict, crit: dict, fig5g: dict) -> list[dict]:
    """The consequences of contact, from the traced numbers: do the jumps survive, are
    the cusps (w* > w0*) states clear of contact, does the least invaginated coexisting
    equilibrium have the lowest energy, does any point pass through itself?"""
    rows = [r for rs in contact["branches"].values() for r in rs.values()]
    multi = [(m, w) for m, rs in contact["branches"].items() for w, r in rs.items() if r["multivalued"]]
    free = [(m, w) for m, rs in contact["branches"].items() for w in rs
            if not fig5g["branches"][m][w]["single_valued"]]
    cusp = contact["cusp_states"]
    clear = {m: q["min_gap"] >= _NEAR_CONTACT for m, q in cusp.items()}
    wc = {m: (crit[m]["w"] if clear[m] else contact["critical_with_contact"].get(m, {}).get("w"))
          for m in crit}
    holds = sum(r["lowest_d_lowest_energy"]["holds"] for r in rows)
    values = sum(r["lowest_d_lowest_energy"]["coexisting_values"] for r in rows)
    crossing = sum(r["self_intersecting_points"] for r in rows)
    min_gap = min(r["min_gap"] for r in rows)
    lower = [(m, w) for m, rs in contact["branches"].items() for w, r in rs.items()
             if r["multivalued"] and r["first_contact"] and len(r["folds"]) >= 2
             and abs(r["folds"][-1]["k"] - r["first_contact"]["k"]) < 1e-3]
    out = [
        {"statement": "the jumps in d survive contact (the branches with contact are "
                      "multivalued wherever the contact-free ones are)",
         "verdict": "yes" if set(multi) >= set(free) else "no",
         "numbers": f"multivalued with contact: {len(multi)} widths, without: {len(free)}; "
                    f"the lower fold is where contact starts at " + (
                        ", ".join(f"{m} w={w}" for m, w in lower) or "none")},
        {"statement": "w* > w0* with contact (a cusp whose state touches moves: the "
                      "critical width with contact is where contact starts at the first fold)",
         "verdict": _ordered(wc["large-bending"] - wc["classical"], sum(
             finite_or_zero(contact["critical_with_contact"].get(m, {}).get("error")) for m in wc))
         if None not in wc.values() else "open",
         "numbers": "; ".join(
             f"{m}: gap {q['min_gap']:.2e} at the contact-free cusp, critical width with contact "
             + ("the same" if clear[m] else "n/a" if wc[m] is None else
                _with_bar(wc[m], contact["critical_with_contact"][m]))
             for m, q in cusp.items())},
        {"statement": "with contact the least invaginated coexisting equilibrium has the "
                      "lowest energy",
         "verdict": "yes" if holds == values else f"at {holds} of {values} coexisting values",
         "numbers": "; ".join(f"{m} w={w}: k in {r['lowest_d_lowest_energy']['fails_for_k_in']}"
                              for m, rs in contact["branches"].items() for w, r in rs.items()
                              if r["lowest_d_lowest_energy"]["fails_for_k_in"]) or "-"},
        {"statement": "no shape traced with contact passes through itself (independent check "
                      "of every point)",
         "verdict": "yes" if crossing == 0 and min_gap > 0 else "no",
         "numbers": f"{crossing} crossing points; smallest gap {min_gap:.3g}"},
    ]
    return out
