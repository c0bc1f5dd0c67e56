"""The paper's stages of ``casshell reproduce``: Fig. 3 (the coefficients), Fig. 5a-f (two
solves per model), Fig. 5g (the (k, d) branches), the fold and Maxwell curves and the
cusps in t (the phase diagram), and the critical widths."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import viz as plots
from ...api import solve
from ...api import trace
from ...continuation import analysis
from ...continuation.foldcurve import cusp_curve, fold_curve
from ...continuation.maxwell import maxwell_curve
from ...continuation.trace import constriction_value
from ...errors import SolverError
from ...problem.coefficients import classical_coefficients, coefficients, k_bend
from ...problem.scenes import get_scene
from ...results import _num
from ...viz.phase import fold_curve_diagram
from .settings import FIG5_POINTS, MODELS, THICKNESSES, Settings

__all__ = ["fig3", "fig5", "fig5g", "phase", "critical", "cusp_gaps"]


def fig3(out: Path) -> dict:
    fig = plots.coefficient_figure()
    path = plots.save(fig, out / "fig3_coefficients.png")
    eta = np.concatenate([-np.logspace(-8, np.log10(1 - 1e-6), 200)[::-1],
                          np.logspace(-8, np.log10(1 - 1e-6), 200)])
    c = coefficients(eta)
    om = (1 - eta) * (1 + eta)
    disc_s = (2 * c["abar_sphi"]) ** 2 - 4 * c["abar_ss"] * c["a_phiphi"]
    scale_s = 4 * c["abar_ss"] * c["a_phiphi"]  # the cancelling terms' size
    disc_b = (2 * c["g_sphi"]) ** 2 - 4 * c["g_ss"] * c["g_phiphi"]
    kk = k_bend(eta)
    c0 = coefficients(np.array([1e-8]))
    cl = classical_coefficients()
    limit = max(abs(float(c0[key][0]) - cl[key]) for key in cl)
    return {"figure": str(path),
            "stretch_discriminant_rel_err": float(np.max(np.abs(disc_s + 48 / om**2) / scale_s)),
            "bend_discriminant_max": float(np.max(disc_b)),
            "k_min": float(kk.min()), "k_max": float(kk.max()),
            "k_at_0": float(k_bend(np.array([0.0]))[0]),
            "eta_to_0_limit_max_abs_diff": limit}


def fig5(out: Path, st: Settings, progress) -> dict:
    rows, res = [], {}
    for kb, w in FIG5_POINTS:
        sols = []
        for model in MODELS:
            sol = solve("volvox", model, n=st.n_solve, params={"kb": kb, "w": w}, contact=False)
            sols.append(sol)
            sol.save(out / f"solution_{model}_kb{kb:g}_w{w:g}.json")
            res[f"{model} kb={kb:g} w={w:g}"] = sol.summary()
        rows.append((None, sols))  # figure5 writes the math-text label
    fig = plots.figure5(rows)
    path = plots.save(fig, out / "fig5_shapes_strains.png")
    return {"figure": str(path), "solutions": res, "_objects": rows}


def fig5g(out: Path, st: Settings, progress) -> dict:
    branches, maxwell, res = [], [], {}
    for model in MODELS:
        res[model] = {}
        for w in st.widths:
            br = trace("volvox", model, "k", 0.0, 12.0, n=st.n_trace,
                       params={"w": w}, progress=progress,
                       max_step=st.trace_max_step, contact=False, levels=st.trace_levels)
            mx = analysis.maxwell_points(br) if br.folds else []
            checks = analysis.lowest_d_has_lowest_energy(br)
            fails = [c["value"] for c in checks if not c["holds"]]
            res[model][f"{w:g}"] = {
                "single_valued": not br.folds,
                "folds": [{"k": f.value, "d": f.d, "energy": f.energy} for f in br.folds],
                "maxwell": [{"k": m.value, "energy": m.energy, "d_from": m.d_from,
                             "d_to": m.d_to} for m in mx],
                "lowest_path_switch_k": [m.value for m in mx],
                "lowest_d_lowest_energy": {"coexisting_values": len(checks),
                                           "holds": len(checks) - len(fails),
                                           "fails_for_k_in": [min(fails), max(fails)] if fails else None},
                "unphysical_points": int(sum(p.self_intersects or p.interpenetrates
                                             for p in br.points)),
                "points": len(br.points), "stopped": br.stopped, "seconds": br.seconds,
            }
            br.save(out / "branches" / f"branch_{model}_w{w:g}.json")
            branches.append(br)
            maxwell += mx
    vol = get_scene("volvox")
    k_c = constriction_value(vol, vol.resolve(w=0.6), "k", 0.0, 100.0, 1.0)
    fig = plots.bifurcation_diagram(branches, maxwell=maxwell, constriction=k_c, highlight=0.6)
    path = plots.save(fig, out / "fig5g_bifurcation.png")
    coexisting = [b for b in branches if b.folds]
    epath = None
    if coexisting:
        fig = plots.energy_diagram(coexisting, maxwell=maxwell, relative_to="lowest")
        epath = plots.save(fig, out / "fig5g_energy.png")
    return {"figure": str(path), "energy_figure": str(epath) if epath else None,
            "branches": res, "constriction_k": k_c, "_objects": branches}


def phase(out: Path, st: Settings, fig5g: dict) -> dict:
    """The fold curves of both models in (w, k), their cusps (the critical widths), the
    Maxwell curves, the constriction limit and the cusps as the thickness t varies: the
    phase diagram of the bistable region."""
    res, curves, maxwell, cusps_t = {}, {}, {}, {}
    levels = 3 if st.critical_error else 1
    for model in MODELS:
        fc = fold_curve("volvox", model, n=st.n_critical, levels=levels, lo=0.5, hi=0.92)
        mc = maxwell_curve("volvox", model, n=st.n_critical, levels=levels, lo=0.5, hi=0.92)
        cc = cusp_curve("volvox", model, values=THICKNESSES, n=st.n_critical, levels=levels)
        curves[model], maxwell[model], cusps_t[model] = fc, mc, cc
        c = fc.cusp
        res[model] = {"points": [p.to_dict("k", "w") for p in fc.points], "seconds": fc.seconds,
                      "ends": fc.ends, "cusp": None if c is None else c.to_dict("k", "w"),
                      "maxwell_curve": mc.summary(), "cusp_in_t": cc.summary()}
    path = out / "phase_diagram.png"
    draw = (curves, maxwell, (fig5g["constriction_k"], r"constriction $|\eta| = 1$ at $w = 0.6$"),
            cusps_t)
    plots.save(fold_curve_diagram(draw[0], draw[1], draw[2], cusps_in=draw[3]), path)
    a, b = res["large-bending"]["cusp"], res["classical"]["cusp"]
    diff = None
    if a and b:
        diff = {"value": a["w"] - b["w"],
                "error": _num(a["error"]["w"]) + _num(b["error"]["w"])}
    return {"figure": str(path), "models": res, "w_star_minus_w0_star": diff, "_draw": draw}


def critical(phase: dict) -> dict:
    """The critical widths: the cusps of the fold curves."""
    out = {}
    for model, r in phase["models"].items():
        c = r["cusp"]
        if c is None:
            raise SolverError(f"the {model} fold curve has no cusp")
        out[model] = {"w": c["w"], "k": c["k"], "d": c["d"], "method": "fold-curve cusp",
                      "error_estimate": {"w": c["error"]["w"], "k": c["error"]["k"]},
                      "seconds": r["seconds"]}
    return out


def cusp_gaps(crit: dict, n: int) -> dict:
    """The geometric check of the contact-free equilibrium at each model's cusp (the point
    of the branch at the critical width nearest the cusp's d): whether the critical
    widths are those of a sheet clear of itself."""
    out = {}
    for model, c in crit.items():
        br = trace("volvox", model, "k", 0.0, 12.0, n=n,
                   params={"w": c["w"]}, levels=1, progress=False,
                   contact=False)
        p = min(br.points, key=lambda q: abs(q.d - c["d"]))
        out[model] = {"k": p.value, "d": p.d, "min_gap": p.min_gap}
    return out
