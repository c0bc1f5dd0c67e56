"""The report of ``casshell reproduce`` (report.md and report.html): every stage's
figures, tables and verdicts."""
from __future__ import annotations

import math
from pathlib import Path

from ...results import _num, versions
from ..report import Document
from .extensions import closer
from .settings import FULL, Settings

__all__ = ["write_report"]


def pm(value: float, error, fmt: str = ".6f") -> str:
    """``value ± error``, or the value with "(one mesh: no error bar)" where the error
    is not a finite number (a --quick run computes some values on one mesh)."""
    e = _num(error)
    if e is None or e != e or e in (float("inf"), float("-inf")):
        return f"{value:{fmt}} (one mesh: no error bar)"
    return f"{value:{fmt}} ± {e:.1e}"


def solid_report(doc, solid: dict) -> None:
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
                     closer(r, "d_error"), closer(r, "energy_error_rel")])
    doc.table(["k", "t", "max abs eta", "d (3D)", "E (3D)", "3D discrete inertia",
               "classical: d - d3, (E - E3)/E3", "large-bending: d - d3, (E - E3)/E3",
               "closer in d", "closer in E"], rows)
    eta = solid["eta"]
    for key, what in (("energy_error_rel", "E"), ("d_error", "d")):
        better = [closer(r, key) == "large-bending" for r in eta]
        tail = next((i for i in range(len(eta)) if all(better[i:])), None)
        if all(closer(r, key).startswith("neither") for r in eta):
            doc.para(f"At t = 0.15 (w = 0.2), in {what}: these meshes cannot tell which theory "
                     f"is closer to 3D (at every |eta| computed the difference is within the "
                     f"error bars; the full run decides it).")
            continue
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
                 + ("".join(f"; the 3D states fold at k = {f['value']:.3f} (d = {f['d']:.4f}, "
                            f"smallest face stretch {f['smallest_stretch']:.3f}): the inner face "
                            f"collapses within an element there, so the smooth states end (on "
                            f"this mesh; docs/model.md 7f)" for f in tr.get("folds", [])[:1]))
                 + f". The shell theories: {jumps}"
                 + ("" if not c or not any(folds.values()) else
                    "; the 3D body reaches the creasing stretch " + (
                        "before the jumps" if all(not f or c["value"] < f[0] for f in folds.values())
                        else "after the jumps" if all(not f or c["value"] > f[0] for f in folds.values())
                        else "between the two theories' jumps"))
                 + ".")


def _modes_scope(st: Settings, modes: dict) -> str:
    """What a run that examines fewer widths, modes or points than the full one cannot
    decide (empty for the full run's scope)."""
    widths = sorted({float(w) for rs in modes["branches"].values() for w in rs})
    full = sorted(FULL.modes_widths)
    if widths == full and modes["modes"] >= FULL.modes and modes["every"] <= FULL.modes_every:
        if modes["n"] < FULL.n_modes:
            return (f" This run examines the full run's widths and modes on a coarser mesh "
                    f"(n = {modes['n']}, the full run's {FULL.n_modes}): the k of a first "
                    f"instability moves with the mesh.")
        return ""
    return (f" This run examines w = {', '.join(f'{w:g}' for w in widths)}, m <= "
            f"{modes['modes']}, one point in {modes['every']} (the full run: w = "
            f"{', '.join(f'{w:g}' for w in full)}, m <= {FULL.modes}, one point in "
            f"{FULL.modes_every}): it cannot decide the verdict on the widths and modes it "
            f"does not examine.")


def write_report(out: Path, st: Settings, fig3, fig5, fig5g, crit, statements, timing, wall,
                  phase=None, contact=None, landscape=None, modes=None, solid=None):
    doc = Document("casshell: Volvox invagination (Haas & Goldstein 2021, section IV)")
    doc.para(f"Generated by casshell {versions()['casshell']} (CasADi {versions()['casadi']}, "
             f"IPOPT {versions()['ipopt']}) in {wall:.0f} s"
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
    rows = [[m, pm(c['w'], c['error_estimate'].get('w'), '.7f'),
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
                cells.append("-" if p is None else pm(p['k'], p['error']['k']))
            rows.append([m] + cells + [", ".join(f"{e['reason']} at w = {e['value2']:.4f}"
                                                 for e in r["ends"] if e["piece"] == 0)])
        doc.table(["model", "Maxwell k at w = 0.6", "0.7", "0.8", "0.9",
                   "fold curve through the cusp ends"], rows)
        rows = []
        for m, r in phase["models"].items():
            for q in r["cusp_in_t"]["cusps"]:
                if "w" in q:
                    rows.append([m, f"{q['t']:g}", pm(q['w'], q['error']['w'], '.7f'),
                                 f"{q['k']:.5f}"])
                else:
                    rows.append([m, f"{q['t']:g}", "none: the continuation in t ended (below)", "-"])
        doc.table(["model", "t", "cusp w", "cusp k"], rows)
        for m, r in phase["models"].items():
            doc.para(f"{m}: the cusp continued in t ends " + "; ".join(
                f"{e['side']}: " + ("at the last value asked for" if e["reason"] == "range"
                                       else e["reason"]) for e in r["cusp_in_t"]["ends"]) + ".")
        if phase["w_star_minus_w0_star"]:
            q = phase["w_star_minus_w0_star"]
            doc.para(f"w* - w0* = {pm(q['value'], q['error'], '.7f')} (large-bending minus "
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
        width = sh.get("pressure_width", 0.02)
        resolved = sh.get("spacing", 0.0) <= width
        doc.figure(contact["shape_figure"], f"The classical shape in contact at w = {sh['w']:g}, "
                   f"k = {sh['k']:g} (the end of its branch, n = {sh.get('n', contact['n'])}): "
                   f"d = {sh['d']:.5f}, "
                   f"{sh['in_contact']} node(s) in contact, total ring force {sh['force']:.4g}; "
                   "the contact pressure along s: the ring forces smoothed by a Gaussian "
                   f"of width {width:g} in s (a line; it converges "
                   "with the mesh), over each node's ring force per area (circles; "
                   "concentrated where the zone ends, as for a bending-dominated sheet "
                   "pressed on another, and not converging node by node)"
                   + ("." if resolved else
                      f"; the mesh's spacing there ({sh.get('spacing', math.nan):.3g}) is "
                      "above the width, so each force stays on its node and the line "
                      "is not yet the converged profile."))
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
              "two meshes)." + _modes_scope(st, modes))
    if solid is not None:
        solid_report(doc, solid)
    doc.heading("Run time")
    doc.table(["stage", "seconds"], [[k, f"{v:.1f}"] for k, v in timing.items()]
              + [["whole run (wall clock; independent stages run in parallel)", f"{wall:.1f}"]])
    doc.para("Numbers: results.json beside this report; every solution and branch is saved as "
             "JSON in this folder. The paper's figures are reproduced without contact, as the "
             "paper computed them: past the jumps in d those equilibria can pass through "
             "themselves (their tables count them); the section \"Fig. 5g with contact\" has "
             "the branches that cannot (docs/model.md, section 7b).")
    return doc.write(out)
