"""The minimiser against the paper's own route: the Euler-Lagrange BVP (Appendix B)
solved with scipy's solve_bvp (casshell.verify), for the acceptance points."""
import pytest

import casshell
from casshell.problem.scenes import volvox
from casshell.verify import continue_el, solve_el

from helpers import VOLVOX_POINTS, rel


@pytest.fixture(scope="module", params=VOLVOX_POINTS, ids=lambda p: f"{p[0]}-kb{p[1]}-w{p[2]}")
def case(request):
    model, kb, w = request.param
    if kb < -4:  # reached from k = 0 by continuation, independently of the minimiser
        el = continue_el(volvox, model, {"w": w, "k": -kb}, name="k", start=0.0, steps=4)
    else:
        el = solve_el(volvox, model, {"w": w, "k": -kb})
    return model, kb, w, el


@pytest.mark.slow  # n = 1600
def test_minimiser_agrees_with_bvp_after_refinement(case):
    model, kb, w, el = case
    assert el.success
    fine = casshell.solve("volvox", model, n=1600, params={"kb": kb, "w": w}, contact=False)
    assert fine.converged
    assert rel(fine.energy, el.energy) < 1e-6  # the extrapolated (best) values
    assert rel(fine.d, el.d) < 1e-6


def test_error_estimate_within_factor_three_of_error_against_bvp(case):
    model, kb, w, el = case
    sol = casshell.solve("volvox", model, params={"kb": kb, "w": w}, contact=False)  # default mesh
    for key, ref in (("energy", el.energy), ("d", el.d)):
        true = abs(getattr(sol, key + "_mesh") - ref)
        est = getattr(sol.error, key + "_mesh")
        assert true / 3 <= est <= 3 * true, (key, est, true)


def test_three_level_extrapolation_and_its_estimate(case):
    """The default result's extrapolated values (three levels n/4, n/2, n on the
    pole-graded mesh) at n = 800: within 1e-8 of the BVP in d (measured: <= 5e-9; the
    BVP's own tolerance here is 1e-9) and within their estimated error."""
    model, kb, w, el = case
    sol = casshell.solve("volvox", model, n=800, params={"kb": kb, "w": w}, contact=False)
    e = sol.error
    assert e.method == "romberg-3"
    true = abs(sol.d - el.d)
    assert true < 1e-8
    assert true <= e.d + 2e-9  # + the BVP's own error
    assert rel(sol.energy, el.energy) < 1e-8


def test_pole_grading_restores_the_extrapolation_order():
    """Large-bending at kb=-2: on the ungraded mesh the pole singularity (rt ~ s^0.91)
    leaves an O(h^1.8) error after extrapolation (measured 1.5e-7 at n = 400); the
    pole-graded default brings it below 1e-8."""
    el = solve_el(volvox, "large-bending", {"w": 0.2, "k": 2.0}, tol=1e-10)
    graded = casshell.solve("volvox", "large-bending", n=400,
                            params={"kb": -2, "w": 0.2}, contact=False)
    plain = casshell.solve("volvox", "large-bending", n=400, params={"kb": -2, "w": 0.2},
                           mesh=casshell.MeshSpec(pole_grading=1), contact=False)
    err = lambda s: abs(s.d - el.d)
    assert err(plain) > 5e-8
    assert err(graded) < 1e-8
