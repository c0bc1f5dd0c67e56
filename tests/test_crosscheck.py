"""The minimiser against the paper's own route: the Euler-Lagrange BVP (Appendix B)
solved with scipy's solve_bvp (casshell.verify), for the acceptance points."""
import pytest

import casshell
from casshell.scenes import volvox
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


def test_minimiser_agrees_with_bvp_after_refinement(case):
    model, kb, w, el = case
    assert el.success
    fine = casshell.solve("volvox", model, n=1600, kb=kb, w=w)
    assert fine.converged
    e = fine.error_estimate
    assert rel(e["extrapolated_energy"], el.energy) < 1e-6
    assert rel(e["extrapolated_d"], el.d) < 1e-6


def test_error_estimate_within_factor_three_of_error_against_bvp(case):
    model, kb, w, el = case
    sol = casshell.solve("volvox", model, kb=kb, w=w)  # default mesh
    for key, ref in (("energy", el.energy), ("d", el.d)):
        true = abs(getattr(sol, key) - ref)
        est = sol.error_estimate[key]
        assert true / 3 <= est <= 3 * true, (key, est, true)
