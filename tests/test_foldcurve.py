"""Fold curves in two parameters and their cusps: an analytic cusp, then Volvox against
one-parameter folds and the critical width."""
import numpy as np
import pytest

import casshell
from casshell.continuation.foldcurve import _extremum, _march

from helpers import ToyButterflyFamily, ToyCuspFamily, ToyCuspInTFamily


def test_analytic_cusp_fold_curve_and_cusp_to_1e8():
    """x^3 - a x - b = 0 traced in b: folds on a = 3 d^2, b = -2 d^3, cusp at 0."""
    fam = ToyCuspFamily()
    seeds = fam.first_folds(0.3)
    pts, between, ends = _march(fam, seeds, -1.0, 0.6, 0.05)
    assert [e["reason"] for e in ends] == ["range", "range"]
    assert len(pts) > 20 and min(p.d for p in pts) < -0.4 and max(p.d for p in pts) > 0.4
    for p in pts:
        assert abs(p.v2 - 3 * p.d**2) < 1e-8 and abs(p.k + 2 * p.d**3) < 1e-8
    c = _extremum(fam, pts, between=between)
    assert abs(c.d) < 1e-8 and abs(c.v2) < 1e-8 and abs(c.k) < 1e-8


def test_fold_curve_passes_turning_points_in_the_second_parameter():
    """x^3 - x^5/5 - a x - b = 0: the fold curve a = 3 d^2 - d^4 turns in a at the cusp
    d = 0 and at d = +-sqrt(3/2) (a = 9/4).  Followed by the continuation core from the
    folds at a = 0.3 it passes all three turns (locating each, the core's folds of the
    curve) and ends at a = lo = -1 on both sides, every point on the curve to 1e-8."""
    import math

    fam = ToyButterflyFamily()
    located = []
    pts, _, ends = _march(fam, fam.first_folds(0.3), -1.0, 3.0, 0.2, cusps=located)
    assert [e["reason"] for e in ends] == ["range", "range"]
    d_end = math.sqrt((3 + math.sqrt(13)) / 2)  # where 3 d^2 - d^4 = -1
    for e in ends:
        assert abs(e["value2"] + 1.0) < 1e-12 and abs(abs(e["d"]) - d_end) < 1e-8
    for p in pts:
        a = 3 * p.d**2 - p.d**4
        assert abs(p.v2 - a) < 1e-8 and abs(p.k - (p.d**3 - p.d**5 / 5 - a * p.d)) < 1e-8
    turns = sorted(located, key=lambda c: c.d)
    assert len(turns) == 3
    for c, exact in zip(turns, (-math.sqrt(1.5), 0.0, math.sqrt(1.5))):
        assert abs(c.d - exact) < 1e-5 and abs(c.v2 - (3 * exact**2 - exact**4)) < 1e-9


def test_fold_curve_points_are_folds_of_one_parameter_traces():
    """The points the continuation core chose (at no chosen width): the trace at each
    one's w has a fold there, k to 1e-8 (n = 100, one mesh)."""
    fc = casshell.fold_curve("volvox", "classical", n=100, levels=1, hi=0.92, others=False)
    inner = [p for p in fc.points if p.piece == 0 and 0.6 < p.value2 < 0.9]
    picks = [inner[0], inner[len(inner) // 2], inner[-1]]
    assert len({p.value2 for p in picks}) == 3
    for p in picks:
        br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=100, params={"w": p.value2},
                            levels=1, progress=False, contact=False)
        f = min(br.folds, key=lambda f: abs(f.d - p.d))
        assert abs(f.value - p.value) < 1e-8 and abs(f.d - p.d) < 1e-5


@pytest.fixture(scope="module")
def classical_curve():
    return casshell.fold_curve("volvox", "classical", n=200, levels=1, hi=0.92)


def test_fold_curve_meets_the_one_parameter_folds(classical_curve):
    """Same mesh: every fold of the traces at w = 0.7, 0.8, 0.9 is on the fold curves, to
    1e-8 in k.  Piece 0 runs through the cusp and its upper side ends at a branch point
    near w = 0.806; the upper fold of w = 0.9 is on piece 1, which at w = 0.7 and 0.8
    has folds on a part of the solution set the traces from k = 0 do not reach."""
    fc = classical_curve
    assert fc.pieces == 2
    assert [e["reason"] for e in fc.ends if e["piece"] == 0] == ["range", "singular"]
    assert 0.80 < [e["value2"] for e in fc.ends if e["reason"] == "singular"][0] < 0.81
    for w in (0.7, 0.8, 0.9):
        br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=200, params={"w": w}, levels=1,
                            progress=False, contact=False)
        on_curve = fc.folds_at(w)
        assert len(br.folds) == 2 and len(on_curve) == 3 - (w == 0.9)
        for f in br.folds:
            d, k = min(on_curve, key=lambda q: abs(q[0] - f.d))
            assert abs(f.value - k) < 1e-8 and abs(f.d - d) < 1e-5


def test_fold_curve_ends_at_the_range_and_keeps_its_folds_there():
    """A piece ends with a fold at param2 = hi exactly; the folds at hi (a start of
    piece 1 and the end of piece 0) are those of the trace at hi."""
    fc = casshell.fold_curve("volvox", "classical", n=200, levels=1, hi=0.9)
    at_hi = [e for e in fc.ends if e["reason"] == "range" and e["value2"] > 0.85]
    assert len(at_hi) == 2 and all(abs(e["value2"] - 0.9) < 1e-10 for e in at_hi)
    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=200, params={"w": 0.9}, levels=1,
                        progress=False, contact=False)
    on_curve = fc.folds_at(0.9)
    assert len(on_curve) == 2
    for f in br.folds:
        d, k = min(on_curve, key=lambda q: abs(q[0] - f.d))
        assert abs(f.value - k) < 1e-8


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
    assert abs(cw.w - fc.cusp.value2) <= fc.cusp.error.value2


@pytest.mark.parametrize("kw, words", [
    ({"step": 0.0}, "step must be > 0"), ({"step": float("nan")}, "step must be > 0"),
    ({"lo": 0.85}, "lo < through <= hi"), ({"hi": 0.75}, "lo < through <= hi"),
    ({"n": 200}, "does not resolve"),
    ({"n": 402}, "divisible by 4"),
])
def test_fold_curve_refuses_bad_ranges(kw, words):
    with pytest.raises(casshell.InputError, match=words):
        casshell.fold_curve("volvox", "classical", **kw)


def test_maxwell_curve_meets_the_one_parameter_maxwell_points():
    """Same mesh: the Maxwell curve's points nearest w = 0.7 (within a step: the
    continuation chooses where its points lie) and at its end w = 0.9 are the Maxwell
    points of the traces at their w (to 1e-8 in k), its energies are equal by
    construction, and it runs down to the cusp, its two states merging there."""
    mc = casshell.maxwell_curve("volvox", "classical", n=200, levels=1, lo=0.5, hi=0.9)
    assert mc.ends[0]["reason"] in ("merged", "failed") and mc.ends[1]["reason"] == "range"
    fc = casshell.fold_curve("volvox", "classical", n=200, levels=1, hi=0.8, others=False)
    low = mc.points[0]
    assert abs(low.value2 - fc.cusp.value2) < 1e-3 and abs(low.value - fc.cusp.value) < 2e-2
    assert low.d_high - low.d_low < 0.1
    for w in (0.7, 0.9):
        p = min(mc.points, key=lambda q: abs(q.value2 - w))
        assert abs(p.value2 - w) < (1e-12 if w == 0.9 else 0.02)
        br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=200, params={"w": p.value2},
                            levels=1, progress=False, contact=False)
        (m,) = casshell.maxwell_points(br)
        assert abs(m.value - p.value) < 1e-8
        assert abs(m.d_from - p.d_low) < 1e-6 and abs(m.d_to - p.d_high) < 1e-6
    # between the folds of each width
    for p in mc.points[1:]:
        ks = sorted(k for _, k in fc.folds_at(p.value2)) if p.value2 <= 0.8 else None
        if ks and len(ks) == 2:
            assert ks[0] < p.value < ks[1]


def test_cusp_system_follows_an_analytic_cusp_curve_to_1e8():
    """(x - t)^3 - (a - t^2)(x - t) - b = 0 traced in b: the cusp at d = t, a = t^2,
    b = 0, followed by the continuation core in t both ways from t = 0 (CuspSystem),
    every requested value reached and on the curve."""
    from casshell.continuation.core import Continuer, State
    from casshell.continuation.cusps import CuspSystem, _follow_through
    from casshell.continuation.foldcurve import Probe

    fam0 = ToyCuspInTFamily(0.0)
    sys0, _ = fam0.context(0.0)
    w = np.zeros(4)
    seed = Probe(0.0, 0.0, 0.0, 0.0, 0.0, fam0.context(0.0), State(w, sys0.evaluate(w), 0, 0.0))
    system = CuspSystem(ToyCuspInTFamily, seed, 0.0)
    cont = Continuer(system)
    st = cont.solve_at(np.array([0.05, 0.01, 0.0]))  # from off the cusp
    assert st is not None and abs(st.w[0]) < 1e-8 and abs(st.w[1]) < 1e-10
    for targets in ([0.1, 0.2, 0.35, 0.5], [-0.15, -0.3]):
        got = _follow_through(cont, st, targets, 0.1)
        assert [float(g.w[2]) for g in got] == targets
        for g in got:
            t = g.w[2]
            assert abs(g.w[0] - t) < 1e-8 and abs(g.w[1] - t**2) < 1e-10
            p = system.probe_of(g.w)
            assert abs(p.k) < 1e-10 and abs(p.d - t) < 1e-8


def test_cusp_curve_continues_the_cusp_in_thickness():
    """The cusp continued in t equals the cusp located afresh at that t (n = 200)."""
    cc = casshell.cusp_curve("volvox", "classical", values=(0.125, 0.15, 0.175), n=200,
                             levels=1)
    assert [e["reason"] for e in cc.ends] == ["range", "range"]
    for t in (0.125, 0.175):
        fresh = casshell.fold_curve("volvox", "classical", n=200, levels=1, hi=0.8,
                                    params={"t": t}, others=False).cusp
        got = cc.cusps[cc.values.index(t)]
        assert abs(got.value2 - fresh.value2) < 1e-8 and abs(got.value - fresh.value) < 1e-4
    w = cc.column("value2")
    assert np.all(np.diff(w) > 0)  # thicker shells need wider bends to bistability
