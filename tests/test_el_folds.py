"""Independent Euler-Lagrange references for the folds and coexisting equilibria of the
Volvox S-curves (casshell.verify: continuation in d with k unknown, the extended fold
system), against casshell's extrapolated traces and their error bars.

Scene "volvox" with t = 0.15, fp = 0.8, s0 = 1.5, delta = 0.02, w = 0.8 (k = -kb).
Measured (tol 1e-10, series poles at sigma = 1e-3; estimates from the tolerance stages and
a doubled pole offset, <= 5e-10):

* classical folds: k = 5.759459248076, d = 0.758579112459; k = 4.059588330009,
  d = 1.504680184899;
* large-bending folds: k = 6.208089387235, d = 0.909720752804; k = 4.870924268059,
  d = 1.434304361082;
* classical equilibria at k = 5: d = 0.473474219166, 1.143931045463, 1.583981986447
  (dk/dd = +6.24, -3.17, +51.7: stable, unstable, stable).

The tight runs are marked slow; the unmarked ones use tol 1e-8 (measured to change k, d by
< 3e-12 from tol 1e-10) and take ~35 s.
"""
from __future__ import annotations

import functools

import pytest

import casshell
from casshell.errors import InputError
from casshell.verify import continue_el_in_d, el_equilibria_at, el_fold, solve_el

P = dict(t=0.15, fp=0.8, s0=1.5, delta=0.02, w=0.8)
#: brackets of the two folds of each S-curve (from a coarse look at k(d)), the EL guesses
BRACKETS = {"classical": ((0.70, 0.82), (1.45, 1.56)),
            "large-bending": ((0.85, 0.97), (1.38, 1.49))}
K_FLOOR = 1e-6     # the k tolerance when casshell's bar is smaller than this


def _trace(model, n):
    return casshell.trace("volvox", model, "k", 0, 12, n=n,
                          params={"w": 0.8}, progress=False, contact=False)


@pytest.fixture(scope="module")
def trace400():
    return _trace("classical", 400)


@pytest.fixture(scope="module")
def el_folds_classical():
    return [el_fold("volvox", "classical", P, br, k0=3.0, tol=1e-8, error=False)
            for br in BRACKETS["classical"]]


def _check_fold(fold, el, quantity, floor=0.0):
    """|EL - casshell| within casshell's bar (+ the EL estimate)."""
    cs_val = fold.value if quantity == "value" else fold.d
    cs_bar = fold.error.value if quantity == "value" else fold.error.d
    el_val = el.value if quantity == "value" else el.d
    el_err = el.error_value if quantity == "value" else el.error_d
    diff = abs(el_val - cs_val)
    assert diff <= max(cs_bar, floor) + el_err, (
        f"fold {quantity}: EL {el_val:.12f}, casshell {cs_val:.12f} +- {cs_bar:.3g}: "
        f"difference {diff:.3g} ({diff / cs_bar:.1f} bars)")


# --------------------------------------------------------------------------- consistency
def test_d_continuation_matches_k_continuation():
    """On the monotone part (k = 3): prescribing the d of solve_el's k = 3 solution gives
    back k = 3 and the same d and energy (measured: 3e-14 in k, 1e-15 in d)."""
    ref = solve_el("volvox", "classical", {**P, "k": 3.0}, tol=1e-10)
    start = solve_el("volvox", "classical", {**P, "k": 2.5}, tol=1e-6)
    (r,) = continue_el_in_d("volvox", "classical", P, [ref.d], guess=start, tol=1e-10)
    assert r.success and r.settings["unknown"] == "k"
    assert abs(r.params["k"] - 3.0) < 1e-9
    assert abs(r.d - ref.d) < 1e-9
    assert abs(r.settings["d_carried"] - ref.d) < 1e-9
    assert r.settings["d_target"] == ref.d
    assert abs(r.energy / ref.energy - 1) < 1e-9


def test_bad_options():
    with pytest.raises(InputError, match="method"):
        el_fold("volvox", "classical", P, 0.76, method="magic")
    with pytest.raises(InputError, match="no parameter"):
        continue_el_in_d("volvox", "classical", P, [0.3], name="nope")


# --------------------------------------------------------------------------- classical folds
@pytest.mark.parametrize("index,quantity", [(0, "value"), (0, "d"), (1, "value"), (1, "d")])
def test_classical_folds_agree_with_the_trace(trace400, el_folds_classical, index, quantity):
    assert len(trace400.folds) == 2
    _check_fold(trace400.folds[index], el_folds_classical[index], quantity,
                K_FLOOR if quantity == "value" else 0.0)


def test_classical_folds_agree_with_the_n800_trace(el_folds_classical):
    """The finer trace's folds (bars 1e-8..1e-7 in k, 3e-9..4e-8 in d) agree with the EL
    folds within their bars (measured: 1.2e-9, 8e-9 in k; 1.6e-9, 2.7e-8 in d)."""
    br = _trace("classical", 800)
    assert len(br.folds) == 2
    for fold, el in zip(br.folds, el_folds_classical):
        for quantity in ("value", "d"):
            _check_fold(fold, el, quantity)


def test_el_folds_are_folds(el_folds_classical):
    lo, hi = el_folds_classical
    assert lo.value > hi.value and lo.d < hi.d                   # an S-curve
    for f, br in zip(el_folds_classical, BRACKETS["classical"]):
        assert br[0] < f.d < br[1]
        assert abs(f.d_carried - f.d) < 1e-9                     # two ways to get d
        assert f.error_parts["tol"]["value"] < 1e-9 and f.error_parts["tol"]["d"] < 1e-9
        assert f.result.params["k"] == f.value and f.result.success


# --------------------------------------------------------------------------- equilibria
def test_three_classical_equilibria_at_k5(trace400):
    cs = casshell.equilibria_at(trace400, 5.0)
    el = el_equilibria_at("volvox", "classical", P, 5.0, (0.47, 1.14, 1.58), k0=3.0,
                          tol=1e-8, error=False)
    assert len(cs) == len(el) == 3
    for c, e in zip(cs, el):
        assert abs(e.d - c.d) < 1e-6, (e.d, c.d)
        assert abs(e.d - c.d) <= c.error.d, (e.d, c.d, c.error.d)
        assert abs(e.energy - c.energy) <= c.error.energy, (e.energy, c.energy, c.error.energy)
        assert e.result.params["k"] == 5.0 and e.result.success
        # stability from the branch: stable where k rises with d, unstable where it falls
        assert (e.dk_dd > 0) == (c.n_negative == 0), (e.dk_dd, c.n_negative)
    assert [c.n_negative for c in cs] == [0, 1, 0]
    lowest = min(range(3), key=lambda i: el[i].energy)
    assert cs[lowest].lowest


# --------------------------------------------------------------------------- large bending
@pytest.fixture(scope="module")
def el_folds_large_bending():
    return [el_fold("volvox", "large-bending", P, br, k0=3.0, tol=1e-8, error=False)
            for br in BRACKETS["large-bending"]]


@pytest.mark.parametrize("n,index,quantity", [
    (n, i, q) for n in (200, 400, 800) for i in (0, 1) for q in ("value", "d")])
def test_large_bending_folds_agree_with_the_traces(el_folds_large_bending, n, index, quantity):
    """n = 200 (two levels, richardson-2: bars 1e-3..5e-3, measured differences 4e-8..1e-4),
    n = 400 and n = 800 (romberg-3; n = 800: measured 1.4e-9, 6.5e-9 in k; 4.4e-10, 2.1e-8
    in d)."""
    br = _traces_large_bending(n)
    assert len(br.folds) == 2
    _check_fold(br.folds[index], el_folds_large_bending[index], quantity,
                K_FLOOR if quantity == "value" else 0.0)


@functools.lru_cache(maxsize=None)
def _traces_large_bending(n):
    return _trace("large-bending", n)


# --------------------------------------------------------------------------- slow
@pytest.mark.slow
@pytest.mark.parametrize("index", [0, 1])
def test_classical_folds_tight(el_folds_classical, index):
    """tol 1e-10 with the full error estimate (tolerance stages and a doubled pole offset):
    estimates below 1e-9, the tol 1e-8 fold within them, and the extremum of k(d) from
    prescribed-d solves (method "vertex") within its own, coarser, estimate."""
    br = BRACKETS["classical"][index]
    f = el_fold("volvox", "classical", P, br, k0=3.0, tol=1e-10)
    assert f.error_value < 1e-9 and f.error_d < 1e-9
    assert "pole_offset" in f.error_parts and "tol" in f.error_parts
    coarse = el_folds_classical[index]
    assert abs(coarse.value - f.value) < 1e-9 + f.error_value
    assert abs(coarse.d - f.d) < 1e-9 + f.error_d
    v = el_fold("volvox", "classical", P, br, k0=3.0, tol=1e-10, method="vertex")
    assert abs(v.value - f.value) <= v.error_value + f.error_value + 1e-11
    assert abs(v.d - f.d) <= v.error_d + f.error_d


@pytest.mark.slow
def test_three_classical_equilibria_tight(trace400):
    cs = casshell.equilibria_at(trace400, 5.0)
    el = el_equilibria_at("volvox", "classical", P, 5.0, (0.47, 1.14, 1.58), k0=3.0,
                          tol=1e-10)
    for c, e in zip(cs, el):
        assert e.error_d < 1e-9 and e.error_energy < 1e-11
        assert abs(e.d - c.d) < 1e-6 and abs(e.d - c.d) <= c.error.d + e.error_d
