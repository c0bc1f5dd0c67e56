"""The Newton machinery: banded LU, the KKT check from Newton's own evaluation, and the
Newton start from the undeformed shape against IPOPT."""
import numpy as np
import pytest

import casshell
from casshell.linalg import banded
from casshell.discrete.boxscheme import get_discretisation
from casshell.discrete.kkt import get_kkt
from casshell.discrete.mesh import make_mesh
from casshell.discrete.nlp import ipopt_nlp
from casshell.problem.models import get_model
from casshell.problem.scenes import get_scene
from casshell.solvers.homotopy import homotopy as _homotopy
from casshell.solvers.newton import FixedProblem


def _random_band(n, kl, ku, rng):
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + ku + 1)):
            A[i, j] = rng.standard_normal()
    A[np.arange(n), np.arange(n)] *= 1e-6  # small pivots: row interchanges needed
    return A


@pytest.mark.parametrize("compiled", [True, False])
def test_banded_lu_solves_with_pivoting(monkeypatch, compiled):
    if not compiled:
        monkeypatch.setattr(banded, "_library", lambda: None)
    elif not banded.compiled_available():
        pytest.skip("no C compiler")
    rng = np.random.default_rng(3)
    n, kl = 60, 5
    A = _random_band(n, kl, kl, rng)
    r, c = np.nonzero(A)
    ab = np.zeros((n, 3 * kl + 1))
    ab.ravel()[banded.band_index(r, c, n, kl, kl)] = A[r, c]
    piv = banded.band_factor(ab, n, kl, kl)
    B = rng.standard_normal((n, 2))
    X = banded.band_solve(ab, piv, n, kl, kl, B)
    np.testing.assert_allclose(A @ X, B, atol=1e-10)
    np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=1e-8, atol=1e-10)


def test_banded_lu_refuses_a_singular_matrix():
    A = np.diag([1.0, 2.0, 0.0, 3.0])
    r, c = np.nonzero(A)
    ab = np.zeros((4, 4))
    ab.ravel()[banded.band_index(r, c, 4, 1, 1)] = A[r, c]
    with pytest.raises(np.linalg.LinAlgError):
        banded.band_factor(ab, 4, 1, 1)


@pytest.mark.parametrize("model", ["classical", "large-bending"])
def test_newton_kkt_check_equals_the_discretisation_check(model):
    """The stationarity measured from Newton's last evaluation is the one of
    Discretisation.stationarity (same definition, independent assembly)."""
    sol = casshell.solve("volvox", model, n=200, params={"kb": -8.5, "w": 0.5}, contact=False)
    assert sol.status.solver is casshell.Solver.NEWTON and sol.converged
    sc, md = get_scene("volvox"), get_model(model)
    disc = get_discretisation(sc, md, 200)
    pvec = sc.vector(sol.params)
    K = get_kkt(disc, "k", sol.s)
    lbx, _ = disc.bounds(sol.s)
    xfix = lbx[K.fix_idx]
    x = np.concatenate([sol.rt, sol.psit, sol.fs])
    hom = _homotopy(disc, sol.s, pvec)  # a Newton solution with its multipliers
    assert hom is not None
    xh, lam = hom.x, hom.lam
    np.testing.assert_allclose(xh, x, atol=1e-9)
    geo, _ = K.data(sol.s, pvec, derivative=False)
    c = disc.scale / disc.stiffness(geo)
    mine = K.stationarity(K.evaluate(K.z_from(xh, lam), geo, None, c, xfix))
    assert mine[0] < 1e-7 and mine[1] < 1e-10  # at the solution: both near rounding
    # away from it (a perturbation far above rounding) the two measures coincide
    rng = np.random.default_rng(0)
    xp = xh * (1 + 1e-6 * rng.standard_normal(len(xh)))
    xp[K.fix_idx] = xfix
    lp = lam * (1 + 1e-6 * rng.standard_normal(len(lam)))
    mine = K.stationarity(K.evaluate(K.z_from(xp, lp), geo, None, c, xfix))
    theirs = ipopt_nlp(disc).stationarity(sol.s, pvec, xp, lp)
    assert mine[0] > 1e-6
    assert mine[0] == pytest.approx(theirs[0], rel=1e-6)
    assert mine[1] == pytest.approx(theirs[1], rel=1e-6)


@pytest.mark.parametrize("model, kb, w", [("classical", -8.5, 0.5), ("large-bending", -8.5, 0.5),
                                          ("large-bending", -2.0, 0.2)])
def test_newton_cascade_finds_the_ipopt_minimum(model, kb, w):
    """The default pipeline (Newton from the undeformed shape on n/4, then n/2, n) and
    IPOPT on every mesh reach the same minimum."""
    a = casshell.solve("volvox", model, n=400, params={"kb": kb, "w": w}, contact=False)
    b = casshell.solve("volvox", model, n=400,
                       params={"kb": kb, "w": w}, solver="ipopt", contact=False)
    assert a.converged and b.converged
    assert a.status.solver is casshell.Solver.NEWTON and b.status.solver is casshell.Solver.IPOPT
    assert abs(a.energy_mesh - b.energy_mesh) <= 1e-10 * sum(
        abs(v) for v in a.energy_split_mesh.values())
    assert abs(a.d_mesh - b.d_mesh) < 1e-9


def test_homotopy_declines_a_branch_with_a_fold():
    """Past the fold of a multivalued width the continuation in the intrinsic geometry
    meets a fold: the Newton start gives up (None) and the solve falls back to IPOPT."""
    sc, md = get_scene("volvox"), get_model("classical")
    p = sc.resolve(None, k=8.0, w=0.7)
    nodes = make_mesh(sc, p, 100)
    disc = get_discretisation(sc, md, 100)
    assert _homotopy(disc, nodes, sc.vector(p)) is None
    sol = casshell.solve("volvox", "classical", n=400, params={"k": 8.0, "w": 0.7}, contact=False)
    assert sol.converged


@pytest.mark.slow  # n = 6400
def test_stiff_fine_mesh_converges_at_the_rounding_floor():
    """|eta| = 0.99 of the constriction on n = 6400: casshell's KKT residual (2.5e-6)
    is above STATIONARITY_TOL but below its rounding floor (the change under a 4-ulp
    perturbation, 3.8e-5): accepted, with a message; the independent check agrees."""
    from casshell.solvers.newton import STATIONARITY_TOL
    from casshell.verify import stationarity

    t = 0.15
    sol = casshell.solve("volvox", "large-bending", n=6400, contact=False,
                         params={"t": t, "k": 0.99 * 2 * 0.64 / t, "delta": 0.02, "w": 0.5})
    assert sol.converged
    assert sol.stationarity > STATIONARITY_TOL and "rounding floor" in sol.message
    chk = stationarity.projected_gradient(sol)
    assert stationarity.passes(chk, threshold=max(stationarity.THRESHOLD,
                                                  10 * stationarity.rounding_floor(sol)))


def test_rounding_floor_does_not_excuse_an_unconverged_point():
    """The floor is the change of the residual under a perturbation, not the perturbed
    residual: at a point far from the solution it stays far below the residual."""
    sc, md = get_scene("volvox"), get_model("large-bending")
    p = sc.resolve(None, k=8.5, w=0.5)
    nodes = make_mesh(sc, p, 200)
    disc = get_discretisation(sc, md, 200)
    K = get_kkt(disc, "k", nodes)
    lbx, _ = disc.bounds(nodes)
    geo, _ = K.data(nodes, sc.vector(p), derivative=False)
    c = disc.scale / disc.stiffness(geo)
    z = K.z_from(disc.initial_guess(nodes), np.zeros(200))  # the undeformed shape
    rel, _ = K.stationarity(K.evaluate(z, geo, None, c, lbx[K.fix_idx]))
    assert rel > 1e-2
    assert FixedProblem(disc, nodes, sc.vector(p)).floor(z) < 1e-6 * rel
