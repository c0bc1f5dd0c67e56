"""Scenes: parameters, validation, intrinsic geometry (MODEL.md section 4)."""
import math

import numpy as np
import pytest

import casshell
from casshell import InputError, ConstrictionError
from casshell.problem.scenes import volvox, sphere


def test_volvox_defaults_follow_model_md():
    p = volvox.resolve()
    assert p == {"t": 0.15, "k": 2.0, "kp": 1.0, "ka": 1.0, "fp": 0.8, "fa": 1.0,
                 "s0": 1.5, "w": 0.2, "delta": 0.02, "sf": 1.5}


def test_kb_is_minus_k_and_conflicts_are_refused():
    assert volvox.resolve(kb=-8.5)["k"] == 8.5
    assert volvox.resolve(kb=-3, k=3)["k"] == 3
    with pytest.raises(InputError, match="disagree"):
        volvox.resolve(kb=-3, k=4)


def test_sf_follows_s0_unless_set():
    assert volvox.resolve(s0=1.2)["sf"] == 1.2
    assert volvox.resolve(s0=1.2, sf=1.0)["sf"] == 1.0


def test_intrinsic_geometry_regions():
    p = volvox.resolve(kb=-5, w=0.4)
    g = volvox.evaluate([0.3, 1.3, 2.5], p)
    np.testing.assert_allclose(g["k0s"], [1.0, -5.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(g["k0phi"], [1.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(g["f0s"], [0.8, 0.8, 1.0], atol=1e-12)
    np.testing.assert_allclose(g["r"], np.sin([0.3, 1.3, 2.5]))
    # eta = k0s t / (2 f0s f0phi)
    np.testing.assert_allclose(g["eta"], g["k0s"] * 0.15 / (2 * g["f0s"] * g["f0phi"]))


def test_pole_eta_values_of_model_md():
    p = volvox.resolve()
    eta = volvox.eta([0.0, math.pi], p)
    np.testing.assert_allclose(eta, [0.1171875, 0.075], rtol=1e-12)


@pytest.mark.parametrize("kw, match", [
    (dict(t=0), "t=0"), (dict(t=-1), "out of range"), (dict(w=0), "w=0"),
    (dict(fp=0), "fp=0"), (dict(delta=-0.1), "delta"), (dict(w=1.6), "s0 - w"),
    (dict(k=float("nan")), "not finite"), (dict(k="abc"), "not a number"),
    (dict(s0=4.0), "s0"), (dict(sf=3.5), "sf"),
])
def test_bad_values_name_the_parameter(kw, match):
    with pytest.raises(InputError, match=match):
        volvox.resolve(**kw)


def test_unknown_parameter_suggests_closest():
    with pytest.raises(InputError, match="did you mean 'delta'"):
        volvox.resolve(detla=0.1)


def test_constriction_refused_with_position_and_parameter_value():
    p = volvox.resolve(k=8.6, w=0.5)
    with pytest.raises(ConstrictionError) as err:
        volvox.check_constriction(p)
    msg = str(err.value)
    assert "k = 8.53333" in msg  # 2 fp^2 / t
    assert "s = 1." in msg  # inside the bend region (1.0, 1.5)
    # and the solve refuses before solving
    with pytest.raises(ConstrictionError):
        casshell.solve("volvox", "large-bending", params={"k": 8.6, "w": 0.5}, contact=False)
    # the classical model has no such limit
    assert casshell.solve("volvox", "classical", n=200,
                          params={"k": 8.6, "w": 0.5}, contact=False).converged


def test_constriction_limit_value_sf_option():
    # with sf = s0 - w the bend region is uncontracted: |eta| = 1 at k = 2 fa^2 / t
    p = volvox.resolve(k=14, w=0.5, sf=1.0)
    with pytest.raises(ConstrictionError, match="k = 13.3333"):
        volvox.check_constriction(p)


def test_custom_scene_in_a_few_lines():
    import casadi as ca

    cap = casshell.Scene(
        name="test-cap", length=1.0,
        midline=lambda s: (ca.sin(s), 1 - ca.cos(s), s),
        intrinsic=lambda s, p: (1 + 0 * s, 1 + 0 * s, p["k0"] + 0 * s, p["k0"] + 0 * s),
        params=(casshell.Param("t", 0.1, "thickness", lower=0), casshell.Param("k0", 1.5, "curvature")),
        ends=(casshell.POLE, casshell.FREE))
    sol = casshell.solve(cap, "classical", n=100, contact=False)
    assert sol.converged and sol.energy_mesh > 0


def test_scene_pole_must_have_zero_radius():
    import casadi as ca

    with pytest.raises(InputError, match="pole"):
        casshell.Scene(name="bad", length=1.0, midline=lambda s: (1 + 0 * s, s, 0 * s),
                       intrinsic=lambda s, p: (1, 1, 0, 0),
                       params=(casshell.Param("t", 0.1, "thickness", lower=0),))


def test_nonpositive_intrinsic_stretch_refused():
    import casadi as ca

    sc = casshell.Scene(
        name="bad-stretch", length=math.pi, midline=lambda s: (ca.sin(s), -ca.cos(s), s),
        intrinsic=lambda s, p: (1 - 2 * s / math.pi, 1 + 0 * s, 1 + 0 * s, 1 + 0 * s),
        params=(casshell.Param("t", 0.1, "thickness", lower=0),))
    with pytest.raises(InputError, match="f0s"):
        casshell.solve(sc, "classical", n=100, contact=False)


def test_midline_must_be_arclength_parametrised_with_its_tangent_angle():
    import casadi as ca

    with pytest.raises(InputError, match="arclength"):
        casshell.Scene(name="bad-psi", length=1.0, midline=lambda s: (ca.sin(s), -ca.cos(s), 0 * s),
                       intrinsic=lambda s, p: (1 + 0 * s, 1 + 0 * s, 1 + 0 * s, 1 + 0 * s),
                       params=(casshell.Param("t", 0.1, "thickness", lower=0),),
                       ends=(casshell.POLE, casshell.FREE))
    with pytest.raises(InputError, match="axis"):
        casshell.Scene(name="through-axis", length=4.0, midline=lambda s: (ca.sin(s), -ca.cos(s), s),
                       intrinsic=lambda s, p: (1 + 0 * s, 1 + 0 * s, 1 + 0 * s, 1 + 0 * s),
                       params=(casshell.Param("t", 0.1, "thickness", lower=0),),
                       ends=(casshell.POLE, casshell.FREE))


def test_thickness_must_be_positive_even_without_a_declared_bound():
    import casadi as ca

    sc = casshell.Scene(name="no-bound", length=1.0, midline=lambda s: (ca.sin(s), -ca.cos(s), s),
                        intrinsic=lambda s, p: (1 + 0 * s, 1 + 0 * s, 2 + 0 * s, 2 + 0 * s),
                        params=(casshell.Param("t", 0.1, "thickness"),),
                        ends=(casshell.POLE, casshell.FREE))
    for t in (-0.1, 0.0):
        with pytest.raises(InputError, match="thickness must be > 0"):
            casshell.solve(sc, "classical", n=64, params={"t": t}, contact=False)
