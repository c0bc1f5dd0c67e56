"""The architecture's promises: a new energy model is one file; a custom scene can be
traced and analysed on any mesh; no index into the unknowns outside the layout."""
import json
import math
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import casshell
from casshell import viz
from casshell.app.cli import main
from casshell.discrete.layout import Blocks, KKTLayout, Layout

from helpers import stable_gap
from poisson_model import POISSON, PoissonClassical

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))
from custom_scene import cap  # noqa: E402


# ------------------------------------------------------------------ a third energy model
def test_poisson_model_at_one_half_is_the_classical_model():
    """nu = 1/2 is eq:edens2: the same solve to rounding (same strains, same energy)."""
    half = PoissonClassical(0.5)
    a = casshell.solve("volvox", half, n=200, params={"k": 4.0, "w": 0.3}, contact=False)
    b = casshell.solve("volvox", "classical", n=200, params={"k": 4.0, "w": 0.3}, contact=False)
    assert a.converged and b.converged
    assert a.energy == pytest.approx(b.energy, rel=1e-11)
    assert a.d == pytest.approx(b.d, rel=1e-11)


@pytest.mark.parametrize("f, k0", [(1.2, 1.0), (1.0, 2.5)])
def test_poisson_model_sphere_exact(f, k0):
    """Uniform intrinsic geometry: the sphere of radius f with Ks = Kphi = K =
    (1 - f k0)/f^3 is an equilibrium of any isotropic model without coupling, with
    E = 4 pi e2d = 4 pi t^3 Y K^2 / (12 (1 - nu))."""
    t, nu = 0.15, POISSON.nu
    sol = casshell.solve("sphere", POISSON, n=400, params={"t": t, "f": f, "k0": k0}, contact=False)
    assert sol.converged and sol.error.method == "romberg-3"
    K = (1 - f * k0) / f**3
    exact = 4 * math.pi * t**3 * POISSON.Y * K**2 / (12 * (1 - nu))
    assert abs(sol.energy - exact) <= max(3 * sol.error.energy, 1e-12 * exact) + 1e-9 * exact
    assert sol.energy == pytest.approx(exact, rel=1e-8)
    # the shape: the equator at radius f
    i = len(sol.s) // 2
    assert sol.rt[i] == pytest.approx(f, rel=1e-4)


def test_poisson_model_solves_traces_and_analyses():
    """Registered by name: the API, the trace, the analysis and the CLI all take it; the
    branch's points are equilibria (a direct solve at a traced value agrees)."""
    assert casshell.get_model("classical-nu0.3") is POISSON
    br = casshell.trace("volvox", "classical-nu0.3", "k", 0.0, 12.0, n=200,
                        params={"w": 0.8}, levels=1, contact=False)
    assert br.folds, "the nu = 0.3 S-curve has folds at w = 0.8"
    lo, hi = sorted(f.value for f in br.folds[:2])
    mid = 0.5 * (lo + hi)
    eqs = casshell.equilibria_at(br, mid)
    assert len(eqs) == 3 and [e.stable for e in sorted(eqs, key=lambda e: e.d)] == [True, False, True]
    mx = casshell.maxwell_points(br)
    assert len(mx) == 1 and lo < mx[0].value < hi
    at = casshell.equilibria_at(br, mx[0].value)
    stable = sorted(e.energy for e in at if e.stable)
    assert len(stable) == 2 and abs(stable[1] - stable[0]) < 1e-9 * stable[0]
    # a traced point against a direct solve (mesh values of one mesh)
    p = br.points[5]
    sol = casshell.solve("volvox", POISSON, n=200,
                         params={"k": p.value, "w": 0.8}, error_estimate=False, contact=False)
    assert sol.d_mesh == pytest.approx(p.d_mesh, rel=1e-9)
    # the model differs from nu = 1/2: not a relabelled classical model
    cl = casshell.solve("volvox", "classical", n=200,
                        params={"k": p.value, "w": 0.8}, error_estimate=False, contact=False)
    assert abs(cl.d_mesh - sol.d_mesh) > 1e-4


def test_poisson_model_on_the_command_line(capsys):
    import json

    assert main(["solve", "volvox", "--model", "classical-nu0.3", "--n", "200",
                 "--set", "k=2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "classical-nu0.3" and out["converged"]


# ------------------------------------------------------------------ a custom scene
@pytest.fixture(scope="module")
def cap_branches():
    """The cap of examples/custom_scene.py at t = 0.05: an S-curve in kb, traced on the
    default mesh and on another one (uniform, n = 240)."""
    default = casshell.trace(cap, "classical", "kb", 0.0, -40.0, n=200,
                             params={"t": 0.05}, contact=False)
    other = casshell.trace(cap, "classical", "kb", 0.0, -40.0, n=240, params={"t": 0.05},
                           mesh=casshell.MeshSpec(feature_fraction=0.3, pole_grading=2), contact=False)
    return default, other


def test_custom_scene_branch_keeps_scene_and_mesh(cap_branches, tmp_path):
    br, other = cap_branches
    assert br.scene is cap and other.scene is cap
    assert len(other.nodes) == 241 and not np.allclose(other.nodes[::2][:100], br.nodes[:100])
    path = br.save(tmp_path / "cap.json", states=True)
    assert casshell.Branch.load(path).scene is cap  # by its source, custom_scene:cap
    data = json.loads(path.read_text())
    path.write_text(json.dumps({k: v for k, v in data.items() if k != "scene_source"}))
    with pytest.raises(casshell.InputError, match="custom scene 'cap'"):
        casshell.Branch.load(path)
    again = casshell.Branch.load(path, scene=cap)
    assert again.values() == pytest.approx(br.values(), rel=0, abs=0)
    assert casshell.maxwell_points(again)[0].value == pytest.approx(
        casshell.maxwell_points(br)[0].value, rel=1e-12)


@pytest.mark.parametrize("which", [0, 1])
def test_custom_scene_analysis_on_any_mesh(cap_branches, which):
    """Folds, coexisting equilibria and Maxwell points of the cap, on both meshes."""
    br = cap_branches[which]
    assert len(br.folds) == 2
    (f1, f2) = sorted(f.value for f in br.folds)
    # fold location: the tangent's parameter component vanishes there, located to
    # ~1e-10 in kb; the two meshes' folds differ by the discretisation only
    for f in br.folds:
        assert f.n_negative in ((0, 1), (1, 0))
    eqs = casshell.equilibria_at(br, 0.5 * (f1 + f2))
    assert sorted(e.n_negative for e in eqs) == [0, 0, 1]
    assert sum(e.lowest for e in eqs) == 1
    mx = casshell.maxwell_points(br)
    assert len(mx) == 1 and f1 < mx[0].value < f2
    # extrapolated: the stable energies agree within their error bars and the position's
    gap, bar, slope = stable_gap(br, mx[0].value)
    assert abs(gap) <= bar + abs(slope) * mx[0].error.value
    assert mx[0].error.method in ("richardson-2", "romberg-3")


def test_custom_scene_folds_agree_between_meshes(cap_branches):
    a, b = cap_branches
    fa = sorted(f.value for f in a.folds)
    fb = sorted(f.value for f in b.folds)
    assert np.allclose(fa, fb, rtol=2e-3)


def test_custom_scene_plots(cap_branches, tmp_path):
    br, other = cap_branches
    mx = casshell.maxwell_points(br)
    p1 = viz.save(viz.bifurcation_diagram([br, other], maxwell=mx), tmp_path / "cap.png")
    p2 = viz.save(viz.energy_diagram([br], maxwell=mx, relative_to="lowest"), tmp_path / "e.png")
    sol = casshell.solve(cap, "classical", n=200, params={"t": 0.05, "kb": -10.0}, contact=False)
    p3 = viz.save(viz.shape_figure([sol]), tmp_path / "shape.png")
    p4 = viz.save(viz.profile_figure([sol], "Ks"), tmp_path / "ks.png")
    for p in (p1, p2, p3, p4):
        assert p.stat().st_size > 5000


# ------------------------------------------------------------------ the layout
def test_layout_round_trip_and_cells():
    lay = Layout(6)
    x = np.arange(lay.nx, dtype=float)
    u = lay.split(x)
    assert (len(u.rt), len(u.psit), len(u.fs)) == (7, 7, 6)
    assert np.array_equal(lay.join(*u), x)
    # cell i couples rt_i, rt_{i+1}, psit_i, psit_{i+1}, fs_i
    assert np.array_equal(lay.cell_values(x)[:, 2], [u.rt[2], u.rt[3], u.psit[2], u.psit[3], u.fs[2]])
    assert np.array_equal(lay.assemble(np.ones((5, 6))), np.bincount(lay.cell_dofs.ravel(), minlength=lay.nx))
    fixed = np.zeros(lay.nx, bool)
    fixed[list(lay.node_dofs(0)) + list(lay.node_dofs(-1))] = True
    z = KKTLayout(lay, fixed)
    lam = np.arange(6.0) + 100
    zz = z.z_from(x, lam)
    assert np.array_equal(z.x_from(zz, x[fixed]), x) and np.array_equal(z.multipliers(zz), lam)
    b = Blocks(("a", 2), ("b", 1), ("c", 3))
    assert b["c"] == slice(3, 6) and b.row("b") == 2 and b.size == 6
    assert b.flat("b", 4).tolist() == [[8, 9, 10, 11]]


def test_d_gradient_against_finite_differences():
    sol = casshell.solve("volvox", "classical", n=100,
                         params={"k": 3.0}, error_estimate=False, contact=False)
    lay = Layout(100)
    x = lay.join(sol.rt, sol.psit, sol.fs)
    z_end = float(sol.zt[-1])
    d = lambda y: lay.deformed_z(sol.s, y, z_end)[0]
    g = lay.d_gradient(sol.s, x)
    rng = np.random.default_rng(3)
    v = rng.standard_normal(lay.nx)
    eps = 1e-6
    fd = (d(x + eps * v) - d(x - eps * v)) / (2 * eps)
    assert g @ v == pytest.approx(fd, rel=1e-7)


_OFFSET = re.compile(r"(\b2 \* n \+ 2\b|\b3 \* n \+ 2\b|\[: ?n \+ 1\]|\bn \+ 1 ?:|"
                     r"\b36 \* n\b|\b41 \* n\b|out\[\d+:\d+\]|out\[3[0-9]\])")


def test_no_unknown_offsets_outside_the_layout():
    """Indices into the unknown vector and the kernels' stacked rows are the layout's
    business (casshell/discrete/layout.py); nothing else computes them by hand."""
    bad = []
    for path in (ROOT / "casshell").rglob("*.py"):
        if path.name == "layout.py" or "verify" in path.parts:
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if _OFFSET.search(line.split("#")[0]):
                bad.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_no_model_flags_outside_the_models():
    """A model is its class: nothing in the numerical layers asks which model it is by a
    flag or by name (the plots style the two paper models, the report compares them, and
    the sphere scene's closed-form reference solutions are per model)."""
    bad = []
    allowed = {"viz", "app", "models"}
    for path in (ROOT / "casshell").rglob("*.py"):
        if allowed & set(path.parts) or path.name == "sphere.py":
            continue
        text = path.read_text()
        for pat in ("uses_eta", '== "large-bending"', '== "classical"'):
            if pat in text:
                bad.append(f"{path.relative_to(ROOT)}: {pat}")
    assert not bad, "\n".join(bad)


@pytest.mark.slow
def test_poisson_model_gets_fold_curves_deflation_and_stability():
    """The model of one file gets every analysis: its fold curve (with a cusp), deflation
    (the three equilibria of the S-curve, as the trace finds them) and the stability in m
    of each (mode 0: the axisymmetric inertia); at nu = 1/2 its modes are the classical
    model's."""
    fc = casshell.fold_curve("volvox", POISSON, "k", "w", n=200, levels=1, lo=0.55, hi=0.9)
    assert fc.cusp is not None and 0.4 < fc.cusp.value2 < 0.8
    br = casshell.trace("volvox", POISSON, "k", 0.0, 12.0, n=200, params={"w": 0.8}, levels=1,
                        contact=False)
    lo, hi = sorted(f.value for f in br.folds[:2])
    mid = 0.5 * (lo + hi)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", casshell.CasshellWarning)
        eq = casshell.equilibria("volvox", POISSON, n=200, params={"k": mid, "w": 0.8}, levels=1)
    traced = sorted(e.d_mesh for e in casshell.equilibria_at(br, mid))
    assert len(eq) == 3
    assert max(abs(a - b) for a, b in zip(sorted(e.d_mesh for e in eq), traced)) < 1e-6
    for e in eq:
        st = casshell.stability(e, modes=2)
        assert st.modes[0].n_negative == e.n_negative == st.n_negative_axisymmetric
    half = casshell.register(PoissonClassical(0.5))
    a = casshell.solve("volvox", half, n=200, params={"k": 3.0, "w": 0.5}, contact=False)
    b = casshell.solve("volvox", "classical", n=200, params={"k": 3.0, "w": 0.5}, contact=False)
    sa, sb = (casshell.stability(x, modes=2) for x in (a, b))
    for ma, mb in zip(sa.modes, sb.modes):
        np.testing.assert_allclose(ma.eigenvalues, mb.eigenvalues, rtol=1e-8)
