"""Tests of casshell.coefficients against the paper's closed forms (eq:coeffs, eq:coeffs2,
eq:ebend) evaluated with mpmath at 50 digits, and of the identities the paper states."""

import casadi as ca
import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from casshell.problem.coefficients import (
    ENERGY_COEFFS,
    RAW_COEFFS,
    SERIES_THRESHOLD,
    classical_coefficients,
    coefficients,
    coefficients_sx,
    k_bend,
    k_bend_sx,
    raw_coefficients,
    raw_coefficients_sx,
)

THR = SERIES_THRESHOLD
ETA0 = 0.48208725429739561  # zero of b_phiphi


# --- reference: the paper's closed forms, transcribed literally, in mpmath -------------
def _D(e):
    return (1 - e**2) ** 2


def _A(e):
    return mp.atanh(e)


REF = {
    # eq:coeffs
    "alpha_ss": lambda e: (e**4 - 2 * e**2 + 2) / _D(e) + 2 * _A(e) / e,
    "alpha_sphi": lambda e: 1 / _D(e) + _A(e) / e,
    "a_phiphi": lambda e: (3 * e**4 - 6 * e**2 + 4) / _D(e),
    "beta_ss": lambda e: -e * (2 - e**2) / (2 * _D(e)),
    "beta_sphi": lambda e: (e**6 + 4 * e**4 - 11 * e**2 + 3) / (18 * e * _D(e))
    - _A(e) / (6 * e**2),
    "b_phis": lambda e: -1 / (2 * e * _D(e)) + _A(e) / (2 * e**2),
    "b_phiphi": lambda e: (3 * e**5 - 5 * e**3 + e) / (6 * _D(e)),
    "g_ss": lambda e: (e**4 - 2 * e**2 + 2) / (4 * e**2 * _D(e)) - _A(e) / (2 * e**3),
    "g_sphi": lambda e: (e**6 - 2 * e**4 + e**2 + 3) / (36 * e**2 * _D(e))
    - _A(e) / (12 * e**3),
    "g_phiphi": lambda e: (10 * e**4 - 21 * e**2 + 12) / (36 * _D(e)),
    # eq:coeffs2 (right-hand sides)
    "abar_ss": lambda e: 4 / _D(e),
    "abar_sphi": lambda e: 2 / _D(e),
    "bbar_ss": lambda e: -1 / (e * _D(e)) + _A(e) / e**2,
    "bbar_sphi": lambda e: -e * (2 - e**2) / (3 * _D(e)),
    # below eq:ebend
    "k": lambda e: -(e * (4 * e**6 - 11 * e**4 + 10 * e**2 - 6) + 6 * _D(e) * _A(e))
    / (e**5 * (3 - 2 * e**2)),
}


def ref(name, eta):
    """Value at the exact binary value of the float eta (eta != 0), to ~50 digits.

    The closed forms cancel like 1/eta**4 (k) as eta -> 0, so guard digits are added.
    """
    guard = int(4 * max(0.0, -np.log10(abs(float(eta))))) + 5
    with mp.workdps(50 + guard):
        return +REF[name](mp.mpf(float(eta)))


_POS = [
    1e-8, 1e-4, 1e-3, 0.01, 0.1, 0.3,
    THR * (1 - 1e-6), np.nextafter(THR, 0.0), THR, np.nextafter(THR, 1.0), THR * (1 + 1e-6),
    0.5, ETA0 - 1e-9, ETA0, ETA0 + 1e-9, 0.6, 0.7, 0.9, 0.99, 0.999, 1 - 1e-6,
]
GRID = np.array(sorted(set(_POS + [-x for x in _POS])))


def _max_relerr(values, name):
    return max(
        float(abs(mp.mpf(float(v)) - ref(name, e)) / abs(ref(name, e)))
        for v, e in zip(values, GRID)
    )


@pytest.fixture(scope="module")
def numeric():
    out = dict(coefficients(GRID))
    out.update(raw_coefficients(GRID))
    out["k"] = k_bend(GRID)
    return out


@pytest.mark.parametrize("name", list(ENERGY_COEFFS) + list(RAW_COEFFS) + ["k"])
def test_accuracy_vs_mpmath(numeric, name):
    vals = numeric[name]
    assert vals.shape == GRID.shape and vals.dtype == np.float64
    assert _max_relerr(vals, name) < 1e-12


def test_reference_transcription_against_eq_coeffs2():
    # the mpmath references of eq:coeffs satisfy the identities eq:coeffs2 at 50 digits,
    # i.e. the transcription of the paper is self-consistent
    with mp.workdps(50):
        e = mp.mpf("0.37")
        r = {n: REF[n](e) for n in REF}
        assert abs(r["alpha_ss"] - 4 * e * r["beta_ss"] + 4 * e**2 * r["g_ss"] - r["abar_ss"]) < 1e-40
        assert abs(r["alpha_sphi"] - 2 * e * r["b_phis"] - r["abar_sphi"]) < 1e-40
        assert abs(r["beta_ss"] - 2 * e * r["g_ss"] - r["bbar_ss"]) < 1e-40
        assert abs(r["beta_sphi"] - 2 * e * r["g_sphi"] - r["bbar_sphi"]) < 1e-40


def test_b_phiphi_sign_change_resolved():
    # b_phiphi vanishes at eta0 = sqrt((5-sqrt(13))/6); the values either side have the
    # right sign and relative accuracy even within 1e-15 of the root
    e = np.array([ETA0 - 1e-15, ETA0 + 1e-15])
    v = coefficients(e)["b_phiphi"]
    for vi, ei in zip(v, e):
        r = ref("b_phiphi", ei)
        assert float(abs(mp.mpf(float(vi)) - r) / abs(r)) < 1e-12
    assert v[0] > 0 > v[1]


def test_identities_eq_coeffs2(numeric):
    e = GRID
    c, tol = numeric, 1e-12
    lhs = c["alpha_ss"] - 4 * e * c["beta_ss"] + 4 * e**2 * c["g_ss"]
    scale = np.max(np.abs([c["alpha_ss"], 4 * e * c["beta_ss"], 4 * e**2 * c["g_ss"]]), axis=0)
    assert np.all(np.abs(lhs - c["abar_ss"]) <= tol * scale)
    lhs = c["alpha_sphi"] - 2 * e * c["b_phis"]
    scale = np.maximum(np.abs(c["alpha_sphi"]), np.abs(2 * e * c["b_phis"]))
    assert np.all(np.abs(lhs - c["abar_sphi"]) <= tol * scale)
    lhs = c["beta_ss"] - 2 * e * c["g_ss"]
    scale = np.maximum(np.abs(c["beta_ss"]), np.abs(2 * e * c["g_ss"]))
    assert np.all(np.abs(lhs - c["bbar_ss"]) <= tol * scale)
    lhs = c["beta_sphi"] - 2 * e * c["g_sphi"]
    scale = np.maximum(np.abs(c["beta_sphi"]), np.abs(2 * e * c["g_sphi"]))
    assert np.all(np.abs(lhs - c["bbar_sphi"]) <= tol * scale)


def test_ebend_identity(numeric):
    # eq:ebend: gamma-form minus classical (1/3)(Ks^2+KsKphi+Kphi^2) equals
    # c (3Ks+Kphi)(k Ks+Kphi), c = eta^2 (3-2eta^2)/(36 (1-eta^2)^2); compared coefficientwise
    e = GRID[np.abs(GRID) >= 1e-3]
    c = coefficients(e)
    k = k_bend(e)
    om = (1 - e) * (1 + e)
    pref = e**2 * (3 - 2 * e**2) / (36 * om**2)
    for got, want, sc in [
        (c["g_ss"] - 1 / 3, 3 * k * pref, c["g_ss"]),
        (2 * c["g_sphi"] - 1 / 3, (3 + k) * pref, c["g_sphi"]),
        (c["g_phiphi"] - 1 / 3, pref, c["g_phiphi"]),
    ]:
        assert np.all(np.abs(got - want) <= 1e-12 * np.abs(sc))


def test_eta_zero_is_classical():
    cl = classical_coefficients()
    assert set(cl) == set(ENERGY_COEFFS)
    assert cl == {
        "abar_ss": 4.0, "abar_sphi": 2.0, "a_phiphi": 4.0,
        "bbar_ss": 0.0, "bbar_sphi": 0.0, "b_phis": 0.0, "b_phiphi": 0.0,
        "g_ss": 1 / 3, "g_sphi": 1 / 6, "g_phiphi": 1 / 3,
    }
    at0 = coefficients(0.0)
    for n in ENERGY_COEFFS:
        assert at0[n].shape == ()
        assert float(at0[n]) == cl[n]
        # and the limit: values at tiny eta approach the classical ones
        assert abs(float(coefficients(1e-7)[n]) - cl[n]) < 1e-6
    raw0 = raw_coefficients(0.0)
    assert float(raw0["alpha_ss"]) == 4.0 and float(raw0["alpha_sphi"]) == 2.0
    assert float(raw0["beta_ss"]) == 0.0 and float(raw0["beta_sphi"]) == 0.0


def test_k_bend():
    assert float(k_bend(0.0)) == 13 / 5
    for e in (1 - 1e-6, -(1 - 1e-6)):
        k1 = float(k_bend(e))
        assert abs(k1 - 3) < 1e-4
        assert abs(k1 - 2.999999999857896) < 1e-12  # value from the 50-digit reference
    e = np.concatenate([np.linspace(-0.999999, -1e-3, 301), np.linspace(1e-3, 0.999999, 301)])
    k = k_bend(e)
    assert np.all(k > 13 / 5) and np.all(k < 3)
    assert np.all(np.diff(k[e > 0]) > 0)  # increasing on (0, 1)


def _grid_pd():
    return np.concatenate([[1e-8, -1e-8, 1 - 1e-6, -(1 - 1e-6)], np.linspace(-0.9999, 0.9999, 401)])


def test_stretching_form_positive_definite():
    e = _grid_pd()
    c = coefficients(e)
    a, b, d = c["abar_ss"], c["abar_sphi"], c["a_phiphi"]
    om2 = ((1 - e) * (1 + e)) ** 2
    assert np.all(a > 0)
    assert np.all(a * d - b * b > 0)
    eig = np.linalg.eigvalsh(np.stack([np.stack([a, b], -1), np.stack([b, d], -1)], -2))
    assert np.all(eig > 0)
    # paper (below eq:ecouple): (abar_sphi+abar_phis)^2 - 4 abar_ss a_phiphi = -48/(1-eta^2)^2.
    # The left side cancels (terms ~ 16/(1-eta^2)^4), so compare on the scale of those terms.
    disc = (2 * b) ** 2 - 4 * a * d
    assert np.all(np.abs(disc - (-48 / om2)) <= 1e-13 * (4 * a * d))
    mid = np.abs(e) < 0.9
    assert np.allclose(disc[mid], -48 / om2[mid], rtol=1e-12, atol=0)


def test_bending_form_positive_definite():
    e = _grid_pd()
    c = coefficients(e)
    a, b, d = c["g_ss"], c["g_sphi"], c["g_phiphi"]
    assert np.all(a > 0)
    det = a * d - b * b
    assert np.all(det > 0)
    assert np.all((2 * b) ** 2 - 4 * a * d < 0)
    eig = np.linalg.eigvalsh(np.stack([np.stack([a, b], -1), np.stack([b, d], -1)], -2))
    assert np.all(eig > 0)
    # near |eta| = 1 the leading 1/(1-eta^2)^2 parts form a rank-one matrix (null vector
    # (1, -3), cf. K_phi = -3 K_s in the paper), so det cancels (by ~1e-10 at
    # 1 - 1e-6): check it against mpmath on the scale of the cancelling terms
    for ei, di, ai, dd in zip(e[:4], det[:4], a[:4], d[:4]):
        with mp.workdps(50):
            x = mp.mpf(float(ei))
            dref = REF["g_ss"](x) * REF["g_phiphi"](x) - REF["g_sphi"](x) ** 2
        assert abs(di - float(dref)) <= 1e-14 * ai * dd


# --- symbolic version -------------------------------------------------------------------
@pytest.fixture(scope="module")
def sx_funcs():
    x = ca.SX.sym("x")
    allc = dict(coefficients_sx(x))
    allc.update(raw_coefficients_sx(x))
    allc["k"] = k_bend_sx(x)
    names = list(allc)
    f = ca.Function("f", [x], [allc[n] for n in names])
    jf = ca.Function("jf", [x], [ca.jacobian(allc[n], x) for n in names])
    hf = ca.Function("hf", [x], [ca.hessian(allc[n], x)[0] for n in names])
    gf = ca.Function("gf", [x], [ca.gradient(allc[n], x) for n in names])  # reverse mode
    return names, f, jf, hf, gf


def _num_all(e):
    out = dict(coefficients(e))
    out.update(raw_coefficients(e))
    out["k"] = k_bend(e)
    return out


def test_sx_keys():
    x = ca.SX.sym("x")
    assert tuple(coefficients_sx(x)) == ENERGY_COEFFS
    assert ENERGY_COEFFS == ("abar_ss", "abar_sphi", "a_phiphi", "bbar_ss", "bbar_sphi",
                             "b_phis", "b_phiphi", "g_ss", "g_sphi", "g_phiphi")
    assert tuple(raw_coefficients_sx(x)) == RAW_COEFFS
    assert all(isinstance(v, ca.SX) for v in coefficients_sx(x).values())
    # only eta-dependent
    for v in coefficients_sx(x).values():
        assert ca.symvar(v) == [] or all(ca.is_equal(s, x) for s in ca.symvar(v))


def test_sx_matches_numeric(sx_funcs):
    names, f, *_ = sx_funcs
    out = f(ca.DM(GRID).T)
    num = _num_all(GRID)
    for n, o in zip(names, out):
        np.testing.assert_array_equal(np.array(o).ravel(), num[n])


def test_numeric_blocks_match_sx(sx_funcs):
    # coefficients() evaluates in mapped blocks of 1024 (zero padded): check a size that is
    # not a multiple against a direct call of an independently built SX Function
    names, f, *_ = sx_funcs
    e = np.random.default_rng(0).uniform(-0.999, 0.999, 1500)
    num = _num_all(e)
    for n, o in zip(names, f(ca.DM(e).T)):
        np.testing.assert_array_equal(np.array(o).ravel(), num[n])


def test_mx_and_vector_inputs():
    xm = ca.MX.sym("x")
    cm = coefficients_sx(xm)
    fm = ca.Function("fm", [xm], list(cm.values()))
    xv = ca.SX.sym("x", 3)
    cv = coefficients_sx(xv)
    fv = ca.Function("fv", [xv], list(cv.values()))
    e = np.array([-0.7, 1e-3, 0.45])
    num = coefficients(e)
    om = fm(ca.DM(e).T)
    ov = fv(e)
    for n, a, b in zip(ENERGY_COEFFS, om, ov):
        np.testing.assert_allclose(np.array(a).ravel(), num[n], rtol=1e-15, atol=0)
        np.testing.assert_allclose(np.array(b).ravel(), num[n], rtol=1e-15, atol=0)
    # gradient through MX at eta = 0 is finite
    gm = ca.Function("gm", [xm], [ca.gradient(cm["g_ss"], xm)])
    assert np.isfinite(float(gm(0.0)))


def test_sx_derivatives_finite_and_continuous(sx_funcs):
    names, f, jf, hf, gf = sx_funcs
    pts = [0.0, 1e-12, -1e-8, THR, -THR, np.nextafter(THR, 0), 0.9, -(1 - 1e-6)]
    for p in pts:
        for fun in (jf, hf, gf):
            vals = [float(v) for v in fun(p)]
            assert np.all(np.isfinite(vals)), (fun.name(), p)
    # continuity of the derivative across the switch and agreement with a centred FD
    h = 1e-6
    for s in (THR, -THR):
        below = [float(v) for v in jf(np.nextafter(s, 0))]
        above = [float(v) for v in jf(s)]
        fp = [float(v) for v in f(s + h)]
        fm = [float(v) for v in f(s - h)]
        fd = [(a - b) / (2 * h) for a, b in zip(fp, fm)]
        for n, lo, hi, d in zip(names, below, above, fd):
            sc = max(abs(hi), 1e-300)
            assert abs(lo - hi) <= 1e-12 * sc, n
            assert abs(hi - d) <= 1e-7 * sc, n
    # derivative at 0: odd functions have f'(0) = leading series coefficient, even ones 0
    d0 = dict(zip(names, [float(v) for v in jf(0.0)]))
    assert d0["g_ss"] == 0.0 and d0["abar_ss"] == 0.0 and d0["k"] == 0.0
    assert d0["bbar_ss"] == pytest.approx(-5 / 3, rel=1e-15)
    assert d0["b_phis"] == pytest.approx(-5 / 6, rel=1e-15)
    assert d0["b_phiphi"] == pytest.approx(1 / 6, rel=1e-15)
    assert d0["bbar_sphi"] == pytest.approx(-2 / 3, rel=1e-15)
    # forward and reverse mode agree
    for p in (0.2, 0.7):
        np.testing.assert_allclose([float(v) for v in jf(p)], [float(v) for v in gf(p)], rtol=1e-13)


def test_sx_no_intermediate_inf_nan():
    # the unselected closed-form branch is evaluated at a guarded argument, so *every*
    # node of the expression graph (not just the outputs) is finite, also at eta = 0
    x = ca.SX.sym("x")
    allc = dict(coefficients_sx(x))
    allc.update(raw_coefficients_sx(x))
    allc["k"] = k_bend_sx(x)
    f = ca.Function("f", [x], list(allc.values()))
    ins = f.instructions_sx()
    nodes = ca.Function("nodes", [x], [ins])
    io = {ca.OP_INPUT, ca.OP_OUTPUT}
    keep = [k for k in range(f.n_instructions()) if f.instruction_id(k) not in io]
    for p in (0.0, -0.0, 1e-300, np.nextafter(THR, 0), -0.3, 0.9):
        v = np.array(nodes(p)).ravel()[keep]
        assert np.all(np.isfinite(v)), p


def test_sx_derivative_vs_mpmath(sx_funcs):
    names, f, jf, *_ = sx_funcs
    ref_name = {n: n for n in names}
    for p in (1e-3, 0.3, np.nextafter(THR, 0), THR, 0.8, -0.95):
        got = dict(zip(names, [float(v) for v in jf(p)]))
        for n in names:
            with mp.workdps(50):
                d = mp.diff(REF[ref_name[n]], mp.mpf(float(p)))
            if abs(d) > 0:
                assert abs(got[n] - float(d)) <= 1e-11 * abs(float(d)), (n, p)


# --- input validation -----------------------------------------------------------------
@pytest.mark.parametrize("bad", [1.0, -1.0, 1.5, [0.2, 1.0], np.nan, [0.1, np.nan], np.inf])
def test_invalid_eta_raises(bad):
    for fn in (coefficients, raw_coefficients, k_bend):
        with pytest.raises(ValueError):
            fn(bad)


def test_shapes():
    e = np.linspace(-0.9, 0.9, 12).reshape(3, 4)
    c = coefficients(e)
    assert set(c) == set(ENERGY_COEFFS)
    assert all(v.shape == (3, 4) and v.dtype == np.float64 for v in c.values())
    np.testing.assert_array_equal(c["g_ss"][1], coefficients(e[1])["g_ss"])
    assert k_bend([0.1, 0.2]).shape == (2,)
    assert coefficients(np.empty(0))["g_ss"].shape == (0,)


# --- symmetry (property test) -----------------------------------------------------------
EVEN = ("abar_ss", "abar_sphi", "a_phiphi", "g_ss", "g_sphi", "g_phiphi", "alpha_ss",
        "alpha_sphi", "k")
ODD = ("bbar_ss", "bbar_sphi", "b_phis", "b_phiphi", "beta_ss", "beta_sphi")


@settings(max_examples=150, deadline=None)
@given(st.floats(min_value=0.0, max_value=1.0, exclude_max=True, allow_subnormal=False))
def test_parity(e):
    vp = _num_all(e)
    vm = _num_all(-e)
    for n in EVEN:
        assert vp[n] == vm[n], n
    for n in ODD:
        assert vp[n] == -vm[n], n
