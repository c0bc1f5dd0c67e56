"""`casshell reproduce --quick` end to end: every file, finite numbers that agree with
direct solves."""
import json
import math

import pytest

import casshell
from casshell.app.cli import main


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(d)]) == 0
    return d


def test_every_file_is_written(out):
    for name in ("fig3_coefficients.png", "fig5_shapes_strains.png", "fig5g_bifurcation.png",
                 "fig5g_energy.png", "phase_diagram.png", "fig5g_contact.png",
                 "fig5g_contact_shape.png", "landscape.png", "fig5g_modes.png", "solid3d.png",
                 "report.md",
                 "report.html", "results.json"):
        assert (out / name).stat().st_size > 1000, name
    assert len(list((out / "branches").glob("branch_*.json"))) == 12 + 4  # 4 with contact
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 10
    md = (out / "report.md").read_text()
    for fig in ("fig3_coefficients.png", "fig5_shapes_strains.png", "fig5g_bifurcation.png"):
        assert fig in md


def _finite(obj):
    """No NaN or infinity anywhere (strict JSON writes them as null)."""
    if obj is None:
        return False
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_finite(v) for v in obj)
    if isinstance(obj, float):
        return math.isfinite(obj)
    return True


def test_numbers_finite_and_consistent_with_direct_solves(out):
    res = json.loads((out / "results.json").read_text())
    sols = res["fig5"]["solutions"]
    assert len(sols) == 4
    for key, s in sols.items():
        err = dict(s["error"])
        assert err["method"] in ("romberg-3", "richardson-2")
        if err["method"] == "richardson-2":  # no n/4 level: no quarter_shape_gap (null)
            err.pop("quarter_shape_gap")
        for name in ("value", "best_value", "value2"):  # a solve has no continued parameter
            assert err.pop(name) is None
        assert _finite({**{k: s[k] for k in ("energy", "d", "energy_mesh", "d_mesh",
                                             "energy_split_mesh")}, "error": err})
        assert s["converged"]
        model, kb, w = key.split()
        direct = casshell.solve("volvox", model, n=s["n"],
                                params={"kb": float(kb[3:]), "w": float(w[2:])}, contact=False)
        assert direct.energy_mesh == pytest.approx(s["energy_mesh"], rel=1e-12)
        assert direct.d_mesh == pytest.approx(s["d_mesh"], rel=1e-12)
        assert direct.energy == pytest.approx(s["energy"], rel=1e-12)
        assert direct.d == pytest.approx(s["d"], rel=1e-12)
    crit = res["critical_widths"]
    assert crit["large-bending"]["w"] > crit["classical"]["w"]
    # quick: one mesh, so no error bars (None); every value finite
    assert _finite({m: {k: v for k, v in c.items() if k != "error_estimate"} for m, c in crit.items()})
    cusps = {m: res["fold_curves"]["models"][m]["cusp"] for m in ("classical", "large-bending")}
    assert cusps["large-bending"]["w"] > cusps["classical"]["w"]  # w* > w0* from the cusps
    brackets = {"classical": (0.5, 0.65), "large-bending": (0.55, 0.7)}
    for m, c in cusps.items():  # the cusp is the critical width by the minimum slope
        assert crit[m]["w"] == c["w"] and crit[m]["method"] == "fold-curve cusp"
        cw = casshell.critical_width("volvox", m, n=res["settings"]["n_critical"],
                                     bracket=brackets[m], error_estimate=False,
                                     progress=False, xtol=1e-7)
        assert abs(c["w"] - cw.w) < 1e-6
    for m in cusps:  # the Maxwell curve lies between the fold curves' cusp and beyond
        mc = res["fold_curves"]["models"][m]["maxwell_curve"]
        assert mc["points"] and min(p["w"] for p in mc["points"]) < cusps[m]["w"] + 0.01
        tw = [q["w"] for q in res["fold_curves"]["models"][m]["cusp_in_t"]["cusps"] if "w" in q]
        assert len(tw) >= 5 and all(b > a for a, b in zip(tw[:-1], tw[1:]))
    assert len(res["statements"]) == 11
    assert all(s["numbers"] for s in res["statements"])
    for model in ("classical", "large-bending"):
        for w, b in res["fig5g"]["branches"][model].items():
            assert _finite(b["folds"]) and _finite(b["maxwell"])


def test_contact_consequences_come_from_the_traces(out):
    """The contact stage: every traced point passes the geometric check, contact starts
    above the cusps in d, and the verdicts are the traced numbers'."""
    res = json.loads((out / "results.json").read_text())["contact"]
    def verdict(start):
        return next(v for v in res["verdicts"] if v["statement"].startswith(start))

    rows = [r for rs in res["branches"].values() for r in rs.values()]
    assert all(r["self_intersecting_points"] == 0 and r["min_gap"] > 0 for r in rows)
    assert verdict("no shape traced with contact passes through itself")["verdict"] == "yes"
    gaps = {m: q["min_gap"] for m, q in res["cusp_states"].items()}
    assert len(gaps) == 2
    for m, g in gaps.items():  # a critical width with contact where a cusp (nearly) touches
        assert (m in res["critical_with_contact"]) == (g < 1.5e-3)
    assert verdict("w* > w0* with contact")["verdict"] in ("yes", "no", "open")
    br = casshell.Branch.load(out / "branches" / "branch_contact_classical_w0.8.json")
    assert br.contact["events"] and br.contact["events"][0]["kind"] == "contact"


def test_landscape_section_holds_every_equilibrium_and_its_barriers(out):
    """Both models at w = 0.8, k = 5: deflation's three equilibria (stable, saddle,
    stable, with error bars), the two barriers from the saddle, and the energy along d
    stationary at each of them."""
    import json

    res = json.loads((out / "results.json").read_text())["landscape"]
    for model, r in res["models"].items():
        eqs = r["equilibria"]
        assert [e["n_negative"] for e in eqs] == [0, 1, 0], model
        assert all(e["error"]["d"] is not None and e["error"]["d"] > 0 for e in eqs)
        assert {b["side"] for b in r["barriers"]} == {"below", "above"}
        assert all(b["barrier"] > 0 for b in r["barriers"])
        assert r["profile_max_d_difference"] < 1e-8
    md = (out / "report.md").read_text()
    assert "energy landscape" in md and "landscape.png" in md


def test_modes_section_has_every_branch_and_a_verdict(out):
    res = json.loads((out / "results.json").read_text())["modes"]
    md = (out / "report.md").read_text()
    assert "Stability against non-axisymmetric modes" in md and "Verdict:" in md
    for model in ("classical", "large-bending"):
        assert sorted(res["branches"][model]) == ["0.5", "0.7", "0.9"]  # the full run's widths
        for w, r in res["branches"][model].items():
            assert r["m0_matches"], r["m0_mismatches"]
            assert r["unexamined"] < r["points"] and bool(r["folds"]) == (w != "0.5")
            assert r["first_on_stable"] is None or r["first_on_stable"]["m"] >= 1
    assert res["branches"]["classical"]["0.9"]["first_on_stable"] is not None  # (full run's)


def test_solid_section_compares_both_theories_with_3d(out):
    res = json.loads((out / "results.json").read_text())["solid3d"]
    md = (out / "report.md").read_text()
    assert "The shell theories against the 3D body" in md and "solid3d.png" in md
    assert "from |eta| =" in md or "is not closer to 3D" in md
    for r in res["eta"] + res["thickness"]["0.2"]:
        assert r["stable"] and 0 < r["d3_error"] < 1e-3
        for m in ("classical", "large-bending"):
            assert abs(r[m]["d_error"]) < 2e-2 and abs(r[m]["energy_error_rel"]) < 0.1
    tr = res["along_k"][0]["traces"][0]
    assert tr["points"] and all(p["face_stretch"] < 1 for p in tr["points"])


def test_report_tables_keep_their_columns(out):
    from test_report import table_rows_consistent

    assert table_rows_consistent((out / "report.md").read_text())


def test_quick_report_says_what_it_cannot_decide(out):
    md = (out / "report.md").read_text()
    assert "± nan" not in md and "nan ±" not in md
    assert "failed before" not in md  # the cusp continued in t says why it ends
    # the quick run examines the full run's modes and widths on a coarser mesh, and says so
    assert "on a coarser mesh" in md
