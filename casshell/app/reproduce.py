"""``casshell reproduce``: rebuild section IV of the paper (and Fig. 3) with a report.

Stages, each timed and shown with a progress line:

1. Fig. 3, the coefficient functions of eta (eq:coeffs, eq:coeffs2);
2. Fig. 5a-f: the two invagination stages (kb = -2, w = 0.2) and (kb = -8.5, w = 0.5),
   both models, with energies, their split, d and error estimates;
3. Fig. 5g: (k, d) branches for w = 0.3 ... 0.9, both models, with folds, stability
   and Maxwell points;
4. the critical widths w* (large-bending) and w0* (classical) with their cusps;
5. the fold curves of both models in (w, k), their cusps and w* - w0*: the phase
   diagram of the bistable region;
6. checks of the paper's statements, each with the numbers behind it;
7. ``report.md``, ``report.html`` (figures embedded) and ``results.json``.

``quick`` uses coarse meshes and looser tolerances (for smoke tests and CI); the
numbers are then rougher, and the report says so.
"""
from __future__ import annotations

import math
import platform
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import viz as plots
from ..api import solve
from ..continuation import analysis
from ..continuation.foldcurve import cusp_curve, fold_curve
from ..continuation.maxwell import maxwell_curve
from ..continuation.trace import constriction_value, trace
from ..errors import InputError, SolverError
from ..files import check_folder
from ..problem.coefficients import classical_coefficients, coefficients, k_bend
from ..problem.scenes import get_scene
from ..results import _num, versions, write_json
from ..viz.phase import fold_curve_diagram
from .report import Document

__all__ = ["Settings", "FULL", "QUICK", "reproduce"]

FIG5_POINTS = ((-2.0, 0.2), (-8.5, 0.5))
MODELS = ("large-bending", "classical")


@dataclass(frozen=True)
class Settings:
    n_solve: int
    n_trace: int
    n_critical: int
    widths: tuple
    critical_error: bool
    quick: bool
    trace_max_step: float = 0.04
    n_contact: int = 200
    contact_widths: tuple = (0.5, 0.6, 0.7, 0.8, 0.9)
    n_modes: int = 200
    modes: int = 4
    modes_widths: tuple = (0.5, 0.7, 0.9)
    modes_every: int = 1
    solid_mesh: tuple = (256, 8)  # the 3D check's elements along x across
    solid_ks: tuple = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)  # t = 0.15, w = 0.2
    solid_ts: tuple = (0.15, 0.075, 0.0375)  # with k = 0.3 / t (eta fixed), w = 0.2
    solid_trace: tuple = ((0.5, 2.0, 5.0), (0.7, 2.0, 7.0))  # (w, k0, k1), step 0.25


FULL = Settings(n_solve=400, n_trace=400, n_critical=400,
                widths=(0.3, 0.5, 0.6, 0.7, 0.8, 0.9), critical_error=True,
                quick=False, modes_every=2)
QUICK = Settings(n_solve=200, n_trace=100, n_critical=100,
                 widths=(0.3, 0.5, 0.6, 0.7, 0.8, 0.9), critical_error=False,
                 quick=True, trace_max_step=0.08, n_contact=100, contact_widths=(0.8, 0.9),
                 n_modes=200, modes=1, modes_widths=(0.8,), modes_every=4,
                 solid_mesh=(64, 4), solid_ks=(2.0, 7.0), solid_ts=(0.15, 0.075),
                 solid_trace=((0.5, 3.0, 5.0),))


class _Stage:
    def __init__(self, name, log, progress):
        self.name, self.log, self.progress = name, log, progress

    def __enter__(self):
        self.t0 = time.perf_counter()
        if self.progress:
            print(f"[casshell reproduce] {self.name} ...", file=sys.stderr, flush=True)
        return self

    def __exit__(self, *exc):
        dt = time.perf_counter() - self.t0
        self.log[self.name] = dt
        if self.progress and exc[0] is None:
            print(f"[casshell reproduce] {self.name}: {dt:.1f} s", file=sys.stderr, flush=True)
        return False


def _fig3(out: Path) -> dict:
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


def _fig5(out: Path, st: Settings, progress) -> dict:
    rows, res = [], {}
    for kb, w in FIG5_POINTS:
        sols = []
        for model in MODELS:
            sol = solve("volvox", model, n=st.n_solve, kb=kb, w=w, contact=False)
            sols.append(sol)
            sol.save(out / f"solution_{model}_kb{kb:g}_w{w:g}.json")
            res[f"{model} kb={kb:g} w={w:g}"] = sol.summary()
        rows.append((None, sols))  # figure5 writes the math-text label
    fig = plots.figure5(rows)
    path = plots.save(fig, out / "fig5_shapes_strains.png")
    return {"figure": str(path), "solutions": res, "_objects": rows}


def _fig5g(out: Path, st: Settings, progress) -> dict:
    branches, maxwell, res = [], [], {}
    for model in MODELS:
        res[model] = {}
        for w in st.widths:
            br = trace("volvox", model, "k", 0.0, 12.0, n=st.n_trace, w=w, progress=progress,
                       max_step=st.trace_max_step, contact=False)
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


def _contact(out: Path, st: Settings, progress, fig5g: dict, free: list) -> dict:
    """Fig. 5g with contact: the branches of both models traced with contact (one mesh,
    n_contact), against the contact-free ones: their folds (do the jumps survive?),
    where contact starts and the range of d in contact, every point's geometric check,
    and whether the least invaginated of coexisting equilibria has the lowest energy."""
    res, branches = {}, []
    for model in MODELS:
        res[model] = {}
        for w in st.contact_widths:
            br = trace("volvox", model, "k", 0.0, 12.0, n=st.n_contact, w=w, levels=1,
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
    from ..continuation.contacttrace import contact_solution
    from ..viz.contact import contact_diagram, contact_figure

    fig = contact_diagram(free, branches, MODELS)
    path = plots.save(fig, out / "fig5g_contact.png")
    last = [b for b in branches if b.model.name == "classical"][-1]
    sol = contact_solution(last, -1)
    sol.save(out / f"solution_contact_classical_w{float(last.params['w']):g}_k{sol.params['k']:g}.json")
    spath = plots.save(contact_figure(sol), out / "fig5g_contact_shape.png")
    return {"figure": str(path), "shape_figure": str(spath), "n": st.n_contact, "branches": res,
            "shape": {"w": float(last.params["w"]), "k": sol.params["k"], "d": sol.d,
                      "energy": sol.energy, "in_contact": sol.contact["in_contact"],
                      "force": sol.contact["force"]}}


THICKNESSES = (0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25)


def _phase(out: Path, st: Settings, fig5g: dict) -> dict:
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


def _critical(phase: dict) -> dict:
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


def _ok(flag) -> str:
    return "confirmed" if flag else "NOT confirmed"


def _statements(fig3, fig5, fig5g, crit) -> list[dict]:
    """The paper's statements, one by one, with the numbers."""
    S = fig5["solutions"]
    out = []

    def get(model, kb, w):
        return S[f"{model} kb={kb:g} w={w:g}"]

    (row_a, sols_a), (row_d, sols_d) = fig5["_objects"]
    lb_a, cl_a = sols_a
    lb_d, cl_d = sols_d

    def midline_gap(a, b):
        return float(np.max(np.hypot(a.rt - np.interp(a.s, b.s, b.rt),
                                     a.zt - np.interp(a.s, b.s, b.zt))))

    gap_a = midline_gap(lb_a, cl_a)
    out.append({"statement": "kb = -2, w = 0.2: the two models give very similar shapes",
                "verdict": _ok(gap_a < 0.02 and abs(lb_a.d - cl_a.d) < 0.01),
                "numbers": f"largest distance between the midlines {gap_a:.4f} R; "
                           f"d = {lb_a.d:.5f} (large-bending), {cl_a.d:.5f} (classical)"})
    gap_d = midline_gap(lb_d, cl_d)
    out.append({"statement": "kb = -8.5, w = 0.5: shapes differ, the classical model is more invaginated",
                "verdict": _ok(cl_d.d > lb_d.d and gap_d > 2 * gap_a),
                "numbers": f"d = {lb_d.d:.5f} (large-bending), {cl_d.d:.5f} (classical); "
                           f"largest midline distance {gap_d:.4f} R"})
    p = lb_d.params
    bend = (lb_d.sm > p["s0"] - p["w"]) & (lb_d.sm < p["s0"])
    core = bend & (lb_d.sm > p["s0"] - p["w"] + 5 * p["delta"]) & (lb_d.sm < p["s0"] - 5 * p["delta"])
    es_neg = float(np.mean(lb_d.es[core] < 0))
    ks_pos = float(np.mean(lb_d.Ks[core] > 0))
    out.append({"statement": "kb = -8.5, w = 0.5: in the bend region es < 0 and Ks > 0 (large-bending)",
                "verdict": _ok(es_neg == 1.0 and ks_pos == 1.0),
                "numbers": f"es < 0 at {100 * es_neg:.0f}% and Ks > 0 at {100 * ks_pos:.0f}% of the "
                           f"bend region away from its smoothed edges; es in "
                           f"[{lb_d.es[bend].min():.4f}, {lb_d.es[bend].max():.4f}]"})
    sl, sc = lb_d.energy_split_mesh, cl_d.energy_split_mesh
    big = sl["stretch"] > 10 * sc["stretch"] and sl["bend"] > 10 * sc["bend"]
    bal = sl["couple"] < 0 and abs(sl["couple"]) > 0.9 * (sl["stretch"] + sl["bend"])
    out.append({"statement": "kb = -8.5, w = 0.5: large-bending stretching and bending energies much larger "
                             "than classical ones, balanced by a large negative coupling energy",
                "verdict": _ok(big and bal),
                "numbers": f"large-bending stretch {sl['stretch']:.5g}, couple {sl['couple']:.5g}, "
                           f"bend {sl['bend']:.5g} (total {lb_d.energy:.5g}); classical stretch "
                           f"{sc['stretch']:.5g}, bend {sc['bend']:.5g} (total {cl_d.energy:.5g})"})
    i = int(np.argmax(np.abs(lb_d.Ks)))
    out.append({"statement": "kb = -8.5, w = 0.5: the largest curvature strains are in the anterior fold",
                "verdict": _ok(lb_d.sm[i] > p["s0"]),
                "numbers": f"max |Ks| = {abs(lb_d.Ks[i]):.4g} at s = {lb_d.sm[i]:.4f} "
                           f"(bend region ends at s0 = {p['s0']:g}); in the bend region max |Ks| = "
                           f"{np.max(np.abs(lb_d.Ks[bend])):.4g}"})
    es_max, t = float(np.max(np.abs(lb_d.es))), p["t"]
    tks = float(p["t"] * np.max(np.abs(lb_d.Ks)))
    out.append({"statement": "kb = -8.5, w = 0.5: es stays small (es = eps E_s with E_s = O(1), "
                             "while t Ks = O(1))",
                "verdict": _ok(es_max <= 2 * t and es_max < 0.5 * tks),
                "numbers": f"max |es| = {es_max:.4f} = {es_max / t:.2f} t (large-bending; "
                           f"classical {np.max(np.abs(cl_d.es)):.4f}), against t max|Ks| = {tks:.3f}"})
    # branches
    br = fig5g["branches"]
    single = {m: [w for w, r in br[m].items() if r["single_valued"]] for m in br}
    multi = {m: [w for w, r in br[m].items() if not r["single_valued"]] for m in br}
    w_lb, w_cl = crit["large-bending"]["w"], crit["classical"]["w"]

    def consistent(m, wc):
        return all(float(w) < wc for w in single[m]) and all(float(w) > wc for w in multi[m])

    out.append({"statement": "(k, d) curves single-valued below a critical width, multivalued above",
                "verdict": _ok(consistent("large-bending", w_lb) and consistent("classical", w_cl)),
                "numbers": f"single-valued: large-bending w = {', '.join(single['large-bending'])}, "
                           f"classical w = {', '.join(single['classical']) or 'none'}; critical "
                           f"widths w* = {w_lb:.5f}, w0* = {w_cl:.5f}"})
    held = [(m, w, r["lowest_d_lowest_energy"]) for m in br for w, r in br[m].items()
            if r["lowest_d_lowest_energy"]["coexisting_values"]]
    all_hold = all(c["holds"] == c["coexisting_values"] for _, _, c in held)
    detail = "; ".join(f"{m} w={w}: holds at {c['holds']}/{c['coexisting_values']} values"
                       + (f", fails for k in [{c['fails_for_k_in'][0]:.4f}, {c['fails_for_k_in'][1]:.4f}]"
                          if c["fails_for_k_in"] else "") for m, w, c in held)
    out.append({"statement": "where several solutions coexist, the one with the lowest d has the lowest energy",
                "verdict": _ok(all_hold) + ("" if all_hold else
                                            " (it fails between each Maxwell point and the upper fold)"),
                "numbers": detail or "no coexisting equilibria"})
    cl6 = br["classical"].get("0.6")
    lb6 = br["large-bending"].get("0.6")
    out.append({"statement": "w* > w0*: at w = 0.6 the classical curve is multivalued, the large-bending one not",
                "verdict": _ok(w_lb > w_cl and cl6 is not None and not cl6["single_valued"]
                               and lb6 is not None and lb6["single_valued"]),
                "numbers": f"w* = {w_lb:.5f} (cusp k = {crit['large-bending']['k']:.4f}, d = "
                           f"{crit['large-bending']['d']:.4f}), w0* = {w_cl:.5f} (cusp k = "
                           f"{crit['classical']['k']:.4f}, d = {crit['classical']['d']:.4f})"})
    out.append({"statement": "coefficient identities eq:coeffs2, positivity of stretching and bending, "
                             "13/5 = k(0) < k(eta) < k(+-1) = 3",
                "verdict": _ok(fig3["stretch_discriminant_rel_err"] < 1e-9
                               and fig3["bend_discriminant_max"] < 0
                               and 2.6 - 1e-12 <= fig3["k_min"] and fig3["k_max"] < 3),
                "numbers": f"stretching discriminant = -48/(1-eta^2)^2 to "
                           f"{fig3['stretch_discriminant_rel_err']:.1e} of its terms; bending discriminant "
                           f"<= {fig3['bend_discriminant_max']:.3g} < 0; k in "
                           f"[{fig3['k_min']:.12f}, {fig3['k_max']:.12f}], k(0) = {fig3['k_at_0']:.15g}"})
    # eq:KsKphi through casshell's own strain code on the exact inflated sphere
    # (f0 = 1, k0 = 1; rt = f sin s, psit = s, fs = f): Ks = Kphi = 0, es = ephi = f - 1
    from ..discrete.boxscheme import get_discretisation
    from ..problem.models import get_model
    from ..problem.scenes import sphere as sphere_scene

    f = 1.25
    disc = get_discretisation(sphere_scene, get_model("large-bending"), 200)
    nodes = np.linspace(0.0, np.pi, 201)
    pv = sphere_scene.vector(sphere_scene.resolve(t=0.15, f=1.0, k0=1.0))
    data = disc.postprocess(nodes, pv, np.concatenate([f * np.sin(nodes), nodes, np.full(200, f)]))
    Ks_exact = float(np.max(np.abs(data["Ks"])))
    Kphi_exact = float(np.max(np.abs(data["Kphi"])))
    Ls = (1 / f - 1.0)  # the alternative strain L_s = ks - k0s (eq:Ls) does not vanish
    sph = [solve("sphere", "large-bending", n=n, t=0.15, f=f, k0=1 / f) for n in (200, 400)]
    ratio = np.max(np.abs(sph[0].Ks)) / np.max(np.abs(sph[1].Ks))
    out.append({"statement": "sphere inflation: a pure stretch has Ks = Kphi = 0 (but Ls != 0)",
                "verdict": _ok(Ks_exact < 1e-13 and Kphi_exact < 1e-13 and abs(Ls) > 0.1
                               and all(s.converged for s in sph) and 3.5 < ratio < 4.5),
                "numbers": f"exact sphere of radius f = 1.25: |Ks| = {Ks_exact:.1e}, |Kphi| = "
                           f"{Kphi_exact:.1e}, Ls = {Ls:.3f}; minimiser (sphere scene, k0 = 1/f): "
                           f"max|Ks| = {np.max(np.abs(sph[1].Ks)):.1e} at n = 400, falling "
                           f"{ratio:.2f}x per halving of h (discretisation error), E = {sph[1].energy_mesh:.1e} on the mesh"})
    return out


_NEAR_CONTACT = 1.5e-3  # a gap below 1 % of the thickness (0.15) is contact within the
#                        discretisation (the classical cusp's: +2.8e-4 at n = 200,
#                        -7.4e-4 at n = 400)


def _cusp_gaps(crit: dict, n: int) -> dict:
    """The geometric check of the contact-free equilibrium at each model's cusp (the point
    of the branch at the critical width nearest the cusp's d): whether the critical
    widths are those of a sheet clear of itself."""
    out = {}
    for model, c in crit.items():
        br = trace("volvox", model, "k", 0.0, 12.0, n=n, w=c["w"], levels=1, progress=False,
                   contact=False)
        p = min(br.points, key=lambda q: abs(q.d - c["d"]))
        out[model] = {"k": p.value, "d": p.d, "min_gap": p.min_gap}
    return out


def _landscape(out: Path, st: Settings) -> dict:
    """Fig. 5g's bistable region at w = 0.8, k = 5 as a landscape, both models: every
    equilibrium by deflation (with error bars and stability), the barriers between them,
    and the energy along d through them (contact-free, as the paper)."""
    import matplotlib.pyplot as plt

    from ..continuation.deflation import equilibria
    from ..continuation.profile import energy_profile
    from ..viz.landscape import landscape_figure

    n = 200 if st.quick else 400
    fig, axes = plt.subplots(1, 2, figsize=(12.4, 4.4))
    res = {}
    for ax, model in zip(axes, ("classical", "large-bending")):
        eq = equilibria("volvox", model, n, w=0.8, k=5.0)
        pr = energy_profile("volvox", model, n, w=0.8, k=5.0, found=eq)
        landscape_figure(pr, ax=ax)
        res[model] = {"n": n, "levels": eq.levels, "equilibria": [e.to_dict() for e in eq],
                      "barriers": eq.barriers(), "starts": eq.starts, "solves": eq.solves,
                      "iterations": eq.iterations, "seconds": eq.seconds,
                      "profile_seconds": pr.seconds, "profile_stationary": pr.stationary,
                      "profile_max_d_difference": max(
                          (min(abs(q["d"] - e.d_mesh) for q in pr.stationary)
                           for e in pr.equilibria), default=float("nan"))}
    path = out / "landscape.png"
    fig.tight_layout()
    plots.save(fig, path)
    return {"figure": str(path), "w": 0.8, "k": 5.0, "models": res}


def _modes(out: Path, st: Settings, progress) -> dict:
    """The Fig. 5g branches' stability against non-axisymmetric modes m = 0 ... M
    (docs/model.md, section 7e): where a branch that is axisymmetrically stable is
    unstable to some m >= 1, and whether that comes before the jumps in d."""
    from ..azimuthal.modes import stability_along
    from ..viz.azimuthal import modes_diagram

    studies, res = [], {}
    for model in MODELS:
        res[model] = {}
        for w in st.modes_widths:
            br = trace("volvox", model, "k", 0.0, 12.0, n=st.n_modes, w=w, progress=progress,
                       max_step=st.trace_max_step, contact=False, levels=1)
            sa = stability_along(br, range(0, st.modes + 1), every=st.modes_every,
                                 progress=progress)
            studies.append((model, w, sa))
            upper = max((f.value for f in br.folds[:1]), default=None)  # the jump up in d
            f = sa.first_on_stable  # axisymmetrically stable, unstable to some m >= 1
            first_k = None if f is None else f.get("value", f["value_point"])
            crossing = None if f is None else bool(br.points[f["index"]].self_intersects
                                                    or br.points[f["index"]].interpenetrates)
            res[model][f"{w:g}"] = {
                "n": br.n, "points": len(br.points), "modes": sa.modes,
                "m0_matches": sa.m0_matches, "folds": [q.value for q in br.folds],
                "unexamined": sa.unexamined, "m0_mismatches": sa.m0_mismatches,
                "examined_points": len(sa.points),
                "first_unstable_m_ge_1": sa.first, "first_on_stable": f,
                "first_on_stable_crosses": crossing, "jump_k": upper,
                "before_jump": None if f is None or upper is None else bool(
                    first_k < upper and f["index"] < br.folds[0].after),
                "stopped": br.stopped, "seconds": sa.seconds}
    path = plots.save(modes_diagram(studies), out / "fig5g_modes.png")
    return {"figure": str(path), "n": st.n_modes, "modes": st.modes, "every": st.modes_every,
            "branches": res}


def _solid_row(k: float, w: float, t: float, st: Settings) -> dict:
    """3D against both shell theories at one point (docs/model.md, section 7f)."""
    from ..solid.api import error_row, solve3d

    ns, nz = st.solid_mesh
    return {"k": k, "w": w, **error_row(solve3d("volvox", k=k, w=w, t=t, ns=ns, nz=nz),
                                        n=st.n_solve, models=MODELS)}


def _solid(out: Path, st: Settings, progress) -> dict:
    """The shell theories against the 3D body: against eta at t = 0.15, against t at
    fixed eta, and along k with the 3D body's creasing and instability."""
    from ..solid.api import shell_curves, trace3d
    from ..viz.solid import shell_errors_figure

    eta_rows = [_solid_row(k, 0.2, 0.15, st) for k in st.solid_ks]
    t_rows = {"0.2": [_solid_row(0.3 / t, 0.2, t, st) for t in st.solid_ts]}
    along = []
    ns, nz = st.solid_mesh
    for w, k0, k1 in st.solid_trace:
        tr = trace3d("volvox", {"w": w}, "k", k0, k1, 0.25, ns=ns, nz=nz, tol=2e-3,
                     progress=progress)
        shells = shell_curves("volvox", {"w": w}, k1, n=st.n_trace, models=MODELS,
                              progress=progress, max_step=st.trace_max_step)
        along.append({"w": w, "traces": [{"ns": ns, "nz": nz, **tr.to_dict()}], "shells": shells})
    path = plots.save(shell_errors_figure(eta_rows, t_rows, along), out / "solid3d.png")
    return {"figure": str(path), "mesh": list(st.solid_mesh), "eta": eta_rows,
            "thickness": t_rows, "along_k": along}


def _closer(row: dict, key: str) -> str:
    """Which theory is closer to 3D in ``key`` ("d_error" or "energy_error_rel"), or
    "neither" where the difference is within the error bars."""
    a, b = abs(row["large-bending"][key]), abs(row["classical"][key])
    bar = row["large-bending"]["d_bar" if key == "d_error" else "energy_bar_rel"] \
        + row["classical"]["d_bar" if key == "d_error" else "energy_bar_rel"]
    if abs(a - b) <= bar:
        return "neither (within the error bars)"
    return "large-bending" if a < b else "classical"


def _contact_critical(model: str, w_cusp: float, n: int, tol: float = 1e-6) -> dict:
    """The critical width with contact where the contact-free cusp touches: the width
    above which contact starts only after the first fold (the d of the first contact
    above that of the first fold of the contact-free branch), by bisection from the
    contact-free cusp (one mesh, n)."""
    from ..continuation.events import d_reaches

    def side(w):
        free = trace("volvox", model, "k", 0.0, 12.0, n=n, w=w, levels=1, progress=False,
                     contact=False, stop_when=[d_reaches(1.3)])
        if not free.folds:
            return False, None, None
        d1 = free.folds[0].d
        br = trace("volvox", model, "k", 0.0, 12.0, n=n, w=w, levels=1, contact=True,
                   progress=False, stop_when=[d_reaches(d1 + 0.05)])
        first = next((e["d"] for e in br.contact["events"] if e["kind"] == "contact"), None)
        return first is not None and first > d1, d1, first

    lo, hi = w_cusp, w_cusp + 0.005
    for _ in range(6):  # a width above it, where the branch with contact folds first
        if side(hi)[0]:
            break
        lo, hi = hi, hi + 0.005
    else:
        return {"w": None, "note": "no width with contact after the first fold found"}
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if side(mid)[0]:
            hi = mid
        else:
            lo = mid
    _, d1, first = side(hi)
    return {"w": 0.5 * (lo + hi), "bracket": [lo, hi], "d_fold": d1, "d_contact": first, "n": n}


def _contact_critical_bar(model: str, w_cusp: float, n: int, tol: float) -> dict:
    """:func:`_contact_critical` on n, with the difference from the same on n/2 (plus
    the bisection's brackets) as its error bar; none if n/2 is too coarse for the
    scene."""
    out = _contact_critical(model, w_cusp, n, tol)
    if out["w"] is None:
        return out
    try:
        half = _contact_critical(model, w_cusp, n // 2, tol)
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


def _nan0(x) -> float:
    return 0.0 if x is None or not math.isfinite(x) else float(x)


def _with_bar(w: float, row: dict) -> str:
    err = row.get("error", math.nan)
    return (f"{w:.6f} ± {err:.1e} (n = {row['n']}, error bar from n/2)" if math.isfinite(err)
            else f"{w:.6f} (n = {row['n']}, {row.get('note', 'one mesh')})")


def _contact_verdicts(contact: dict, crit: dict, fig5g: dict) -> list[dict]:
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
             _nan0(contact["critical_with_contact"].get(m, {}).get("error")) for m in wc))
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


def _solid_report(doc, solid: dict) -> None:
    ns, nz = solid["mesh"]
    doc.heading("The shell theories against the 3D body")
    doc.figure(solid["figure"], f"Both shell theories against the axisymmetric 3D "
               f"incompressible neo-Hookean body ({ns} x {nz} Q2/P1 elements along x across, "
               f"error bars from halving each; docs/model.md, section 7f). Top: the error in d "
               f"against t at fixed eta and against eta at t = 0.15, and the (k, d) curves. "
               f"Bottom: the relative error in E, and the 3D body's smallest stretch along a "
               f"face with the neo-Hookean creasing threshold.")
    rows, seen = [], set()
    for r in solid["eta"] + solid["thickness"]["0.2"]:
        if (r["k"], r["t"]) in seen:  # (t = 0.15 is in both scans)
            continue
        seen.add((r["k"], r["t"]))
        rows.append([f"{r['k']:g}", f"{r['t']:g}", f"{r['max_abs_eta']:.3f}",
                     f"{r['d3']:.6f} ± {r['d3_error']:.1e}",
                     f"{r['energy3']:.6e} ± {r['energy3_error']:.1e}",
                     "undetermined" if r["stable"] is None else "0" if r["stable"] else "> 0",
                     *[f"{r[m]['d_error']:+.2e}, {r[m]['energy_error_rel']:+.2e}" for m in
                       ("classical", "large-bending")],
                     _closer(r, "d_error"), _closer(r, "energy_error_rel")])
    doc.table(["k", "t", "max abs eta", "d (3D)", "E (3D)", "3D discrete inertia",
               "classical: d - d3, (E - E3)/E3", "large-bending: d - d3, (E - E3)/E3",
               "closer in d", "closer in E"], rows)
    eta = solid["eta"]
    for key, what in (("energy_error_rel", "E"), ("d_error", "d")):
        better = [_closer(r, key) == "large-bending" for r in eta]
        tail = next((i for i in range(len(eta)) if all(better[i:])), None)
        doc.para(f"At t = 0.15 (w = 0.2), in {what}: " + (
            "the large-bending theory is closer to 3D than the classical one from "
            f"|eta| = {eta[tail]['max_abs_eta']:.3f} on (k = {eta[tail]['k']:g})"
            if tail is not None else
            "the large-bending theory is not closer to 3D than the classical one at the "
            "largest |eta| computed")
            + "; closer at " + (", ".join(f"|eta| = {r['max_abs_eta']:.3f}" for r, b in
                                          zip(eta, better) if b) or "no point") + ".")
    for block in solid["along_k"]:
        tr = block["traces"][0]
        c, o = tr["crease"], tr["onset"]
        folds = {m: block["shells"][m]["folds"] for m in ("classical", "large-bending")}
        jumps = "; ".join(f"{m}: " + (f"jumps in d at the fold k = {f[0]:.3f}" if f else
                                      "no jump (single-valued)") for m, f in folds.items())
        doc.para(f"Along k at w = {block['w']:g} (3D on {tr['ns']} x {tr['nz']}, {tr['stopped']}): "
                 + ("the 3D body's compressed face reaches the creasing stretch "
                    f"{c['threshold']:g} at k = {c['value']:.3f}, d = {c['d']:.4f} "
                    f"({c['face']} face, s = {c['face_s']:.3f})" if c else
                    "no face reaches the creasing stretch on the traced range")
                 + ("; the reduced Hessian of the discrete 3D problem first has a negative "
                    f"eigenvalue at k = {o['value']:.3f} (on this mesh; docs/model.md 7f "
                    "measures how this onset moves with the mesh: it is the elements' "
                    "spurious mesh-scale mode, not the body's instability)" if o else
                    "; the discrete 3D inertia stays zero")
                 + f". The shell theories: {jumps}"
                 + ("" if not c or not any(folds.values()) else
                    "; the 3D body reaches the creasing stretch " + (
                        "before the jumps" if all(not f or c["value"] < f[0] for f in folds.values())
                        else "after the jumps" if all(not f or c["value"] > f[0] for f in folds.values())
                        else "between the two theories' jumps"))
                 + ".")


def _write_report(out: Path, st: Settings, fig3, fig5, fig5g, crit, statements, timing,
                  phase=None, contact=None, landscape=None, modes=None, solid=None):
    doc = Document("casshell: Volvox invagination (Haas & Goldstein 2021, section IV)")
    doc.para(f"Generated by casshell {versions()['casshell']} (CasADi {versions()['casadi']}, "
             f"IPOPT {versions()['ipopt']}) in {sum(timing.values()):.0f} s"
             + (" with --quick settings: coarse meshes, rough numbers." if st.quick else "."))
    doc.heading("Checks of the paper's statements ")
    doc.table(["statement", "verdict", "numbers"],
              [[s["statement"], s["verdict"], s["numbers"]] for s in statements])
    doc.heading("Fig. 3: coefficient functions")
    doc.figure(fig3["figure"], "Coefficients of eq:edensk (eq:coeffs, eq:coeffs2) scaled by "
               "abar_ss, against eta: (a) stretching (inset: abar_ss unscaled, diverging as "
               "|eta| -> 1), (b) coupling, (c) bending. Checks the identities eq:coeffs2 and the "
               "positivity of the stretching and bending parts.")
    doc.heading("Fig. 5a-f: two stages of invagination")
    doc.figure(fig5["figure"], "Deformed midlines with the shell's transverse extent shaded "
               "(deformed thickness t/(f0s f0phi)), undeformed sphere dotted; profiles of es and "
               "Ks with the bend region shaded. Solid: large-bending, dashed: classical. Checks "
               "that the models agree at kb = -2, w = 0.2 and differ at kb = -8.5, w = 0.5.")
    rows = []
    for key, s in fig5["solutions"].items():
        e, sp = s["error"], s["energy_split_mesh"]
        rows.append([key, f"{s['energy']:.9g} ± {_num(e['energy']):.1e}",
                     f"{sp['stretch']:.6g}", f"{sp['couple']:.6g}", f"{sp['bend']:.6g}",
                     f"{s['d']:.8f} ± {_num(e['d']):.1e}", f"{1e3 * s['seconds']:.0f}"])
    doc.table(["case (n = %d, extrapolated)" % st.n_solve, "E", "stretch (mesh)",
               "couple (mesh)", "bend (mesh)", "d", "ms"], rows)
    doc.heading("Fig. 5g: (k, d) bifurcation diagrams")
    doc.figure(fig5g["figure"], "Posterior displacement d against k = -kb for w = "
               + ", ".join(f"{w:g}" for w in st.widths) + "; stable solid, unstable dashed, folds "
               "circled, Maxwell points dotted, thick lines w = 0.6, vertical line |eta| = 1. Checks "
               "single- versus multivalued curves and w* > w0*.")
    if fig5g["energy_figure"]:
        doc.figure(fig5g["energy_figure"], "Energy of coexisting equilibria relative to the "
                   "lowest one: the lowest-energy equilibrium switches at the Maxwell points, "
                   "between the folds. Checks the statement that the lowest d has the lowest energy.")
    rows = []
    for model, rs in fig5g["branches"].items():
        for w, r in rs.items():
            rows.append([model, w, "yes" if r["single_valued"] else "no",
                         "; ".join(f"k={f['k']:.5f}, d={f['d']:.4f}" for f in r["folds"]) or "-",
                         "; ".join(f"k={m['k']:.5f}" for m in r["maxwell"]) or "-",
                         str(r["unphysical_points"])])
    doc.table(["model", "w", "single-valued", "folds", "Maxwell points",
               "self-intersecting points"], rows)
    doc.heading("Critical widths")
    rows = [[m, f"{c['w']:.7f} ± {_num(c['error_estimate'].get('w')):.1e}",
             f"{c['k']:.5f}", f"{c['d']:.5f}", f"{c['seconds']:.1f}"] for m, c in crit.items()]
    doc.table(["model", "critical width (cusp of the fold curve)", "cusp k", "cusp d",
               "s (fold curve)"], rows)
    if phase is not None:
        doc.heading("Phase diagram: fold curves, cusps, Maxwell curves")
        doc.figure(phase["figure"], "Left: the folds of the (k, d) branches as w varies "
                   "(triangles: where the branches traced with contact first touch) "
                   "(fold curves; dashed: a second piece, folds of the branch at w = 0.92 not "
                   "on the curve through the cusp), their cusps (the critical widths, with "
                   "error bars), the Maxwell curves (equal energies of the two stable "
                   "equilibria; from the cusp) and the constriction limit. Each model is "
                   "bistable between its fold curves, above its cusp. Right: the cusp w as the "
                   "thickness t varies, both models.")
        rows = []
        for m, r in phase["models"].items():
            mc = r["maxwell_curve"]
            at = {round(p["w"], 6): p for p in mc["points"]}
            cells = []
            for w in (0.6, 0.7, 0.8, 0.9):
                p = at.get(w)
                cells.append("-" if p is None else f"{p['k']:.6f} ± {_num(p['error']['k']):.1e}")
            rows.append([m] + cells + [", ".join(f"{e['reason']} at w = {e['value2']:.4f}"
                                                 for e in r["ends"] if e["piece"] == 0)])
        doc.table(["model", "Maxwell k at w = 0.6", "0.7", "0.8", "0.9",
                   "fold curve through the cusp ends"], rows)
        rows = []
        for m, r in phase["models"].items():
            for q in r["cusp_in_t"]["cusps"]:
                if "w" in q:
                    rows.append([m, f"{q['t']:g}", f"{q['w']:.7f} ± {_num(q['error']['w']):.1e}",
                                 f"{q['k']:.5f}"])
                else:
                    rows.append([m, f"{q['t']:g}", "no cusp found (see ends)", "-"])
        doc.table(["model", "t", "cusp w", "cusp k"], rows)
        for m, r in phase["models"].items():
            doc.para(f"{m}: the cusp continued in t ends " + "; ".join(
                f"{e['side']}: {e['reason']}" for e in r["cusp_in_t"]["ends"]) + ".")
        if phase["w_star_minus_w0_star"]:
            q = phase["w_star_minus_w0_star"]
            doc.para(f"w* - w0* = {q['value']:.7f} ± {q['error']:.1e} (large-bending minus "
                     f"classical cusp). The fold curve through the cusp ends on its upper side "
                     f"at a branch point of the one-parameter branches near w = 0.81; the "
                     f"upper folds beyond it lie on a second piece (docs/model.md, section 7).")
    if contact is not None:
        doc.heading("Fig. 5g with contact")
        doc.figure(contact["figure"], "The (k, d) branches traced with contact (the sheet "
                   "keeps its thickness from itself and from the axis; one mesh, n = "
                   f"{contact['n']}), coloured by w, over the contact-free ones (grey; crosses: "
                   "shapes that pass through themselves); triangles: where contact starts.")
        doc.table(["consequence", "verdict", "numbers"],
                  [[v["statement"], v["verdict"], v["numbers"]] for v in contact["verdicts"]])
        sh = contact["shape"]
        doc.figure(contact["shape_figure"], f"The classical shape in contact at w = {sh['w']:g}, "
                   f"k = {sh['k']:g} (the end of its branch): d = {sh['d']:.5f}, "
                   f"{sh['in_contact']} node(s) in contact, total ring force {sh['force']:.4g}; "
                   "the contact pressure along s (concentrated: a bending-dominated sheet "
                   "touches along lines).")
        rows = []
        for model, rs in contact["branches"].items():
            for w, r in rs.items():
                fc = r["first_contact"]
                rows.append([model, w, "; ".join(f"k={f['k']:.4f}, d={f['d']:.4f}" for f in r["folds"]) or "-",
                             "-" if fc is None else f"k={fc['k']:.4f}, d={fc['d']:.4f}",
                             "-" if r["d_in_contact"] is None else
                             f"{r['d_in_contact'][0]:.4f} to {r['d_in_contact'][1]:.4f}",
                             "; ".join(f"k={m['k']:.4f}" for m in r["maxwell"]) or "-",
                             str(r["events"]), f"{r['min_gap']:.2e}",
                             f"{r['lowest_d_lowest_energy']['holds']}/{r['lowest_d_lowest_energy']['coexisting_values']}"])
        doc.table(["model", "w", "folds with contact", "contact starts", "d in contact",
                   "Maxwell points", "contact events", "min gap", "lowest d lowest E"], rows)
    if landscape is not None:
        doc.heading("The bistable region as an energy landscape (w = 0.8, k = 5)")
        doc.figure(landscape["figure"], "E along d through the equilibria: the stationary points "
                   "of the energy at prescribed d, followed in the force conjugate to d "
                   "(docs/model.md, section 7c); dots: the equilibria found by deflation from the "
                   "undeformed shape (filled: stable, open: the index-1 saddle); arrows: the "
                   "barriers. d is not a reaction coordinate: the curve folds in d and turns "
                   "back beside the saddle, so the barrier is E(saddle) - E(minimum), not the "
                   "maximum of a single-valued E(d).")
        rows = []
        for model, r in landscape["models"].items():
            for e in r["equilibria"]:
                rows.append([model, f"{e['d']:.6f} ± {e['error']['d']:.1e}",
                             f"{e['energy']:.8f} ± {e['error']['energy']:.1e}",
                             "stable" if e["stable"] else f"{e['n_negative']} negative",
                             "yes" if e["self_intersects"] or e["interpenetrates"] else "no"])
        doc.table(["model", "d", "E", "stability", "passes through itself"], rows)
        doc.table(["model", "barrier from the less invaginated minimum",
                   "from the more invaginated", "search"],
                  [[m, *[next((f"{b['barrier']:.4e} ± {b['error']:.1e}" for b in r["barriers"]
                               if b["side"] == side), "-") for side in ("below", "above")],
                    f"{r['starts']} starts, {r['solves']} deflated runs, {r['seconds']:.1f} s; "
                    f"the profile's stationary points within {r['profile_max_d_difference']:.1e} "
                    f"in d"] for m, r in landscape["models"].items()])
    if modes is not None:
        doc.heading("Stability against non-axisymmetric modes")
        doc.figure(modes["figure"], f"The contact-free Fig. 5g branches (n = {modes['n']}, one "
                   f"mesh) examined for azimuthal modes m = 0 ... {modes['modes']}"
                   + (f" at one point in {modes['every']}" if modes["every"] > 1 else "") + " "
                   "(docs/model.md, section 7e): solid where every mode is stable, dashed where "
                   "the branch is axisymmetrically unstable; red crosses where it is "
                   "axisymmetrically stable but unstable to some m >= 1; grey circles: not "
                   "examined (beside a fold or the constriction limit the modes' "
                   "discretisation has no equilibrium at the same k).")
        rows, before, found, physical = [], [], [], []
        for model, rs in modes["branches"].items():
            for w, r in rs.items():
                f, g = r["first_on_stable"], r["first_unstable_m_ge_1"]
                where = ("none" if f is None else
                         f"m = {f['m']} at k = {f.get('value', f['value_point']):.4f}, "
                         f"d = {f.get('d', f['d_point']):.4f}"
                         + (" (the shape passes through itself)" if r["first_on_stable_crosses"] else ""))
                rows.append([model, w, "; ".join(f"{k:.4f}" for k in r["folds"]) or "-",
                             "none" if g is None else
                             f"m = {g['m']} at k = {g.get('value', g['value_point']):.4f}", where,
                             ("yes" if r["m0_matches"] else "NO") + (
                                 f" ({len(r['m0_mismatches'])} beside a fold)"
                                 if r["m0_mismatches"] and r["m0_matches"] else ""),
                             f"{r['unexamined']} of {r['examined_points']}"])
                if f is not None:
                    found.append((model, w))
                    if not r["first_on_stable_crosses"]:
                        physical.append((model, w))
                if r["before_jump"]:
                    before.append((model, w))
        doc.table(["model", "w", "folds k", "first mode m >= 1 unstable",
                   "... where axisymmetrically stable", "mode 0 = axisymmetric inertia",
                   "points not examined"], rows)
        doc.para("Verdict: " + (
            "no axisymmetrically stable point of these branches is unstable to a mode "
            "m >= 1 up to their ends: non-axisymmetric instabilities do not come before the "
            "jumps in d and do not change which equilibria are observable"
            if not found else
            "axisymmetrically stable points are unstable to a mode m >= 1 on "
            + ", ".join(f"{m} w = {w}" for m, w in found)
            + ("; before the jump in d on " + ", ".join(f"{m} w = {w}" for m, w in before)
               + ": there the axisymmetric equilibrium is not what an embryo would show"
               if before else "; all of them after the jump in d, on the invaginated branch, "
               "so the jumps themselves are unaffected")
            + ("" if physical else "; and every such shape passes through itself, so the "
               "instability concerns contact-free artefacts only"))
            + " (contact-free, the modes examined, one mesh; benchmarks/azimuthal.py checks "
              "two meshes).")
    if solid is not None:
        _solid_report(doc, solid)
    doc.heading("Run time")
    doc.table(["stage", "seconds"], [[k, f"{v:.1f}"] for k, v in timing.items()])
    doc.para("Numbers: results.json beside this report; every solution and branch is saved as "
             "JSON in this folder. The paper's figures are reproduced without contact, as the "
             "paper computed them: past the jumps in d those equilibria can pass through "
             "themselves (their tables count them); the section \"Fig. 5g with contact\" has "
             "the branches that cannot (docs/model.md, section 7b).")
    return doc.write(out)


def reproduce(out: str | Path = "casshell-out", quick: bool = False,
              progress: bool = True) -> dict:
    """Run every stage into ``out``; returns the results written to results.json."""
    st = QUICK if quick else FULL
    out = check_folder(out)  # before any computation: the folders exist and take files
    check_folder(out / "branches")
    timing: dict[str, float] = {}
    with _Stage("Fig. 3 coefficients", timing, progress):
        fig3 = _fig3(out)
    with _Stage("Fig. 5a-f solves", timing, progress):
        fig5 = _fig5(out, st, progress)
    with _Stage("Fig. 5g branches", timing, progress):
        fig5g = _fig5g(out, st, progress)
    with _Stage("fold and Maxwell curves, cusps", timing, progress):
        phase = _phase(out, st, fig5g)
        crit = _critical(phase)
    with _Stage("Fig. 5g with contact", timing, progress):
        contact = _contact(out, st, progress, fig5g, fig5g.pop("_objects"))
        contact["cusp_states"] = _cusp_gaps(crit, st.n_contact)
        contact["critical_with_contact"] = {
            m: _contact_critical_bar(m, crit[m]["w"], st.n_contact, 1e-6 if not st.quick else 1e-4)
            for m, q in contact["cusp_states"].items() if q["min_gap"] < _NEAR_CONTACT}
        contact["verdicts"] = _contact_verdicts(contact, crit, fig5g)
        curves, maxwell, constriction, cusps_t = phase.pop("_draw")  # with where contact starts
        starts = {m: [(float(w), r["first_contact"]["k"]) for w, r in rs.items() if r["first_contact"]]
                  for m, rs in contact["branches"].items()}
        plots.save(fold_curve_diagram(curves, maxwell, constriction, cusps_in=cusps_t,
                                      contact_starts=starts), phase["figure"])
    with _Stage("energy landscape", timing, progress):
        landscape = _landscape(out, st)
    with _Stage("non-axisymmetric modes", timing, progress):
        modes = _modes(out, st, progress)
    with _Stage("3D check of the shell theories", timing, progress):
        solid = _solid(out, st, progress)
    with _Stage("statements", timing, progress):
        statements = _statements(fig3, fig5, fig5g, crit)
    with _Stage("report", timing, progress):
        md, ht = _write_report(out, st, fig3, fig5, fig5g, crit, statements, timing, phase,
                               contact, landscape, modes, solid)
    results = {"settings": asdict(st), "versions": versions(), "platform": platform.platform(),
               "fig3": fig3, "fig5": {k: v for k, v in fig5.items() if k != "_objects"},
               "fig5g": fig5g, "critical_widths": crit, "fold_curves": phase,
               "contact": contact, "landscape": landscape, "modes": modes, "solid3d": solid,
               "statements": statements,
               "timing_seconds": timing, "report": [str(md), str(ht)]}
    write_json(out / "results.json", results)
    return results
