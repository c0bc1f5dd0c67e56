"""Fold curves in two parameters and their cusps: an analytic cusp, then Volvox against
one-parameter folds and the critical width."""
import pytest

import casshell
from casshell.continuation.foldcurve import _extremum, _march

from helpers import ToyCuspFamily


def test_analytic_cusp_fold_curve_and_cusp_to_1e8():
    """x^3 - a x - b = 0 traced in b: folds on a = 3 d^2, b = -2 d^3, cusp at 0."""
    fam = ToyCuspFamily()
    seeds = fam.first_folds(0.3)
    pts, between = _march(fam, seeds, -1.0, 0.6, 0.05)
    assert len(pts) > 20 and min(p.d for p in pts) < -0.4 and max(p.d for p in pts) > 0.4
    for p in pts:
        assert abs(p.v2 - 3 * p.d**2) < 1e-8 and abs(p.k + 2 * p.d**3) < 1e-8
    c = _extremum(fam, pts, between=between)
    assert abs(c.d) < 1e-8 and abs(c.v2) < 1e-8 and abs(c.k) < 1e-8


@pytest.fixture(scope="module")
def classical_curve():
    return casshell.fold_curve("volvox", "classical", n=200, levels=1, hi=0.92)


def test_fold_curve_meets_the_one_parameter_folds(classical_curve):
    """Same mesh: the curve's folds at w = 0.7, 0.8 (both) and 0.9 (the lower one; the
    upper side of the curve ends where d stops parametrising the branch, near
    w = 0.806) are the folds of the traces there, to 1e-8 in k."""
    fc = classical_curve
    for w, count in ((0.7, 2), (0.8, 2), (0.9, 1)):
        br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=200, w=w, levels=1,
                            progress=False)
        on_curve = fc.folds_at(w)
        assert len(on_curve) == count
        for d, k in on_curve:
            f = min(br.folds, key=lambda f: abs(f.d - d))
            assert abs(f.value - k) < 1e-8 and abs(f.d - d) < 1e-5


def test_cusp_is_the_critical_width(classical_curve):
    cw = casshell.critical_width("volvox", "classical", n=200, bracket=(0.55, 0.62),
                                 error_estimate=False, progress=False, xtol=1e-10)
    c = classical_curve.cusp
    assert abs(c.value2 - cw.w) < 1e-8
    assert abs(c.value - cw.k) < 1e-5  # k along the flat minimum of the slope


def test_fold_curve_refuses_bad_input():
    with pytest.raises(casshell.InputError, match="no parameter"):
        casshell.fold_curve("volvox", "classical", "k", "q")
    with pytest.raises(casshell.InputError, match="differ"):
        casshell.fold_curve("volvox", "classical", "k", "k")
    with pytest.raises(casshell.InputError, match="do not set"):
        casshell.fold_curve("volvox", "classical", params={"w": 0.5})


def test_extrapolated_cusp_and_critical_width_agree_within_the_error_bar():
    """Both extrapolated from two nested meshes (n = 200 and 100)."""
    cw = casshell.critical_width("volvox", "classical", n=200, bracket=(0.55, 0.62),
                                 progress=False)
    fc = casshell.fold_curve("volvox", "classical", n=200, levels=2, hi=0.8)
    assert cw.error_estimate["mesh"]["w"] != cw.w  # the best estimate is extrapolated
    assert abs(cw.w - fc.cusp.value2) <= cw.error_estimate["w"]
    assert abs(cw.w - fc.cusp.value2) <= fc.cusp.error["value2"]


@pytest.mark.parametrize("kw, words", [
    ({"step": 0.0}, "step must be > 0"), ({"step": float("nan")}, "step must be > 0"),
    ({"lo": 0.85}, "lo < through <= hi"), ({"hi": 0.75}, "lo < through <= hi"),
    ({"n": 200}, "does not resolve"),
    ({"n": 402}, "divisible by 4"),
])
def test_fold_curve_refuses_bad_ranges(kw, words):
    with pytest.raises(casshell.InputError, match=words):
        casshell.fold_curve("volvox", "classical", **kw)
