"""Energy models: eq:edens2, eq:edensk, their split and limits."""
import numpy as np
import pytest

from casshell.problem.models import get_model
from casshell import InputError

RNG = np.random.default_rng(7)


def test_classical_density_is_eq_edens2():
    es, ephi, Ks, Kphi = RNG.normal(size=(4, 50))
    t = 0.15
    out = get_model("classical").evaluate(es, ephi, Ks, Kphi, t)
    expected = 2 * (t * (es**2 + es * ephi + ephi**2) + t**3 / 12 * (Ks**2 + Ks * Kphi + Kphi**2))
    np.testing.assert_allclose(out["total"], expected, rtol=1e-14)
    assert np.all(out["couple"] == 0)


@pytest.mark.parametrize("eta", [1e-5, 1e-6])
def test_large_bending_tends_to_classical_linearly_in_eta(eta):
    """Coupling moduli are O(eta), the others classical + O(eta^2)."""
    es, ephi, Ks, Kphi = RNG.normal(size=(4, 50))
    t = 0.1
    cl = get_model("classical").evaluate(es, ephi, Ks, Kphi, t)["total"]
    lb = get_model("large-bending").evaluate(es, ephi, Ks, Kphi, t, eta * np.ones(50))["total"]
    lb2 = get_model("large-bending").evaluate(es, ephi, Ks, Kphi, t, 0.5 * eta * np.ones(50))["total"]
    d1, d2 = np.abs(lb - cl), np.abs(lb2 - cl)
    scale = t * (es**2 + ephi**2) + t**3 * (Ks**2 + Kphi**2)
    assert np.all(d1 < 20 * eta * scale)
    np.testing.assert_allclose(d1 / d2, 2.0, rtol=1e-2)


def test_stretch_and_bend_parts_match_eq_estretch_eq_ebend():
    """eq:estretch and eq:ebend: differences to the classical parts in closed form.

    As printed, eq:estretch/eq:ebend omit the prefactor C h eps^3 / 2 (t/2, t^3/2 here)
    that their left-hand sides carry; it follows from eq:coeffs2 and eq:edensk."""
    from casshell.problem.coefficients import k_bend

    eta = np.linspace(-0.95, 0.95, 41)
    es, ephi, Ks, Kphi = RNG.normal(size=(4, eta.size))
    t = 0.2
    lb = get_model("large-bending").evaluate(es, ephi, Ks, Kphi, t, eta)
    cl = get_model("classical").evaluate(es, ephi, Ks, Kphi, t)
    om = (1 - eta) * (1 + eta)
    ds = 0.5 * t * eta**2 * (2 - eta**2) / om**2 * (2 * es + ephi) ** 2
    db = 0.5 * t**3 * eta**2 * (3 - 2 * eta**2) / (36 * om**2) * (3 * Ks + Kphi) * (k_bend(eta) * Ks + Kphi)
    np.testing.assert_allclose(lb["stretch"] - cl["stretch"], ds, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lb["bend"] - cl["bend"], db, rtol=1e-9, atol=1e-12)


def test_resultants_are_derivatives_of_the_density():
    eta = RNG.uniform(-0.9, 0.9, 20)
    x = RNG.normal(size=(4, 20))
    t = 0.15
    md = get_model("large-bending")
    out = md.evaluate(*x, t, eta)
    for i, key in enumerate(("n_s", "n_phi", "m_s", "m_phi")):
        h = 1e-6
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        fd = (md.evaluate(*xp, t, eta)["total"] - md.evaluate(*xm, t, eta)["total"]) / (2 * h)
        np.testing.assert_allclose(out[key], fd, rtol=1e-6, atol=1e-10)


def test_density_is_positive_semidefinite_near_constriction():
    eta = np.array([-0.999, -0.99, 0.5, 0.999])
    for _ in range(20):
        x = RNG.normal(size=(4, eta.size))
        assert np.all(get_model("large-bending").evaluate(*x, 0.15, eta)["total"] >= 0)


def test_constricted_eta_refused_and_unknown_model():
    with pytest.raises(InputError):
        get_model("large-bending").evaluate(0.1, 0.1, 0.1, 0.1, 0.15, 1.0)
    with pytest.raises(InputError, match="unknown model"):
        get_model("clasical")
