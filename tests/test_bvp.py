"""Tests of the independent Euler-Lagrange (solve_bvp) solver, casshell.verify.bvp."""
from __future__ import annotations

import math

import numpy as np
import pytest

from casshell.errors import SolverError
from casshell.problem.models import get_model
from casshell.problem.scenes import sphere, volvox
from casshell.verify.bvp import (continue_el, extrapolate_regular, pole_analysis, resultants,
                                 shell_resultants, solve_el, stiffness_matrix)

MODELS = ("classical", "large-bending")


# --------------------------------------------------------------------------- energy density
def _random_strains(rng, n=200):
    es, ephi = rng.normal(0, 0.1, (2, n))
    Ks, Kphi = rng.normal(0, 3.0, (2, n))
    eta = rng.uniform(-0.99, 0.99, n)
    t = rng.uniform(0.05, 0.3, n)
    return es, ephi, Ks, Kphi, t, eta


@pytest.mark.parametrize("name", MODELS)
def test_quadratic_form_is_the_model_density(name):
    rng = np.random.default_rng(1)
    es, ephi, Ks, Kphi, t, eta = _random_strains(rng)
    ref = get_model(name).evaluate(es, ephi, Ks, Kphi, t, eta)
    got = resultants(name, es, ephi, Ks, Kphi, t, eta)
    for k in ("stretch", "couple", "bend", "total"):
        scale = np.abs(ref["stretch"]) + np.abs(ref["bend"]) + 1e-300
        assert np.max(np.abs(got[k] - ref[k]) / scale) < 1e-12, k


@pytest.mark.parametrize("name", MODELS)
def test_resultants_against_finite_differences(name):
    """n_s, n_phi, m_s, m_phi = d e2d / d(es, ephi, Ks, Kphi), checked by central
    differences of casshell.models' density and against its AD resultants."""
    rng = np.random.default_rng(2)
    model = get_model(name)
    es, ephi, Ks, Kphi, t, eta = _random_strains(rng)
    X = np.array([es, ephi, Ks, Kphi])
    got = resultants(name, *X, t, eta)
    ad = model.evaluate(*X, t, eta)
    for i, k in enumerate(("n_s", "n_phi", "m_s", "m_phi")):
        h = 1e-6 * (1 + np.abs(X[i]))
        Xp, Xm = X.copy(), X.copy()
        Xp[i] += h
        Xm[i] -= h
        fd = (model.evaluate(*Xp, t, eta)["total"] - model.evaluate(*Xm, t, eta)["total"]) / (2 * h)
        scale = np.max(np.abs(stiffness_matrix(name, t, eta)[i]), axis=0) * (1 + np.abs(X).max(0))
        assert np.max(np.abs(got[k] - fd) / scale) < 1e-8, k
        assert np.max(np.abs(got[k] - ad[k]) / scale) < 1e-13, k


def test_shell_resultants_definitions():
    """eq:NMB: N_s = n_s/(fphi f0s), N_phi = n_phi/(fs f0phi), M_s = m_s/(fphi f0s^2 f0phi),
    M_phi = m_phi/(fs f0s f0phi^2), T = -N_s tan psit."""
    es, ephi, Ks, Kphi, eta, t, f0s, f0p, psi = 0.03, -0.02, 1.5, -0.7, 0.3, 0.15, 0.8, 0.9, 0.4
    n = resultants("large-bending", es, ephi, Ks, Kphi, t, eta)
    R = shell_resultants("large-bending", es=es, ephi=ephi, Ks=Ks, Kphi=Kphi, t=t, eta=eta,
                         f0s=f0s, f0phi=f0p, psit=psi)
    fs, fphi = f0s * (1 + es), f0p * (1 + ephi)
    assert R["N_s"] == pytest.approx(n["n_s"] / (fphi * f0s), rel=1e-14)
    assert R["N_phi"] == pytest.approx(n["n_phi"] / (fs * f0p), rel=1e-14)
    assert R["M_s"] == pytest.approx(n["m_s"] / (fphi * f0s**2 * f0p), rel=1e-14)
    assert R["M_phi"] == pytest.approx(n["m_phi"] / (fs * f0s * f0p**2), rel=1e-14)
    assert R["T"] == pytest.approx(-R["N_s"] * math.tan(psi), rel=1e-14)


def test_analytic_jacobian():
    """The solver's analytic Jacobian of the right-hand side against central differences."""
    from casshell.verify.bvp import _Problem

    p = volvox.resolve(kb=-8, w=0.5)
    x = np.linspace(0.01, math.pi - 0.01, 60)
    rng = np.random.default_rng(3)
    Y = np.array([np.sin(x) * (1 + 0.1 * rng.random(60)), x + 0.1 * rng.random(60),
                  0.01 * rng.random(60), 0.001 * rng.random(60)])
    for name in MODELS:
        prob = _Problem(volvox, get_model(name), p)
        y = prob.unphys(x, Y)
        J = prob.fun_jac(x, y)
        Jn = np.zeros_like(J)
        for j in range(y.shape[0]):
            dy = np.zeros_like(y)
            dy[j] = 1e-6
            Jn[:, j] = (prob.fun(x, y + dy) - prob.fun(x, y - dy)) / 2e-6
        assert np.max(np.abs(J - Jn)) < 1e-9 * np.max(np.abs(J))


# --------------------------------------------------------------------------- pole analysis
def _indicial_roots(C, f0s, f0p):
    """Roots of det P(lam) = 0 from the local energy 1/2 s w.M.w, w = (u', u/s, v', v/s),
    u = a s^lam, v = b s^lam: lam (Mq)_0 = (Mq)_1, lam (Mq)_2 = (Mq)_3, q = (lam a, a,
    lam b, b).  Independent of the first-order matrix A of the solver."""
    D = np.diag([1 / f0s, 1 / f0p, 1 / (f0s**2 * f0p), 1 / (f0s * f0p**2)])
    M = D @ C @ D

    def P(lam):
        qa = np.array([lam, 1, 0, 0])
        qb = np.array([0, 0, lam, 1])
        cols = []
        for q in (qa, qb):
            Mq = M @ q
            cols.append([lam * Mq[0] - Mq[1], lam * Mq[2] - Mq[3]])
        return np.linalg.det(np.array(cols).T)

    lams = np.linspace(-3, 3, 7)          # det P is a quartic: interpolate it exactly
    coef = np.polyfit(lams, [P(x) for x in lams], 4)
    return np.sort(np.roots(coef).real)


def test_pole_exponents():
    p = volvox.resolve(kb=-2, w=0.2)
    expected = {0: (0.9079174, 1.0928657), 1: (0.94091103, 1.05940715)}
    for end in (0, 1):
        pc = pole_analysis(volvox, "classical", p, end)
        np.testing.assert_allclose(pc.exponents, [-1, -1, 1, 1], atol=1e-12)
        pa = pole_analysis(volvox, "large-bending", p, end)
        lam = np.real(pa.exponents)
        np.testing.assert_allclose(lam[2:], expected[end], rtol=1e-6)
        np.testing.assert_allclose(lam[:2], -lam[2:][::-1], rtol=1e-10)   # +-lam pairs
        np.testing.assert_allclose(lam, _indicial_roots(pa.C, pa.f0s, pa.f0phi), rtol=1e-8)
        # the particular solution is the intrinsic state (zero strains) at these poles
        np.testing.assert_allclose(pa.strains_of_g(pa.g_p), 0, atol=1e-12)


# --------------------------------------------------------------------------- sphere
def test_sphere_exact_solution_classical():
    t, f, k0 = 0.15, 1.2, 1.0
    r = solve_el(sphere, "classical", dict(t=t, f=f, k0=k0))
    K = (1 - f * k0) / f**3
    E = 2 * math.pi * t**3 * K**2
    assert r.success
    assert r.energy == pytest.approx(E, rel=1e-9)
    assert r.energy_quadrature == pytest.approx(E, rel=1e-9)
    assert r.energy_split["stretch"] == pytest.approx(0, abs=1e-9 * E)
    assert r.energy_split["bend"] == pytest.approx(E, rel=1e-9)
    assert r.d == pytest.approx(2 - 2 * f, abs=1e-9)
    s = r.s
    np.testing.assert_allclose(r.rt, f * np.sin(s), atol=1e-8)
    np.testing.assert_allclose(r.psit, s, atol=1e-8)
    np.testing.assert_allclose(r.zt, -f * np.cos(s) + (1 - f), atol=1e-8)
    far = (s > 0.05) & (s < math.pi - 0.05)     # O(sigma^2) pointwise errors near the poles
    np.testing.assert_allclose(r.fs[far], f, atol=1e-8)
    np.testing.assert_allclose(r.fs, f, atol=1e-6)


def test_sphere_pure_stretch_large_bending():
    r = solve_el(sphere, "large-bending", dict(t=0.15, f=1.2, k0=1 / 1.2))
    assert abs(r.energy) < 1e-14
    np.testing.assert_allclose(r.rt, 1.2 * np.sin(r.s), atol=1e-9)


def test_free_edge_hemisphere():
    """A free edge (natural conditions H = Q = 0): the pure-stretch hemisphere is exact."""
    import casadi as ca

    from casshell.problem.scene import FREE, POLE, Param, Scene

    hemi = Scene(name="hemi", length=math.pi / 2,
                 midline=lambda s: (ca.sin(s), -ca.cos(s), s),
                 intrinsic=lambda s, p: (p["f"] + 0 * s, p["f"] + 0 * s, p["k0"] + 0 * s,
                                         p["k0"] + 0 * s),
                 params=(Param("t", 0.15, "t", lower=0), Param("f", 1.2, "f", lower=0),
                         Param("k0", 1 / 1.2, "k0")), ends=(POLE, FREE))
    for name in MODELS:
        r = solve_el(hemi, name, {})
        assert abs(r.energy) < 1e-15
        np.testing.assert_allclose(r.rt, 1.2 * np.sin(r.s), atol=1e-8)
        assert r.d == pytest.approx(-0.2, abs=1e-9)
        bent = solve_el(hemi, name, {"k0": 1.0})
        edge = bent.at(np.array([math.pi / 2]))
        assert abs(edge["H"][0]) < 1e-12 and abs(edge["Q"][0]) < 1e-12 and bent.energy > 0


# --------------------------------------------------------------------------- Volvox
@pytest.fixture(scope="module")
def volvox_kb2():
    p = volvox.resolve(kb=-2, w=0.2)
    return p, {m: solve_el(volvox, m, p, tol=1e-9) for m in MODELS}


@pytest.mark.parametrize("name", MODELS)
def test_volvox_kb2_converges(volvox_kb2, name):
    p, sols = volvox_kb2
    r = sols[name]
    assert r.success and r.nodes < 20000
    # reference values of this solver (tol 1e-10, measured to agree across pole
    # treatments/offsets to < 3e-10); the two models are close at kb = -2 (MODEL.md 5)
    ref = {"classical": (5.473128519641e-03, 0.240944686018),
           "large-bending": (5.482902370169e-03, 0.235506377964)}[name]
    assert r.energy == pytest.approx(ref[0], rel=1e-9)
    assert r.d == pytest.approx(ref[1], rel=1e-9)
    assert r.energy_quadrature == pytest.approx(r.energy, rel=1e-11)
    assert sum(r.energy_split.values()) == pytest.approx(r.energy, rel=1e-11)
    assert r.rt[0] == 0 and r.rt[-1] == 0
    assert r.psit[0] == pytest.approx(0) and r.psit[-1] == pytest.approx(math.pi)
    assert r.zt[-1] == pytest.approx(1.0) and r.zt[0] + 1 == pytest.approx(r.d, abs=1e-12)


@pytest.mark.parametrize("name", MODELS)
def test_volvox_kb2_pole_treatment_independence(volvox_kb2, name):
    """E and d do not depend on the pole offset (series, error O(sigma^4)) nor on the pole
    treatment: the paper's regular conditions at sigma = 1e-4 (error ~ sigma^(2 lam1) =
    sigma^1.82 for large bending) agree without extrapolation.  Measured: series 2e-3 vs
    1e-3 <= 3e-10 (d, large bending); regular 1e-4 vs series <= 5e-9 (d, large bending)."""
    p, sols = volvox_kb2
    ref = sols[name]
    for kw, bound in (({"pole_offset": 2e-3}, 2e-9),
                      ({"pole_method": "regular", "pole_offset": 1e-4}, 2e-8)):
        r = solve_el(volvox, name, p, guess=ref, tol=1e-9, **kw)
        assert abs(r.energy / ref.energy - 1) < bound, kw
        assert abs(r.d / ref.d - 1) < bound, kw


def test_volvox_pole_strains(volvox_kb2):
    """Large bending: the strains at the posterior pole behave like s^(lam1 - 1),
    lam1 = 0.9079 (weakly singular, MODEL.md 1); classical: regular (constant)."""
    _, sols = volvox_kb2
    s = np.array([1e-12, 1e-10])
    lb = sols["large-bending"].at(s)
    lam1 = np.real(sols["large-bending"].exponents["s=0"][2])
    slope = np.diff(np.log(np.abs(lb["Ks"]))) / np.diff(np.log(s))
    assert slope[0] == pytest.approx(lam1 - 1, abs=0.01)
    assert math.isnan(sols["large-bending"].fs[0])
    cl = sols["classical"].at(s)
    assert np.ptp(cl["Ks"]) < 1e-12 and np.ptp(cl["es"]) < 1e-12
    assert cl["es"][0] == pytest.approx(cl["ephi"][0], abs=1e-12)    # fs = fphi at the pole
    assert cl["Ks"][0] == pytest.approx(cl["Kphi"][0], abs=1e-12)    # ks = kphi
    assert np.isfinite(sols["classical"].fs[0]) and np.isfinite(sols["classical"].fs[-1])


def test_guess_from_a_shape(volvox_kb2):
    """A shape (s, rt, psit, fs), e.g. from the direct minimiser, is accepted as guess."""
    p, sols = volvox_kb2
    ref = sols["classical"]
    shape = {"s": ref.s[::20], "rt": ref.rt[::20], "psit": ref.psit[::20], "fs": ref.fs[::20]}
    r = solve_el(volvox, "classical", p, guess=shape, tol=1e-9)
    assert r.energy == pytest.approx(ref.energy, rel=1e-10)


def test_volvox_satisfies_paper_equations(volvox_kb2):
    """The solution satisfies eq:dNTB of Appendix B (N_s, M_s, T equations) in casshell's
    scaled variables, with fs, kappa_s from the solution: a check of the reformulation."""
    p, sols = volvox_kb2
    r = sols["large-bending"]
    s = np.linspace(0.2, math.pi - 0.2, 41)
    s = s[np.abs(np.cos(s)) > 0.2]     # N_s, T formulation is singular where cos psit = 0
    h = 1e-4
    def fields(x):
        g = r.at(x)
        geo = volvox.evaluate(x, p)
        R = shell_resultants("large-bending", es=g["es"], ephi=g["ephi"], Ks=g["Ks"],
                             Kphi=g["Kphi"], t=p["t"], eta=geo["eta"], f0s=geo["f0s"],
                             f0phi=geo["f0phi"], psit=g["psit"])
        return g, R
    st = [-2, -1, 1, 2]
    w = np.array([1, -8, 8, -1]) / (12 * h)
    der = {k: sum(wi * fields(s + j * h)[1][k] for wi, j in zip(w, st)) for k in ("N_s", "M_s", "T")}
    g, R = fields(s)
    fs, rt, psi = g["fs"], g["rt"], g["psit"]
    ks = sum(wi * r.at(s + j * h)["psit"] for wi, j in zip(w, st)) / fs
    kphi = np.sin(psi) / rt
    rhs = {"N_s": fs * ((R["N_phi"] - R["N_s"]) / rt * np.cos(psi) + ks * R["T"]),
           "M_s": fs * ((R["M_phi"] - R["M_s"]) / rt * np.cos(psi) - R["T"]),
           "T": -fs * (ks * R["N_s"] + kphi * R["N_phi"] + R["T"] * np.cos(psi) / rt)}
    for k in rhs:
        scale = np.max(np.abs(rhs[k])) + np.max(np.abs(der[k]))
        assert np.max(np.abs(der[k] - rhs[k])) < 1e-6 * scale, k


def _first_variation(r, p, model, mode, shift=0.0):
    """(dE/deps)/scale along an admissible variation (psit + eps phi, fs + eps chi, rt from
    rt' = fs cos psit, closed to first order), with E = 2 pi int e2d r ds evaluated by
    casshell.models on a fine graded grid (independent of the solver's equations)."""
    from scipy.integrate import cumulative_trapezoid, trapezoid

    model = get_model(model)
    u = np.linspace(0, 1, 20001)[1:-1]
    s = math.pi * (u - np.sin(2 * math.pi * u) / (2 * math.pi))      # graded at the poles
    s = np.unique(np.concatenate([s] + [c + 0.02 * np.linspace(-8, 8, 1001)
                                        for c in (p["s0"] - p["w"], p["s0"])]))
    g, geo = r.at(s), volvox.evaluate(s, p)
    f0s, f0p, k0s, k0p, rr = geo["f0s"], geo["f0phi"], geo["k0s"], geo["k0phi"], geo["r"]
    k = mode + 2
    phi = np.sin(s) ** 2 * np.sin(k * s)
    dphi = 2 * np.sin(s) * np.cos(s) * np.sin(k * s) + k * np.sin(s) ** 2 * np.cos(k * s)
    fs, psi = g["fs"], g["psit"] + shift * phi
    dpsi = f0s * k0s + f0s**2 * f0p * g["Ks"] + shift * dphi
    rt = g["rt"] + np.concatenate([[0], cumulative_trapezoid(
        fs * (np.cos(psi) - np.cos(g["psit"])), s)])
    chi0 = np.cos(s) * (1 + 0.3 * mode * s)
    chi = chi0 * trapezoid(fs * np.sin(psi) * phi, s) / trapezoid(chi0 * np.cos(psi), s)

    def energy(eps):
        fse, pse = fs + eps * chi, psi + eps * phi
        rte = rt + np.concatenate([[0], cumulative_trapezoid(
            fse * np.cos(pse) - fs * np.cos(psi), s)])
        X = (fse / f0s - 1, rte / (rr * f0p) - 1,
             (dpsi + eps * dphi - f0s * k0s) / (f0s**2 * f0p),
             (np.sin(pse) / rr - f0p * k0p) / (f0s * f0p**2))
        ev = model.evaluate(*X, p["t"], geo["eta"])
        return 2 * math.pi * trapezoid(ev["total"] * rr, s), ev

    eps = 1e-4
    dE = (energy(eps)[0] - energy(-eps)[0]) / (2 * eps)
    ev = energy(0.0)[1]
    rt_d = np.concatenate([[0], cumulative_trapezoid(chi * np.cos(psi) - fs * np.sin(psi) * phi, s)])
    terms = (ev["n_s"] * chi / f0s, ev["n_phi"] * rt_d / (rr * f0p),
             ev["m_s"] * dphi / (f0s**2 * f0p), ev["m_phi"] * np.cos(psi) * phi / (rr * f0s * f0p**2))
    return dE / (2 * math.pi * trapezoid(sum(np.abs(t) for t in terms) * rr, s))


@pytest.mark.parametrize("name", MODELS)
def test_solution_is_stationary_for_the_model_energy(volvox_kb2, name):
    """The first variation of E (casshell.models' density, integrated on a fine grid) vanishes
    at the solution along admissible variations: the ODEs are the Euler-Lagrange equations
    of that energy.  Measured |ratio| <= 6e-8 (quadrature-limited); a shape displaced by
    1e-3 in the variation's own direction gives ~1e-2."""
    p, sols = volvox_kb2
    for mode in (0, 1):
        assert abs(_first_variation(sols[name], p, name, mode)) < 1e-6
    if name == "large-bending":
        assert abs(_first_variation(sols[name], p, name, 0, shift=1e-3)) > 1e-4


def test_output_is_consistent(volvox_kb2):
    _, sols = volvox_kb2
    r = sols["classical"]
    # zt' = fs sin psit and rt' = fs cos psit on the output grid (trapezoid, fine grid)
    inner = slice(1, -1)
    s, fs = r.s[inner], r.fs[inner]
    dz = np.diff(r.zt[inner])
    mid = 0.5 * (fs[1:] * np.sin(r.psit[inner][1:]) + fs[:-1] * np.sin(r.psit[inner][:-1]))
    assert np.max(np.abs(dz - mid * np.diff(s))) < 1e-6
    summary = r.summary()
    assert summary["energy"] == r.energy and summary["pole_method"] == "series"


# --------------------------------------------------------------------------- failures
def test_failure_raises_solver_error():
    p = volvox.resolve(kb=-2, w=0.2)
    with pytest.raises(SolverError, match="solve_bvp failed.*maximum number of mesh nodes"):
        solve_el(volvox, "classical", p, max_nodes=500, tol=1e-10)
    r = solve_el(volvox, "classical", p, max_nodes=500, tol=1e-10, check=False)
    assert r.success is False and "mesh nodes" in r.message


def test_bad_options():
    from casshell.errors import InputError

    p = volvox.resolve()
    with pytest.raises(InputError):
        solve_el(volvox, "classical", p, pole_method="magic")
    with pytest.raises(InputError):
        solve_el(volvox, "classical", p, pole_offset=1.0)


# --------------------------------------------------------------------------- slow
@pytest.mark.parametrize("name,kb,ref", [
    ("classical", -8.5, (1.044826236562e-01, 0.7817878957533)),
    pytest.param("large-bending", -8.0, (8.929531898091e-02, 0.6162324212027),
                 marks=pytest.mark.slow),
])
def test_volvox_w05_continuation_and_pole_independence(name, kb, ref):
    """The paper's kb = -8.5 (classical) / -8 (large bending) stages at w = 0.5, reached by
    continuation in k from the intrinsic guess; reference values: tol 1e-10, sigma = 1e-3,
    agreeing with sigma = 2e-3, 5e-4 and the extrapolated regular treatment to < 1e-10."""
    p = volvox.resolve(kb=kb, w=0.5)
    r = continue_el(volvox, name, p, tol=1e-9)
    assert r.success and len(r.settings["continuation"]) > 2
    assert r.energy == pytest.approx(ref[0], rel=1e-8)
    assert r.d == pytest.approx(ref[1], rel=1e-8)
    r2 = solve_el(volvox, name, p, guess=r, tol=1e-9, pole_offset=2e-3)
    assert abs(r2.energy / r.energy - 1) < 2e-9 and abs(r2.d / r.d - 1) < 2e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_regular_extrapolation_matches_series(volvox_kb2, name):
    p, sols = volvox_kb2
    ex = extrapolate_regular(volvox, name, p, guess=sols[name], tol=1e-10)
    ref = solve_el(volvox, name, p, guess=sols[name], tol=1e-10)
    assert abs(ex["energy"] / ref.energy - 1) < 1e-9
    assert abs(ex["d"] / ref.d - 1) < 1e-9


@pytest.mark.slow
def test_volvox_near_constriction_large_bending():
    """kb = -8.5, w = 0.5, large bending: eta = -0.996 in the bend region, coefficients
    ~1/(1 - eta^2)^2 = 1.6e4.  Reference: tol 1e-10, sigma = 1e-3; sigma = 5e-4 and the
    extrapolated regular treatment agree to < 1e-11."""
    p = volvox.resolve(kb=-8.5, w=0.5)
    r = continue_el(volvox, "large-bending", p, tol=1e-9)
    assert r.energy == pytest.approx(9.599098995566e-02, rel=1e-9)
    assert r.d == pytest.approx(6.581214087192e-01, rel=1e-9)
    # the parts are ~3400 times larger than E and cancel (MODEL.md 5)
    assert r.energy_split["couple"] < -600 and r.energy_split["stretch"] > 300
