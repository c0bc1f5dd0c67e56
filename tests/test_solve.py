"""The direct minimiser: exact solutions, convergence, error estimates, reuse."""
import math

import numpy as np
import pytest

import casshell
from casshell.discrete import boxscheme as discretisation
from casshell.problem.scenes import sphere_exact

from helpers import rel, richardson, sphere_radius


@pytest.mark.parametrize("f, k0", [(1.2, 1.0), (0.8, 1.0), (1.0, 2.5)])
def test_classical_sphere_radius_and_energy(f, k0):
    """Uniform intrinsic geometry: a sphere of radius f, E = 2 pi t^3 K^2."""
    t = 0.15
    exact = sphere_exact("classical", t, f, k0)
    sol = casshell.solve("sphere", "classical", n=800,
                         params={"t": t, "f": f, "k0": k0}, contact=False)
    coarse = casshell.solve("sphere", "classical", n=400,
                            params={"t": t, "f": f, "k0": k0}, contact=False)
    assert sol.converged and coarse.converged
    e_ext = sol.energy  # the extrapolated (best) value
    assert rel(e_ext, exact["energy"]) < 1e-8
    r_ext = richardson(sphere_radius(sol), sphere_radius(coarse))
    assert rel(r_ext, exact["radius"]) < 1e-8
    # second-order convergence of the unextrapolated values
    assert 3.5 < (abs(coarse.energy_mesh - exact["energy"])
                  / abs(sol.energy_mesh - exact["energy"])) < 4.5


def test_large_bending_sphere_pure_stretch_has_zero_energy():
    """k0 = 1/f: the sphere of radius f has Ks = Kphi = 0, es = ephi = 0: E = 0."""
    f, t = 1.25, 0.15
    sol = casshell.solve("sphere", "large-bending", n=800,
                         params={"t": t, "f": f, "k0": 1 / f}, contact=False)
    coarse = casshell.solve("sphere", "large-bending", n=400,
                            params={"t": t, "f": f, "k0": 1 / f}, contact=False)
    assert sol.converged and coarse.converged
    # the discrete energy is the square of an O(h^2) discretisation error: O(h^4)
    assert 0 <= sol.energy_mesh < 1e-12 * 2 * math.pi * t
    assert 12 < coarse.energy_mesh / sol.energy_mesh < 20
    r_ext = richardson(sphere_radius(sol), sphere_radius(coarse))
    assert rel(r_ext, f) < 1e-8
    assert abs(sol.eta[0] - t / (2 * f**3)) < 1e-14  # eta != 0: a genuine large-bending case


def test_large_bending_sphere_is_not_spherical_when_curvature_is_mismatched():
    """With K != 0 the coupling terms give n_s != n_phi on a sphere (sphere_exact's
    docstring): the equilibrium is not a sphere, unlike the classical model."""
    with pytest.raises(casshell.InputError):
        sphere_exact("large-bending", 0.15, 1.0, 2.0)
    sol = casshell.solve("sphere", "large-bending", n=400,
                         params={"t": 0.15, "f": 1.0, "k0": 2.0}, contact=False)
    cl = casshell.solve("sphere", "classical", n=400,
                        params={"t": 0.15, "f": 1.0, "k0": 2.0}, contact=False)
    ratio_lb = sol.rt[1:-1] / np.sin(sol.s[1:-1])
    ratio_cl = cl.rt[1:-1] / np.sin(cl.s[1:-1])
    assert np.ptp(ratio_cl) < 1e-4
    assert np.ptp(ratio_lb) > 1e-2


@pytest.mark.slow  # a reference solve on n = 3200
@pytest.mark.parametrize("model, kb, w", [("classical", -2, 0.2), ("large-bending", -2, 0.2),
                                          ("classical", -8.5, 0.5), ("large-bending", -8, 0.5)])
def test_error_estimate_within_factor_three_at_default_mesh(model, kb, w):
    """The reported error of E and d at the default mesh vs a much finer solution."""
    sol = casshell.solve("volvox", model, params={"kb": kb, "w": w}, contact=False)
    ref = casshell.solve("volvox", model, n=3200, params={"kb": kb, "w": w}, contact=False)
    assert sol.converged and ref.converged and sol.n == casshell.DEFAULT_N
    for key, ref_value in (("energy", ref.energy), ("d", ref.d)):
        true = abs(getattr(sol, key + "_mesh") - ref_value)
        est = getattr(sol.error, key + "_mesh")
        assert true / 3 <= est <= 3 * true, (key, est, true)


def test_energy_split_sums_to_energy_and_classical_has_no_coupling():
    cl = casshell.solve("volvox", "classical", n=200, contact=False)
    lb = casshell.solve("volvox", "large-bending", n=200, contact=False)
    for sol in (cl, lb):
        assert math.isclose(sum(sol.energy_split_mesh.values()), sol.energy_mesh,
                            rel_tol=1e-12)
    assert cl.energy_split_mesh["couple"] == 0.0
    assert lb.energy_split_mesh["couple"] != 0.0


def test_d_is_posterior_displacement():
    """d = zt(0) + 1 with the anterior pole held at z = 1 (MODEL.md section 4)."""
    sol = casshell.solve("volvox", "classical", n=200, params={"k": 2}, contact=False)
    assert sol.zt[-1] == 1.0
    assert math.isclose(sol.d_mesh, sol.zt[0] + 1.0, rel_tol=1e-14)
    h = np.diff(sol.s)
    pm = 0.5 * (sol.psit[1:] + sol.psit[:-1])
    assert math.isclose(sol.d_mesh, 2 - np.sum(h * sol.fs * np.sin(pm)), rel_tol=1e-12)
    assert 0 < sol.d_mesh < 2


def test_nlp_built_once_and_reused_across_parameters():
    discretisation.get_discretisation.cache_clear()
    casshell.solve("volvox", "large-bending", n=200, params={"k": 2, "w": 0.2}, contact=False)
    info = discretisation.get_discretisation.cache_info()
    casshell.solve("volvox", "large-bending", n=200,
                   params={"k": 5, "w": 0.4, "t": 0.12, "delta": 0.03}, contact=False)
    after = discretisation.get_discretisation.cache_info()
    assert after.misses == info.misses  # no new NLP for new parameter values
    assert after.hits > info.hits


def test_classical_model_never_evaluates_large_bending_coefficients(monkeypatch):
    from casshell.problem import coefficients

    def boom(*a, **k):
        raise AssertionError("large-bending coefficients evaluated for the classical model")

    monkeypatch.setattr(coefficients, "coefficients_sx", boom)
    monkeypatch.setattr(coefficients, "coefficients", boom)
    discretisation.get_discretisation.cache_clear()
    assert casshell.solve("volvox", "classical", n=200, contact=False).converged


def test_solution_roundtrip(tmp_path):
    sol = casshell.solve("volvox", "large-bending", n=200, params={"k": 3}, contact=False)
    path = sol.save(tmp_path / "sol.json")
    back = casshell.Solution.load(path)
    assert back.energy_mesh == sol.energy_mesh and back.d_mesh == sol.d_mesh
    assert back.energy == sol.energy and back.d == sol.d
    np.testing.assert_array_equal(back.rt, sol.rt)
    assert back.summary() == sol.summary()
    assert set(sol.versions) >= {"casshell", "casadi", "ipopt"}


def test_nonconverged_is_flagged_and_throw_raises():
    sol = casshell.solve("volvox", "large-bending", n=200,
                         params={"k": 8, "w": 0.5}, solver="ipopt",
                         ipopt={"max_iter": 2}, contact=False)
    assert not sol.converged
    assert "max_iter" in sol.status.detail.lower() or "Maximum" in sol.status.detail
    assert "not converged" in sol.message
    with pytest.raises(casshell.SolverError):
        casshell.solve("volvox", "large-bending", n=200, params={"k": 8, "w": 0.5}, solver="ipopt",
                       ipopt={"max_iter": 2}, throw=True, contact=False)


def test_repeat_solves_are_bitwise_identical():
    a = casshell.solve("volvox", "large-bending", n=200, params={"k": 4, "w": 0.3}, contact=False)
    b = casshell.solve("volvox", "large-bending", n=200, params={"k": 4, "w": 0.3}, contact=False)
    assert a.energy_mesh == b.energy_mesh and a.d_mesh == b.d_mesh
    assert a.energy == b.energy and a.d == b.d
    np.testing.assert_array_equal(a.psit, b.psit)


@pytest.mark.parametrize("n", [15, 17, 2.5, "100", True])
def test_bad_mesh_sizes(n):
    with pytest.raises(casshell.InputError, match="mesh size"):
        casshell.solve("volvox", "classical", n=n, contact=False)


def test_mesh_too_coarse_for_steps():
    with pytest.raises(casshell.InputError, match="too coarse"):
        casshell.solve("volvox", "classical", n=16, params={"delta": 0.005}, contact=False)


def test_classical_past_constriction_is_flagged_not_refused():
    sol = casshell.solve("volvox", "classical", n=200, params={"k": 9, "w": 0.5}, contact=False)
    assert sol.converged and "volume conservation is impossible" in sol.message
    assert "volume" not in casshell.solve("volvox", "classical", n=200,
                                          params={"k": 3, "w": 0.5}, contact=False).message


def test_newton_fine_solve_equals_ipopt_fine_solve():
    """The fine solve by Newton on the KKT equations (default) and by IPOPT reach the
    same equilibrium to the solver tolerance, and both pass the stationarity check."""
    a = casshell.solve("volvox", "large-bending", n=200, params={"kb": -8, "w": 0.5}, contact=False)
    b = casshell.solve("volvox", "large-bending", n=200,
                       params={"kb": -8, "w": 0.5}, solver="ipopt", contact=False)
    assert a.status.solver is casshell.Solver.NEWTON
    assert b.status.solver is casshell.Solver.IPOPT and b.status.detail == "Solve_Succeeded"
    assert a.converged and b.converged
    assert abs(a.energy_mesh - b.energy_mesh) < 1e-10 * abs(b.energy_mesh)
    assert abs(a.d_mesh - b.d_mesh) < 1e-9
