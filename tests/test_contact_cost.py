"""The fast paths of contact against the direct computations they replace: candidates
by a k-d tree against the search over all pairs, the Jacobian assembled from its parts
against the block matrix, the thickness kept against a fresh evaluation, and a trace
with contact whose points before any candidate lie on the contact-free branch."""
import numpy as np
import pytest
import scipy.sparse as sps

import casshell
from casshell.continuation.contactfactor import _openblas_threads, one_blas_thread, solve_many
from casshell.continuation.system import ShellSystem
from casshell.discrete.contact import ContactGeometry, Gap
from casshell.problem.contact import ContactSpec
from casshell.problem.models import get_model
from casshell.problem.scenes import get_scene

from helpers import random_contact_state, sphere_contact_system


def _all_pairs(rt, zt, h, A, previous, margin, per_node=3):
    """The self candidates by measuring every node against every segment and vertex."""
    X = np.column_stack([rt, zt])
    n = len(rt) - 1
    a = X[:-1]
    t = X[1:] - a
    L2 = np.einsum("ij,ij->i", t, t)
    Am = 0.5 * (A[1:] + A[:-1])
    hs = np.maximum(h[:-1], h[1:])
    sides = {(g.node, g.segment): g.side for g in previous if g.kind == "self"}
    d = X[:, None, :] - a[None, :, :]
    u = np.einsum("ijk,jk->ij", d, t) / L2[None, :]
    cross = (d[..., 1] * t[None, :, 0] - d[..., 0] * t[None, :, 1]) / np.sqrt(L2)[None, :]
    gap_s = np.abs(cross) - 0.5 * (h[:, None] + hs[None, :])
    nodes = np.arange(n + 1)
    far_s = np.abs(A[:, None] - Am[None, :]) > np.pi * np.maximum(h[:, None], hs[None, :])
    ok_s = far_s & (np.arange(n)[None, :] > nodes[:, None]) & (u >= 0) & (u <= 1)
    before = np.concatenate([np.ones((n + 1, 1), bool), u > 1], axis=1)
    after = np.concatenate([u < 0, np.ones((n + 1, 1), bool)], axis=1)
    dist_v = np.hypot(X[:, None, 0] - X[None, :, 0], X[:, None, 1] - X[None, :, 1])
    gap_v = dist_v - 0.5 * (h[:, None] + h[None, :])
    far_v = np.abs(A[:, None] - A[None, :]) > np.pi * np.maximum(h[:, None], h[None, :])
    ok_v = far_v & (nodes[None, :] > nodes[:, None]) & before & after
    ok_s &= gap_s < margin * h[:, None]
    ok_v &= gap_v < margin * h[:, None]
    out = []
    for i in np.flatnonzero(ok_s.any(axis=1) | ok_v.any(axis=1)):
        cand = [(gap_s[i, j], "self", int(j)) for j in np.flatnonzero(ok_s[i])]
        cand += [(gap_v[i, j], "node", int(j)) for j in np.flatnonzero(ok_v[i])]
        for _, kind, j in sorted(cand)[:per_node]:
            if kind == "self":
                out.append(Gap("self", int(i), j, sides.get((int(i), j), float(np.sign(cross[i, j])) or 1.0)))
            else:
                out.append(Gap("node", int(i), j))
    return out


def _folded(rng, n, gap):
    """A hairpin midline whose arms lie ``gap`` apart (plus noise), with thicknesses."""
    s = np.linspace(0, 1, n + 1)
    ang = np.pi * np.clip((s - 0.4) / 0.2, 0, 1)  # straight, a half turn, straight back
    ds = np.diff(s)
    rt = np.concatenate([[0.0], np.cumsum(np.cos(ang[:-1]) * ds)]) + 0.5
    zt = np.concatenate([[0.0], np.cumsum(np.sin(ang[:-1]) * ds)])
    zt *= gap / max(zt.max(), 1e-12)
    rt += 1e-3 * rng.standard_normal(n + 1)
    zt += 1e-3 * rng.standard_normal(n + 1)
    h = 0.02 + 0.01 * rng.random(n + 1)
    return rt, zt, h


class _Geom:
    _far_pairs = ContactGeometry._far_pairs  # (the node pairs: no earlier search kept)

    def __init__(self, margin):
        self.spec = ContactSpec(margin=margin)
        self._pairs = None


@pytest.mark.parametrize("seed", range(6))
def test_self_candidates_by_kd_tree_match_all_pairs(seed):
    """The k-d tree search finds exactly the candidates (kinds, nodes, segments, sides)
    of the search over all pairs, on hairpins whose arms touch, nearly touch or cross
    (the sides of earlier candidates kept)."""
    rng = np.random.default_rng(seed)
    found = 0
    for gap in (0.01, 0.03, 0.05, 0.2):
        for margin in (0.25, 1.0):
            rt, zt, h = _folded(rng, 120 + 40 * seed, gap)
            geom = _Geom(margin)
            A = ContactGeometry.arclength(None, rt, zt)
            ref = _all_pairs(rt, zt, h, A, (), margin)
            prev = [Gap(g.kind, g.node, g.segment, -g.side) if g.kind == "self" and rng.random() < 0.3
                    else g for g in ref]
            got = ContactGeometry._self_candidates(geom, rt, zt, h, A, prev)
            assert got == _all_pairs(rt, zt, h, A, prev, margin)
            found += len(got)
    assert found > 0  # the shapes do come within the margin


@pytest.mark.parametrize("gaps", [
    [Gap("wall", i) for i in range(1, 16)],
    [Gap("axis", 3), Gap("axis", 5)],
    [Gap("self", 2, 12, 1.0), Gap("self", 3, 11, -1.0), Gap("node", 4, 13)], []])
@pytest.mark.parametrize("smoothing", [None, 0.01])
def test_jacobian_from_its_parts_is_the_block_matrix(gaps, smoothing):
    """J assembled from the evaluation's parts equals the block matrix of the same
    parts, entry for entry and with the same nonzeros."""
    base, cs = sphere_contact_system(gaps, smoothing)
    rng = np.random.default_rng(3)
    w = random_contact_state(base, cs, rng)
    P = cs.evaluate(w)
    if not gaps:
        ref = P.hb.J.tocsc()
    else:
        Ik = sps.identity(cs.k, format="csr")
        Dn = None if smoothing is None else sps.diags(P.diag)
        blocks = [[P.hb.J, None, P.D.T, None],
                  [None, sps.csr_matrix(P.S), -Ik, -sps.csr_matrix(P.Gp).T],
                  [P.D, -Ik, None, None], [None, sps.csr_matrix(P.row_gap), None, Dn]]
        if cs.o:
            u = sps.csr_matrix(cs.uz[:, None])
            for row in blocks:
                row.append(None)
            blocks[2][4] = u
            blocks.append([None, None, u.T, None, None])
        ref = sps.bmat(blocks, format="csc")
    J = P.J
    assert J.shape == ref.shape and abs(J - ref).max() == 0.0
    J, ref = J.copy(), ref.copy()  # (J's structure holds every entry the gaps can fill:
    J.eliminate_zeros()            # compared without explicit zeros, on copies, the
    ref.eliminate_zeros()          # shell block's pattern being shared)
    assert J.nnz == ref.nnz and abs(abs(J) > 0).sum() == ref.nnz


def test_thickness_kept_is_a_fresh_evaluation():
    """The thickness kept for a parameter vector is what a new geometry computes, for
    other vectors and directions too, and cannot be written to."""
    base, cs = sphere_contact_system([], None)
    geom = cs.geometry
    for f in (1.0, 1.05, 1.0):
        p = base.pvec(f)
        d = np.zeros(len(p))
        d[0] = 1.0
        for direction in (None, d):
            h, dh = geom.thickness(p, direction)
            fresh = ContactGeometry(base.disc, base.nodes, geom.spec).thickness(p, direction)
            assert np.array_equal(h, fresh[0]) and np.array_equal(dh, fresh[1])
            with pytest.raises(ValueError):
                h[0] = 1.0


def test_one_blas_thread_is_restored():
    """Inside one_blas_thread OpenBLAS runs on one thread, and after it on as many as
    before (also after an error inside)."""
    libs = _openblas_threads()
    if not libs:
        pytest.skip("no bundled OpenBLAS")
    before = [get() for get, _ in libs]
    with pytest.raises(RuntimeError):
        with one_blas_thread():
            assert [get() for get, _ in libs] == [1] * len(libs)
            raise RuntimeError
    assert [get() for get, _ in libs] == before


def test_points_before_any_candidate_lie_on_the_contact_free_branch():
    """A trace with contact (n = 100) agrees with the contact-free equations where no
    candidate is held: each such point, solved again by Newton on the contact-free
    system at its k, moves by rounding only; and its points and folds pass the
    independent geometric check."""
    br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, params={"w": 0.8}, n=100, levels=1,
                        contact=True, progress=False)
    assert br.complete
    first = next(i for i, p in enumerate(br.contact["points"]) if p["candidates"])
    assert 5 < first < len(br.points) - 5
    sc = br.scene
    system = ShellSystem(sc, br.model, "k", {**br.params, "k": 0.0}, br.n, nodes=br.nodes)
    from casshell.continuation.core import Continuer

    cont = Continuer(system, mu_scale=8.0)
    for i in range(1, first):
        x, lam = br.states[i]
        w = np.append(system.kkt.z_from(x, lam), br.points[i].value)
        st = cont.solve_at(w)
        assert st is not None
        assert np.max(np.abs(system.x_of(st) - x)) < 1e-8 * (1 + np.max(np.abs(x)))
    assert all(p.min_gap > -1e-6 and not p.self_intersects for p in br.points)
    assert br.contact["events"] and br.contact["events"][0]["kind"] == "contact"


def test_many_right_hand_sides_solved_row_by_row_as_one_by_one():
    """solve_many gives the banded solve's results to the last bit (the same operations
    per right-hand side), and solves the system."""
    volvox = get_scene("volvox")
    p = volvox.resolve({}, w=0.8, k=3.0)
    base = ShellSystem(volvox, get_model("classical"), "k", p, 80)
    rng = np.random.default_rng(5)
    x0 = base.disc.initial_guess(base.nodes) * (1 + 0.01 * rng.standard_normal(base.disc.nx))
    w = np.append(base.kkt.z_from(x0, 0.1 * rng.standard_normal(base.m)), 3.0)
    P = base.evaluate(w)
    fac = base.kkt.factor(P)
    B = rng.standard_normal((len(P.F), 37))
    X = solve_many(fac, B)
    assert np.array_equal(X, fac.solve(B))
    assert np.max(np.abs(P.J @ X - B)) < 1e-9 * np.max(np.abs(B))


@pytest.mark.parametrize("gaps", [
    [Gap("wall", i) for i in range(1, 16)],
    [Gap("self", 2, 12, 1.0), Gap("self", 3, 11, -1.0), Gap("node", 4, 13), Gap("wall", 8)]])
@pytest.mark.parametrize("smoothing", [None, 0.01])
def test_border_solve_and_local_gradient_match_dense_algebra(gaps, smoothing):
    """The solve through the banded block and the reduced border (the coordinates'
    multipliers eliminated) equals a dense solve of J, for one and for many right-hand
    sides; the local gradient's products with the sums over the points after are those
    of the coordinates' gradient D; without smoothing the inertia from the border is
    that of the dense J's eigenvalues."""
    from casshell.continuation.contactfactor import up, up_transpose

    base, cs = sphere_contact_system(gaps, smoothing)
    rng = np.random.default_rng(5)
    w = random_contact_state(base, cs, rng)
    P = cs.evaluate(w)
    D = P.D.toarray()
    Y = rng.standard_normal((cs.N, 3))
    v = rng.standard_normal(cs.k)
    assert np.allclose(up(P.Dl @ Y), D @ Y, rtol=0, atol=1e-12 * np.abs(D).sum())
    assert np.allclose(P.Dl.rmatvec(up_transpose(v)), D.T @ v, rtol=0,
                       atol=1e-12 * np.abs(D).sum())
    J = P.J.toarray()
    B = rng.standard_normal((cs.size, 4))
    fac = cs.factor(P)
    assert fac.sparse is None  # (the banded path, not the fallback)
    ref = np.linalg.solve(J, B)
    got = fac.solve(B)
    assert np.max(np.abs(got - ref)) < 1e-9 * np.max(np.abs(ref))
    assert np.max(np.abs(fac.solve(B[:, 0]) - ref[:, 0])) < 1e-9 * np.max(np.abs(ref))
    if smoothing is None:
        eig = np.linalg.eigvalsh(0.5 * (J + J.T))
        assert fac.negative() == int(np.sum(eig < 0))
