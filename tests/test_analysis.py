"""Coexisting equilibria, the lowest-energy path, Maxwell points, the critical width."""
import numpy as np
import pytest

from helpers import stable_gap

from casshell.continuation import analysis
from casshell.continuation.trace import trace
from casshell.continuation.critical import critical_width, min_slope


def test_three_equilibria_between_the_folds(s_curve):
    f1, f2 = s_curve.folds
    mid = 0.5 * (f1.value + f2.value)
    eq = analysis.equilibria_at(s_curve, mid)
    assert len(eq) == 3
    assert sorted(e.n_negative for e in eq) == [0, 0, 1]
    assert sum(e.lowest for e in eq) == 1
    lowest = min(eq, key=lambda e: e.energy)
    assert lowest.lowest and lowest.stable
    # outside the fold interval: one equilibrium
    assert len(analysis.equilibria_at(s_curve, f2.value - 0.5)) == 1


def test_maxwell_point_equal_energies_between_folds(s_curve_plain):
    """On one mesh the Maxwell point is located to ~1e-10: the two stable energies agree."""
    f1, f2 = s_curve_plain.folds
    (mx,) = analysis.maxwell_points(s_curve_plain)
    assert f2.value < mx.value < f1.value  # distinct from the folds: hysteresis
    eq = analysis.equilibria_at(s_curve_plain, mx.value)
    stable = sorted((e for e in eq if e.stable), key=lambda e: e.d)
    assert len(stable) == 2
    assert abs(stable[0].energy - stable[1].energy) < 1e-10 * abs(stable[0].energy)
    assert mx.d_from < mx.d_to


def test_extrapolated_maxwell_point_equal_energies_within_error_bars(s_curve, s_curve_plain):
    """On nested meshes the Maxwell point is extrapolated; at its value the extrapolated
    energies of the two stable equilibria agree within their error bars and the
    position's (and it moved from the one-mesh point by more than its own bar)."""
    (mx,) = analysis.maxwell_points(s_curve)
    (m1,) = analysis.maxwell_points(s_curve_plain)
    assert mx.error.method == "richardson-2" and 0 < mx.error.value < 0.05
    gap, bar, slope = stable_gap(s_curve, mx.value)
    assert abs(gap) <= bar + abs(slope) * mx.error.value
    assert abs(mx.value - m1.value) > mx.error.value / 10


def test_lowest_path_switches_at_maxwell(s_curve):
    (mx,) = analysis.maxwell_points(s_curve)
    path = analysis.lowest_path(s_curve)
    seg_before = {q["segment"] for q in path if q["value"] < mx.value - 1e-3}
    seg_after = {q["segment"] for q in path if q["value"] > mx.value + 1e-3}
    assert seg_before == {0} and seg_after == {2}


def test_lowest_d_lowest_energy_statement_checked_at_every_coexisting_value(s_curve):
    (mx,) = analysis.maxwell_points(s_curve)
    checks = analysis.lowest_d_has_lowest_energy(s_curve)
    assert checks
    for c in checks:  # holds below the Maxwell point, fails above it
        assert c["holds"] == (c["value"] < mx.value)


def test_min_slope_changes_sign_across_the_critical_width():
    g_lo, _, _ = min_slope("volvox", "classical", 0.5, n=100)
    g_hi, _, _ = min_slope("volvox", "classical", 0.7, n=100)
    assert g_lo > 0 > g_hi


@pytest.mark.slow
def test_critical_widths_large_bending_exceeds_classical():
    cl = critical_width("volvox", "classical", n=200, bracket=(0.5, 0.65), error_estimate=False)
    lb = critical_width("volvox", "large-bending", n=200, bracket=(0.55, 0.7), error_estimate=False)
    assert lb.w > cl.w
    # at w* the minimum slope vanishes
    assert abs(min_slope("volvox", "classical", cl.w, n=200)[0]) < 1e-3


def test_local_minimum_slope_is_the_global_one():
    """The local way (Newton at fixed d from a nearby width's minimum, k'(d) from the
    d-parametrised tangent) and the global way (the whole branch, a march around its
    minimum) give the same g(w) and the same critical width."""
    from casshell.continuation.critical import _global_min_slope, _local_min_slope
    from casshell.problem.models import get_model
    from casshell.problem.scenes import get_scene

    sc, md = get_scene("volvox"), get_model("classical")
    seed = _global_min_slope(sc, md, 0.6, 200, 12.0, None)
    for w in (0.59, 0.58, 0.57):
        loc = _local_min_slope(sc, md, w, 200, None, seed)
        glo = _global_min_slope(sc, md, w, 200, 12.0, None)
        assert loc is not None and loc.local
        assert abs(loc.g - glo.g) < 2e-6 and abs(loc.k - glo.k) < 1e-3
        seed = loc
    a = critical_width("volvox", "classical", n=200, bracket=(0.55, 0.62),
                       error_estimate=False, progress=False)
    b = critical_width("volvox", "classical", n=200, bracket=(0.55, 0.62),
                       error_estimate=False, progress=False, local=False)
    assert abs(a.w - b.w) < 1e-7 and abs(a.k - b.k) < 1e-5
