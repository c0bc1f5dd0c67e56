"""The paper's statements checked one by one by ``casshell reproduce``, each with the
numbers behind its verdict."""
from __future__ import annotations

import numpy as np

from ...api import solve
from ...discrete.boxscheme import get_discretisation
from ...problem.models import get_model
from ...problem.scenes import sphere as sphere_scene

__all__ = ["paper_statements"]


def _ok(flag) -> str:
    return "confirmed" if flag else "NOT confirmed"


def paper_statements(fig3, fig5, fig5g, crit) -> list[dict]:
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

    f = 1.25
    disc = get_discretisation(sphere_scene, get_model("large-bending"), 200)
    nodes = np.linspace(0.0, np.pi, 201)
    pv = sphere_scene.vector(sphere_scene.resolve(t=0.15, f=1.0, k0=1.0))
    data = disc.postprocess(nodes, pv, np.concatenate([f * np.sin(nodes), nodes, np.full(200, f)]))
    Ks_exact = float(np.max(np.abs(data["Ks"])))
    Kphi_exact = float(np.max(np.abs(data["Kphi"])))
    Ls = (1 / f - 1.0)  # the alternative strain L_s = ks - k0s (eq:Ls) does not vanish
    sph = [solve("sphere", "large-bending", n=n,
                 params={"t": 0.15, "f": f, "k0": 1 / f}) for n in (200, 400)]
    ratio = np.max(np.abs(sph[0].Ks)) / np.max(np.abs(sph[1].Ks))
    out.append({"statement": "sphere inflation: a pure stretch has Ks = Kphi = 0 (but Ls != 0)",
                "verdict": _ok(Ks_exact < 1e-13 and Kphi_exact < 1e-13 and abs(Ls) > 0.1
                               and all(s.converged for s in sph) and 3.5 < ratio < 4.5),
                "numbers": f"exact sphere of radius f = 1.25: |Ks| = {Ks_exact:.1e}, |Kphi| = "
                           f"{Kphi_exact:.1e}, Ls = {Ls:.3f}; minimiser (sphere scene, k0 = 1/f): "
                           f"max|Ks| = {np.max(np.abs(sph[1].Ks)):.1e} at n = 400, falling "
                           f"{ratio:.2f}x per halving of h (discretisation error), E = {sph[1].energy_mesh:.1e} on the mesh"})
    return out
