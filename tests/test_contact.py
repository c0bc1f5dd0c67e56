"""Contact: the equations against finite differences, a closed-form pressure, and traces
whose every shape passes the independent geometric check."""
import numpy as np
import pytest

import casshell
from casshell.continuation.contact import ContactSystem
from casshell.continuation.core import Continuer, State
from casshell.continuation.system import ShellSystem
from casshell.discrete.contact import ContactGeometry, Gap
from casshell.discrete.layout import Layout
from casshell.geometry import contact_check, deformed_thickness
from casshell.problem.contact import ContactSpec
from casshell.problem.models import get_model
from casshell.problem.scenes import get_scene
from casshell.problem.scenes.sphere import sphere_in_wall_pressure

from helpers import random_contact_state, sphere_contact_system

SPHERE = get_scene("sphere")


@pytest.mark.parametrize("gaps", [
    [Gap("wall", i) for i in range(1, 16)],
    [Gap("axis", 3), Gap("axis", 5)],
    [Gap("self", 2, 12, 1.0), Gap("self", 3, 11, -1.0), Gap("node", 4, 13)]])
@pytest.mark.parametrize("smoothing", [None, 0.01])
def test_contact_equations_match_finite_differences(gaps, smoothing):
    """J and dF/dmu of the equations with contact against central differences at a
    random state (nonzero forces, multipliers and translation)."""
    base, cs = sphere_contact_system(gaps, smoothing)
    rng = np.random.default_rng(1)
    w = random_contact_state(base, cs, rng)
    w[cs.sPi] += 0.1 * rng.standard_normal(cs.k)
    w[cs.sP] += 1e-3 * rng.standard_normal(cs.k)
    P = cs.evaluate(w)
    J, eps = P.J.toarray(), 1e-6
    Jfd = np.empty_like(J)
    for j in range(cs.size):
        e = np.zeros(cs.size + 1)
        e[j] = eps
        Jfd[:, j] = (cs.evaluate(w + e, False).F - cs.evaluate(w - e, False).F) / (2 * eps)
    e = np.zeros(cs.size + 1)
    e[-1] = eps
    Fmu = (cs.evaluate(w + e).F - cs.evaluate(w - e).F) / (2 * eps)
    assert np.max(np.abs(J - Jfd)) < 1e-6 * np.max(np.abs(J))
    assert np.max(np.abs(P.Fmu - Fmu)) < 1e-6 * max(1.0, np.max(np.abs(P.Fmu)))
    fac = cs.factor(P)  # the banded-plus-border solve against the sparse matrix
    b = rng.standard_normal(cs.size)
    assert np.max(np.abs(P.J @ fac.solve(b) - b)) < 1e-10
    if smoothing is None:  # symmetric: the inertia by Haynsworth equals the eigenvalues'
        assert np.max(np.abs(J - J.T)) < 1e-12
        assert fac.negative() == int(np.sum(np.linalg.eigvalsh(J) < 0))


def test_sphere_in_a_rigid_wall_has_the_closed_form_pressure():
    """A uniformly grown sphere (f = 1.1) held by the wall its undeformed outer face
    touches: it lies on the wall (every gap zero, none of the poles' outside it), it is
    stable, and its contact pressure converges to the closed form at second order."""
    md, t, f = get_model("classical"), 0.1, 1.1
    wall = 1 + t / 2
    exact = sphere_in_wall_pressure("classical", t, f, 1.0, wall)
    errors = []
    for n in (50, 100, 200):
        p = SPHERE.resolve({}, t=t, f=1.0, k0=1.0)
        base = ShellSystem(SPHERE, md, "f", p, n)
        geom = ContactGeometry(base.disc, base.nodes, ContactSpec(self_contact=False, axis=False,
                                                                  wall=wall))
        cs = ContactSystem(base, geom, [Gap("wall", i) for i in range(1, n)])
        x0 = base.disc.initial_guess(base.nodes)
        w = cs.extend(np.append(base.kkt.z_from(x0, np.zeros(base.m)), 1.0))
        st = Continuer(cs, mu_scale=0.2).fixed(State(w, cs.evaluate(w), 0, 0.0), f)
        assert st is not None and cs.check(st.w, st.kkt).ok
        rt, zt = cs.positions(st.w)
        h, _ = geom.thickness(base.pvec(f))
        all_nodes = [Gap("wall", i) for i in range(n + 1)]
        assert np.max(np.abs(geom.gap_values(all_nodes, rt, zt, h))) < 1e-12
        assert np.all(cs.nu_of(st.w) > 0)
        assert cs.n_negative(cs.evaluate(st.w)) == 0
        pr = cs.pressure(st.w)
        i = int(np.argmin(np.abs(base.nodes - np.pi / 2)))
        errors.append(abs(pr[i] / exact - 1))
    assert errors[-1] < 5e-4
    for a, b in zip(errors[:-1], errors[1:]):
        assert 3.5 < a / b < 4.5  # second order


@pytest.fixture(scope="module")
def contact_branch():
    return casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.8}, n=100, levels=1,
                          contact=True, progress=False)


def test_trace_with_contact_never_passes_through_itself(contact_branch):
    """Classical w = 0.8, k = 0..12 (n = 100): the contact-free branch passes through
    itself after the jump; with contact no point does, by the independent geometric
    check on every stored shape; contact starts where the branch turns back in k, and
    the branch in contact is stable."""
    br = contact_branch
    assert br.complete and br.points[-1].value == pytest.approx(12.0)
    free = casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.8}, n=100, levels=1,
                          progress=False, contact=False)
    assert any(p.self_intersects for p in free.points)
    sc, lay = br.scene, Layout(br.n)
    z_end = float(sc.midline(float(br.nodes[-1]))[1])
    for pt, (x, *_rest) in zip(br.points, br.states):
        p = sc.resolve({}, w=0.8, k=pt.value)
        g = sc.evaluate(br.nodes, p)
        h = deformed_thickness(p["t"], g["f0s"], g["f0phi"])
        chk = contact_check(lay.split(x).rt, lay.deformed_z(br.nodes, x, z_end), h)
        assert not chk["self_intersects"] and chk["min_gap"] > -1e-9
    first = br.contact["events"][0]
    assert first["kind"] == "contact" and 5.0 < first["value"] < 5.1
    assert any(abs(f.value - first["value"]) < 1e-3 for f in br.folds)  # it turns back
    after = [p for p in br.points if p.value > 6 and p.d > 1.1]
    assert after and all(p.n_negative == 0 for p in after)
    # the lowest energy switches to the state in contact between the two folds (the
    # branch's own interpolated energies: no contact-free re-solve)
    mx = casshell.maxwell_points(br)
    assert len(mx) == 1 and first["value"] < mx[0].value < br.folds[0].value
    assert mx[0].d_from < 0.8 and mx[0].d_to > 1.1 and mx[0].error.method == "interpolated"


def test_contact_refuses_bad_input():
    with pytest.raises(casshell.InputError, match="wall radius"):
        ContactSpec(wall=-1.0)
    with pytest.raises(casshell.InputError, match="at least one"):
        ContactSpec(self_contact=False, axis=False)
    with pytest.raises(casshell.InputError, match="contact must be"):
        casshell.trace("volvox", "classical", "k", 0.0, 1.0, n=64, levels=1, contact="yes",
                       progress=False)
    with pytest.raises(casshell.InputError, match="must be 1"):
        casshell.trace("volvox", "classical", "k", 0.0, 1.0, n=64, levels=4, contact=True,
                       progress=False)


@pytest.fixture(scope="module")
def two_meshes():
    return casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.8}, n=128, levels=2,
                          contact=True, progress=False)


def test_trace_with_contact_on_two_meshes_has_error_bars(two_meshes):
    """levels=2: the folds, the first contact and the Maxwell point of the branch with
    contact get the difference from n/2 as their error bar, small against their values."""
    br = two_meshes
    assert len(br.levels) == 1 and br.levels[0].n == 64 and len(br.folds) == 2
    for f in br.folds:
        assert f.error.method == "contact-2" and 0 < f.error.value < 0.1
    first = next(e for e in br.contact["events"] if e["kind"] == "contact")
    assert 0 < first["error"]["value"] < 0.1
    (m,) = casshell.maxwell_points(br)
    assert 0 < m.error.value < 0.1
    bars = np.array([p.error.d for p in br.points])  # the points', interpolated from n/2
    assert np.mean(np.isfinite(bars)) > 0.75 and np.nanmax(bars) < 0.1
    assert all(p.error.method == "contact-2" for p in br.points if np.isfinite(p.error.d))


@pytest.mark.slow
def test_two_mesh_error_bars_cover_a_finer_trace(two_meshes):
    """The error bars of the folds, of the first contact and of the points at n = 128
    cover the difference from the same trace at n = 256."""
    fine = casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.8}, n=256, levels=1,
                          contact=True, progress=False)
    assert len(fine.folds) == 2
    for f, g in zip(two_meshes.folds, fine.folds):
        assert abs(f.value - g.value) <= f.error.value
    first = next(e for e in two_meshes.contact["events"] if e["kind"] == "contact")
    other = next(e for e in fine.contact["events"] if e["kind"] == "contact")
    assert abs(first["value"] - other["value"]) <= first["error"]["value"]
    from casshell.continuation.analysis import along_segments

    compared = 0  # the points' bars too (the n = 256 branch interpolated at their k)
    for k, (i, j) in enumerate(two_meshes.segments()):
        for p in two_meshes.points[i:j + 1]:
            hit = [c for c in along_segments(fine, p.value) if c[0] == k]
            if hit and np.isfinite(p.error.d):
                assert abs(p.d - hit[0][2]) <= p.error.d
                compared += 1
    assert compared > 0.7 * len(two_meshes.points)


def test_solve_with_contact_saves_the_thickness_and_the_pressure(tmp_path):
    """`casshell solve ... --contact --out`: a shape without crossing whose file holds
    s, rt, zt, the thickness and the contact pressure, read back by Solution.load."""
    from casshell.app.cli import main

    out = tmp_path / "sol.json"
    assert main(["solve", "volvox", "--model", "classical", "--set", "w=0.8", "--set", "k=8",
                 "--n", "100", "--contact", "--out", str(out)]) == 0
    sol = casshell.Solution.load(out)
    assert sol.converged and not sol.self_intersects and sol.min_gap > 0
    assert sol.contact["in_contact"] >= 1 and sol.contact["force"] > 0
    for a in (sol.s, sol.rt, sol.zt, sol.thickness, sol.contact["pressure"]):
        assert len(a) == 101
    assert np.all(sol.contact["pressure"] >= 0) and np.max(sol.contact["pressure"]) > 0
    again = casshell.solve("volvox", "classical", n=100, params={"w": 0.8, "k": 8}, contact=True)
    assert again.d == pytest.approx(sol.d, abs=1e-12)


def test_trace_into_a_wall_meets_it_where_the_free_sphere_does():
    """The sphere (classical, k0 = 1) grown in f inside a wall of radius 1.06: free, its
    midline radius is f, so its outer face reaches the wall where f + t/(2 f^2) = 1.06;
    the trace with contact meets the wall there, stays stable, and its pressure at
    f = 1.1 is the closed form's to the discretisation error."""
    from scipy.optimize import brentq

    from casshell.continuation.contacttrace import contact_solution

    t, wall = 0.1, 1.06
    br = casshell.trace("sphere", "classical", "f", 1.0, 1.1, n=50,
                        params={"t": t, "k0": 1.0}, levels=1,
                        progress=False, contact=ContactSpec(self_contact=False, axis=False,
                                                            wall=wall))
    assert br.complete
    onset = brentq(lambda f: f + t / (2 * f**2) - wall, 1.0, 1.1)
    first = br.contact["events"][0]
    assert first["kind"] == "contact" and abs(first["value"] - onset) < 1e-3
    assert all(p.n_negative == 0 for p in br.points)
    sol = contact_solution(br, -1)
    assert sol.contact["in_contact"] == 49  # every node off the axis
    i = int(np.argmin(np.abs(sol.s - np.pi / 2)))
    exact = sphere_in_wall_pressure("classical", t, 1.1, 1.0, wall)
    assert abs(sol.contact["pressure"][i] / exact - 1) < 1e-2


def test_trace_with_contact_stops_on_events():
    """stop_when is checked at every point of a trace with contact, as without."""
    from casshell.continuation import events

    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.8}, n=100, levels=1,
                        contact=True, progress=False, stop_when=[events.d_reaches(1.15)])
    assert not br.complete and br.stopped.startswith("d reached 1.15")
    assert br.points[-2].d < 1.15 <= br.points[-1].d
    assert len(br.points) == len(br.states) == len(br.contact["points"])


def _two_cap_scene():
    """The unit sphere with a Volvox-like invagination at both poles, mirror-symmetric
    about the equator (the built-in scene "two-cap"): both caps invaginate and, past
    k = 5.3, their folds press on each other in the plane of the equator."""
    return casshell.get_scene("two-cap")


def _equator_balance(sol, scene, model):
    """The axial force across the equator from the constitutive law: the equator's
    tangent is axial (mirror symmetry), so moving the half beyond it by dz along the
    axis stretches the equator's meridian alone (rt' = fs cos psit = 0 there, K_s and
    e_phi do not depend on fs): F = 2 pi r (d e2d / d e_s) / f0s, taken at the two
    midpoints beside the equator node (their mean is second-order accurate)."""
    import math

    import casadi as ca

    es = ca.SX.sym("es")
    c, out = len(sol.s) // 2, []
    for i in (c - 1, c):
        f0s = float(scene.intrinsic(sol.sm[i], sol.params)[0])
        dens = model.density(es, sol.ephi[i], sol.Ks[i], sol.Kphi[i], sol.params["t"], sol.eta[i])
        de = float(ca.Function("de", [es], [ca.gradient(dens, es)])(sol.es[i]))
        out.append(2 * math.pi * math.sin(sol.sm[i]) * de / f0s)
    return float(np.mean(out))


def test_symmetric_self_contact_force_balances_the_equator_tension():
    """Two mirror-image folds pressed on each other: the shape stays mirror-symmetric
    (although each gap is one-sided, node against the part after it), the contact is
    one ring at mirror-image nodes with an axial force, and that force equals the
    tension the equator carries (the balance of the half beyond it), to the
    discretisation error, which falls at second order."""
    from casshell.continuation.contacttrace import contact_solution

    scene, model = _two_cap_scene(), get_model("classical")
    rel = []
    for n in (120, 240):
        br = casshell.trace(scene, model, "k", start=0.0, stop=8.0, n=n, contact=True)
        assert br.complete, br.stopped
        assert [e["kind"] for e in br.contact["events"]][:1] == ["contact"]
        assert 5.2 < br.contact["events"][0]["value"] < 5.4
        assert all(p.min_gap > -1e-8 and not p.self_intersects for p in br.points)
        sol = contact_solution(br, -1)
        c = n // 2
        assert np.max(np.abs(sol.rt - sol.rt[::-1])) < 1e-7
        assert np.max(np.abs(sol.zt + sol.zt[::-1] - 2 * sol.zt[c])) < 1e-7
        (kind, i, j, force), = [g for g in sol.contact["gaps"] if g[3] > 1e-4]
        assert i + j == n and i < c  # the fold of one half pressed on the other's
        X = np.array([sol.rt[i] - sol.rt[j], sol.zt[i] - sol.zt[j]])
        assert abs(X[0]) < 1e-6 * abs(X[1])  # the force is along the axis
        assert sol.n_negative == 0
        rel.append(abs(force - _equator_balance(sol, scene, model)) / force)
    assert rel[1] < 4e-3 and rel[0] / rel[1] > 3.0, rel


def test_equilibria_on_a_branch_with_contact_are_interpolated(two_meshes):
    """Between the folds of the branch with contact (k = 5.06 ... 5.76) three equilibria
    coexist: interpolated along its own segments (never re-solved without contact),
    stable, unstable, stable in d order, with the n/2 difference as error bar; the one
    in contact agrees with a solve with contact at that k within its bar."""
    br = two_meshes
    k = 0.5 * (br.folds[0].value + br.folds[1].value)
    eqs = sorted(casshell.equilibria_at(br, k), key=lambda e: e.d)
    assert [e.n_negative for e in eqs] == [0, 1, 0]
    assert all(e.error.method == "interpolated, contact-2" and 0 < e.error.d < 0.05 for e in eqs)
    assert not any(e.self_intersects for e in eqs) and sum(e.lowest for e in eqs) == 1
    solved = casshell.solve("volvox", "classical", n=128, params={"w": 0.8, "k": k}, contact=True,
                            error_estimate=False)
    first = eqs[0]  # the continuation from k = 0 reaches k first on the upper branch
    assert abs(solved.d - first.d) < 1e-3 and abs(solved.energy - first.energy) < 1e-4


def test_closed_shells_get_contact_where_the_contact_free_result_crosses():
    """The default (contact=None) for a closed shell: a trace that stays clear of contact
    is the contact-free one, unchanged; one whose contact-free shapes cross is traced
    again with contact (two meshes), and says why; a solve likewise; contact=False
    keeps the crossing result."""
    kw = dict(n=128, params={"w": 0.8}, progress=False)
    clear = casshell.trace("volvox", "classical", "k", 0.0, 3.0, levels=1, **kw)
    free = casshell.trace("volvox", "classical", "k", 0.0, 3.0, levels=1, contact=False, **kw)
    assert clear.contact is None and np.array_equal(clear.column("d"), free.column("d"))
    br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, **kw)
    assert br.contact is not None and "pass through" in br.contact["auto"]
    assert len(br.levels) == 1 and br.levels[0].n == 64
    assert br.complete and not any(p.self_intersects or p.interpenetrates for p in br.points)
    sol = casshell.solve("volvox", "classical", n=128, params={"w": 0.8, "k": 8.0})
    assert sol.contact is not None and "solved with contact" in sol.message
    assert not sol.self_intersects and sol.error.method == "contact-2"
    bare = casshell.solve("volvox", "classical", n=128, params={"w": 0.8, "k": 8.0}, contact=False)
    assert bare.contact is None and (bare.self_intersects or bare.interpenetrates)
    assert abs(sol.d - br.points[-1].d) < 1e-9  # the same continuation, the same end
    # a trace that starts from a crossing shape cannot be redone with contact: contact-free,
    # with a warning; one that asks where it first crosses stops there, contact-free
    with pytest.warns(casshell.CasshellWarning, match="clear of contact"):
        late = casshell.trace("volvox", "classical", "k", 10.0, 12.0, n=64,
                              params={"w": 0.8}, levels=1,
                              progress=False)
    assert late.contact is None and late.points[0].self_intersects
    from casshell.continuation import events

    touch = casshell.trace("volvox", "classical", "k", 0.0, 12.0, levels=1,
                           stop_when=[events.self_intersects()], **kw)
    assert touch.contact is None and "passes through itself" in touch.stopped


def test_a_solve_with_contact_says_where_its_branch_folded():
    """The solve with contact is the end of a continuation from k = 0: where that branch
    folds on the way, the result says so (several equilibria coexist between the folds),
    with the fold values of the trace; a branch without folds says nothing of them."""
    sol = casshell.solve("volvox", "classical", n=100, params={"k": 8.0, "w": 0.8}, contact=True,
                         error_estimate=False)
    br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, n=100, params={"w": 0.8},
                        contact=True, levels=1, progress=False)
    assert len(br.folds) == 2
    assert "folds at k = " + ", ".join(f"{f.value:.6g}" for f in br.folds) in sol.message
    low = casshell.solve("volvox", "classical", n=100, params={"k": 8.0, "w": 0.5},
                         contact=True, error_estimate=False)
    assert "folds at" not in low.message


def test_smoothed_pressure_keeps_every_force_and_is_the_nodal_one_on_coarse_meshes():
    """smoothed_pressure spreads each ring force over the nodes by a Gaussian in s and
    keeps it whole (its pressures times the nodes' areas sum to the forces, at the ends
    too); on a mesh much coarser than the width each force stays on its node (the
    nodal pressure); on a fine one the force per unit s is the Gaussian mollification
    of the forces."""
    from casshell.discrete.contact import node_areas, smoothed_pressure

    s = np.linspace(0.0, np.pi, 801)
    rt, zt = np.sin(s), -np.cos(s)
    area = node_areas(rt, zt)
    rng = np.random.default_rng(3)
    idx = np.array([1, 300, 305, 420, 799])
    F = rng.uniform(0.1, 1.0, len(idx))
    for width in (1e-4, 0.02, 0.3):
        p = smoothed_pressure(s, rt, zt, s[idx], F, width)
        assert np.all(p >= 0)
        assert np.sum(p * area) == pytest.approx(F.sum(), rel=1e-12)
    coarse = smoothed_pressure(s, rt, zt, s[idx], F, 1e-4)
    nodal = np.zeros(len(s))
    nodal[idx] = F
    assert np.allclose(coarse, nodal / area, rtol=1e-12, atol=0)
    width = 0.02
    fine = smoothed_pressure(s, rt, zt, s[idx], F, width)
    inner = (s > 0.5) & (s < 2.5)
    density = fine * area / np.gradient(s)  # the force per unit s at the nodes
    gauss = np.exp(-0.5 * ((s[:, None] - s[idx][None, 1:4]) / width) ** 2) @ F[1:4]
    gauss /= np.sqrt(2 * np.pi) * width
    assert np.max(np.abs(density - gauss)[inner]) < 1e-6 * np.max(gauss)


@pytest.fixture(scope="module")
def volvox_contact_ends():
    """The ends of traces with contact (volvox, classical, w = 0.8, k = 0 .. 8, one
    mesh) on n = 200, 400 and 800."""
    from casshell.continuation.contacttrace import contact_solution

    out = {}
    for n in (200, 400, 800):
        br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, params={"w": 0.8}, n=n,
                            levels=1, contact=True, progress=False)
        assert br.complete
        out[n] = contact_solution(br, -1)
    return out


def test_contact_pressure_converges_with_the_mesh(volvox_contact_ends):
    """Issue 29, item 6: the reported contact pressure (the ring forces smoothed in s,
    the same on every mesh) converges between n and 2n on the contact zone at a
    measured order above 1 (n = 200, 400, 800; the nodal one does not, and
    benchmarks/contact_pressure.py measures both up to n = 1600), keeps the total
    force, and lies between the nodal pressure's extremes."""
    from casshell.discrete.contact import node_areas

    sols = volvox_contact_ends

    def diff(a, b):  # at a's nodes (the nested meshes' common nodes), over the zone
        sa, sb = np.asarray(a.s), np.asarray(b.s)
        j = np.searchsorted(sb, sa)
        assert np.allclose(sb[j], sa, atol=1e-12)
        pa, pb = a.contact["pressure"], b.contact["pressure"][j]
        zone = (pa > 1e-3 * pb.max()) | (pb > 1e-3 * pb.max())
        return np.max(np.abs(pa - pb)[zone]) / b.contact["pressure"].max()

    e1, e2 = diff(sols[200], sols[400]), diff(sols[400], sols[800])
    assert e2 < 0.15 and np.log2(e1 / e2) > 1.0, (e1, e2)
    for sol in sols.values():
        c = sol.contact
        area = node_areas(np.asarray(sol.rt), np.asarray(sol.zt))
        assert np.sum(c["pressure"] * area) == pytest.approx(c["force"], rel=1e-10)
        assert c["pressure_width"] > 0
        assert c["pressure"].max() <= c["nodal_pressure"].max()


def test_a_trace_with_contact_on_three_meshes_takes_the_larger_difference():
    """levels=3 with contact: n, n/2 and n/4; every fold, the first contact and the end
    point get the larger of the differences between consecutive meshes (contact-3),
    never less than the difference from n/2 alone (contact-2)."""
    br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, params={"w": 0.8}, n=256,
                        levels=3, contact=True, progress=False)
    assert br.complete and [lv.n for lv in br.levels] == [128, 64]
    coarse, quarter = br.levels
    assert len(br.folds) == len(coarse.folds) == len(quarter.folds) == 2
    for f, g, q in zip(br.folds, coarse.folds, quarter.folds):
        assert f.error.method == "contact-3"
        assert f.error.value == pytest.approx(max(abs(f.value - g.value), abs(g.value - q.value)),
                                              rel=1e-12)
    end, c, q = br.points[-1], coarse.points[-1], quarter.points[-1]
    assert end.value == c.value == q.value == 8.0
    assert end.error.method == "contact-3"
    assert end.error.d == pytest.approx(max(abs(end.d - c.d), abs(c.d - q.d)), rel=1e-9)
    first = [next(e for e in b.contact["events"] if e["kind"] == "contact") for b in (br, coarse, quarter)]
    assert first[0]["error"]["method"] == "contact-3"
    assert first[0]["error"]["value"] >= abs(first[0]["value"] - first[1]["value"])


@pytest.mark.slow  # n = 800, about 30 s
def test_a_fine_trace_with_contact_settles_where_a_pair_closed_behind_nearer_ones():
    """Classical w = 0.9, k = 0 .. 12 on n = 800: a node-segment pair the candidate search
    had left behind a node's nearer pairs closes (by about 2e-5 of the thickness) while
    other nodes slide onto new segments; the rebuild takes it in, and the trace reaches
    k = 12 (it stopped at k = 11.57, "the contact candidates do not settle"), clear of
    itself at every point, with the energy of n = 400 to its error."""
    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.9}, n=800,
                        levels=1, contact=True, progress=False)
    assert br.complete, br.stopped
    assert min(p.min_gap for p in br.points) > -1e-8 and not any(p.self_intersects for p in br.points)
    coarse = casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.9}, n=400,
                            levels=1, contact=True, progress=False)
    assert abs(br.points[-1].energy - coarse.points[-1].energy) < 1e-4


def test_a_gap_taken_in_already_in_contact_makes_a_contact_event_and_a_sliding_node_none():
    """Contact events where the candidates were rebuilt between two points: a gap that
    is a candidate at the second point only and in contact there, its node touching
    nowhere at the first, is a contact (at the second point, with the bracket); a node
    that slides from one segment's gap to the next one's, in contact at both points,
    makes no event; gaps at both points still cross by interpolation."""
    from types import SimpleNamespace

    from casshell.continuation.contacttrace import _events

    pts = [SimpleNamespace(value=v, d=dv) for v, dv in ((1.0, 0.1), (1.1, 0.2), (1.2, 0.3))]
    br = SimpleNamespace(points=pts)
    info = [{"gaps": {("self", 5, 40): (1e-3, 1e-6), ("self", 9, 30): (1e-6, 1e-2)}},
            {"gaps": {("self", 5, 40): (1e-3, 1e-6), ("self", 9, 31): (1e-6, 1e-2),
                      ("self", 12, 20): (1e-6, 1e-2)}},
            {"gaps": {("self", 5, 40): (1e-6, 1e-2), ("self", 9, 31): (1e-6, 1e-2),
                      ("self", 12, 20): (1e-6, 1e-2)}}]
    ev = _events(br, info)
    assert [(e["kind"], e["gap"][1]) for e in ev] == [("contact", 12), ("contact", 5)]
    assert ev[0]["value"] == 1.1 and ev[0]["bracket"] == [1.0, 1.1]
    assert 1.1 < ev[1]["value"] < 1.2 and "bracket" not in ev[1]


@pytest.mark.slow  # n = 1600, about 20 s
def test_the_first_contact_does_not_depend_on_where_the_trace_ends():
    """Classical w = 0.8 on n = 1600: the traces to k = 6 and to k = 8 find the first
    contact at the lower fold alike (the trace to k = 6 put it at k = 5.0697, 0.02 away,
    where the gap that first touched had entered the candidates already in contact):
    within the spacing of the points that bracket each (an event is located between
    two points; the traces' steps differ, being relative to their spans), and that
    within 2e-3, ten times closer than the old error."""
    firsts = []
    for k in (6.0, 8.0):
        br = casshell.trace("volvox", "classical", "k", 0.0, k, params={"w": 0.8}, n=1600,
                            levels=1, contact=True, progress=False)
        first = next(e for e in br.contact["events"] if e["kind"] == "contact")
        assert abs(first["value"] - br.folds[-1].value) < 1e-3
        i = first["after"]
        firsts.append((first["value"], abs(br.points[i].value - br.points[i - 1].value)))
    (a, da), (b, db) = firsts
    assert abs(a - b) <= da + db and da + db < 2e-3


@pytest.mark.slow  # n = 1600, about 6 min
def test_a_trace_with_contact_on_n_1600_opens_a_closed_candidate_the_large_force_did_not():
    """Classical w = 0.9, k = 0 .. 12 on n = 1600 (about 200 gaps): a candidate taken in
    closed at a rebuild, which the polish from the large smoothed force did not open,
    is opened from the largest force in contact (the trace stopped at k = 11.82, "no
    solution after the contact candidates changed"); every point clear of itself."""
    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, params={"w": 0.9}, n=1600,
                        levels=1, contact=True, progress=False)
    assert br.complete, br.stopped
    assert min(p.min_gap for p in br.points) > -1e-8 and not any(p.self_intersects for p in br.points)
