"""The cheaper paths of the contact equations give the values of what they replace, bit
for bit: the thickness at the gaps' points alone, the structure of the coordinates'
gradient shared by systems of the same points, the stationarity units made on first
use, the small LU by LAPACK's getrf directly, the border's kept work array, the local
gradient times a few columns and U T U^T in place."""
import weakref

import numpy as np
import pytest
import scipy.linalg as sla

from casshell.continuation import contactstructure
from casshell.continuation import contactfactor
from casshell.continuation.contact import ContactSystem
from casshell.discrete.contact import Gap
from casshell.linalg import border

from helpers import random_contact_state, sphere_contact_system

GAPS = [Gap("self", 2, 12, 1.0), Gap("self", 3, 11, -1.0), Gap("node", 4, 13),
        Gap("wall", 8), Gap("wall", 20)]


def _parts(P):
    return [P.F, P.Fmu, P.J.toarray(), P.S, P.Gp, P.units, P.hb.data, P.Dl.data, P.Ddata]


@pytest.mark.parametrize("seed", range(3))
def test_thickness_at_some_nodes_is_the_full_thickness_there(seed):
    """ContactGeometry.thickness_at equals thickness at those nodes, for counts in and
    between the padded sizes, with and without a direction, and none."""
    base, cs = sphere_contact_system(GAPS, n=64)
    g = cs.geometry
    rng = np.random.default_rng(seed)
    for mu in rng.uniform(1.0, 1.1, 3):
        pv = base.pvec(mu)
        for direction in (None, base.path.direction(mu)):
            h, dh = g.thickness(pv, direction)
            for count in (0, 1, 7, 8, 9, 16, 31, 40, 64, 65):
                idx = np.sort(rng.choice(len(h), count, replace=False))
                a, b = g.thickness_at(idx, pv, direction)
                assert np.array_equal(a, h[idx]) and np.array_equal(b, dh[idx])
            assert np.any(dh != 0) or direction is None


@pytest.mark.parametrize("smoothing", [None, 1e-4])
def test_evaluation_as_with_the_full_thickness_and_a_fresh_structure(smoothing, monkeypatch):
    """A random contact state: the evaluation (F, dF/dmu, J and its parts, the units)
    equals the one with the thickness at every node and the structure built afresh
    (no cache), and a second system of the same points but other gaps shares the
    structure and evaluates as a fresh one."""
    base, cs = sphere_contact_system(GAPS, smoothing, n=24)
    rng = np.random.default_rng(5)
    w = random_contact_state(base, cs, rng)
    fast = _parts(cs.evaluate(w))
    g = cs.geometry
    monkeypatch.setattr(g, "thickness_at",
                        lambda idx, p, d=None: tuple(a[idx] for a in g.thickness(p, d)))
    monkeypatch.setattr(contactstructure, "_STRUCTURES", weakref.WeakKeyDictionary())
    fresh = ContactSystem(base, g, GAPS, smoothing=smoothing)
    for a, b in zip(fast, _parts(fresh.evaluate(w))):
        assert np.array_equal(a, b)
    # the same points, another node gap (its points among the others)
    other = [GAPS[0], GAPS[1], GAPS[3], GAPS[4], Gap("node", 4, 12)]
    s1 = ContactSystem(base, g, other, smoothing=smoothing)
    assert s1._D_from is fresh._D_from  # (shared)
    monkeypatch.setattr(contactstructure, "_STRUCTURES", weakref.WeakKeyDictionary())
    s2 = ContactSystem(base, g, other, smoothing=smoothing)
    assert s2._D_from is not s1._D_from
    w1 = random_contact_state(base, s1, rng)
    for a, b in zip(_parts(s1.evaluate(w1)), _parts(s2.evaluate(w1))):
        assert np.array_equal(a, b)
    f1, f2 = s1.factor(s1.evaluate(w1)), s2.factor(s2.evaluate(w1))
    B = rng.standard_normal((s1.size, 2))
    assert np.array_equal(f1.solve(B), f2.solve(B))


def test_units_on_first_use_are_the_eager_ones():
    """ContactPoint.units, made when first asked for, equals the shell's units plus
    |D|^T |pi| computed at once, also after the state w is changed in place."""
    base, cs = sphere_contact_system(GAPS, 1e-4, n=24)
    w = random_contact_state(base, cs, np.random.default_rng(2))
    P = cs.evaluate(w)
    ref = base.kkt.units(P.base) + (np.abs(P.D).T @ np.abs(w[cs.sPi]))[:cs.nf]
    w[cs.sPi] = 7.0  # (the units belong to the evaluation, not to the array)
    assert np.allclose(P.units, ref, rtol=1e-14, atol=0)
    assert P.units is P.units


@pytest.mark.parametrize("seed", range(3))
def test_small_lu_is_scipys(seed):
    """_lu_factor gives sla.lu_factor's factors and pivots exactly; ValueError on a
    non-finite matrix; an exactly singular one a zero pivot."""
    rng = np.random.default_rng(seed)
    R = rng.standard_normal((37, 37))
    lu, piv = contactfactor._lu_factor(R.copy())
    ref = sla.lu_factor(R, check_finite=True)
    assert np.array_equal(lu, ref[0]) and np.array_equal(piv, ref[1])
    bad = R.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ValueError):
        contactfactor._lu_factor(bad)
    R[:, 5] = 0.0
    assert np.min(np.abs(np.diag(contactfactor._lu_factor(R)[0]))) == 0.0


@pytest.mark.skipif(not border.available(), reason="no C compiler")
def test_border_work_array_kept_between_calls():
    """border_schur on one pattern with different values, one after the other (its work
    array reused), equals each on a fresh pattern."""
    base, cs = sphere_contact_system(GAPS, n=24)
    rng = np.random.default_rng(11)
    P1 = cs.evaluate(random_contact_state(base, cs, rng))
    P2 = cs.evaluate(random_contact_state(base, cs, rng))
    pat = contactfactor.border_pattern(cs)
    T1 = border.border_schur(base.kkt.factor(P1.hb).lu, pat, P1.Dl.data)
    T2 = border.border_schur(base.kkt.factor(P2.hb).lu, pat, P2.Dl.data)
    for P, T in ((P1, T1), (P2, T2)):
        new = border.BorderPattern(*cs._Dl_csr, base.kkt._band.pos)
        assert np.array_equal(T, border.border_schur(base.kkt.factor(P.hb).lu, new, P.Dl.data))
    assert not np.array_equal(T1, T2)


def test_local_gradient_few_columns_and_up_both():
    """Dl @ Y for a few columns equals the summing matrix's product (and the dense
    one); U T U^T in place equals up(up(T).T).T."""
    base, cs = sphere_contact_system(GAPS, n=24)
    rng = np.random.default_rng(4)
    P = cs.evaluate(random_contact_state(base, cs, rng))
    Dl = P.Dl
    _, cols, R, (k, N) = Dl.pattern
    dense = np.zeros((k, N))
    np.add.at(dense, (Dl.pattern[0], cols), Dl.data)
    for m in (1, 2, 4, 6):
        Y = rng.standard_normal((N, m))
        out = Dl @ Y
        assert np.array_equal(out, R @ (Dl.data[:, None] * Y[cols]))
        assert np.allclose(out, dense @ Y, rtol=1e-13, atol=1e-13)
    T = rng.standard_normal((k, k))
    assert np.array_equal(contactfactor._up_both(T.copy()),
                          contactfactor.up(contactfactor.up(T).T).T)


def _hairpin(g: float, shift: float, n1: int = 65):
    """A U of two legs 2 units long, g apart, joined by a half circle: nodes far apart
    along the sheet and near each other in space (n1 nodes)."""
    leg = (n1 - 5) // 2
    z = np.linspace(2.0, 0.0, leg)
    th = np.linspace(np.pi, 2 * np.pi, 7)[1:-1]
    rt = np.concatenate([np.full(leg, 0.6 - g / 2), 0.6 + g / 2 * np.cos(th),
                         np.full(leg, 0.6 + g / 2)])
    zt = np.concatenate([z, g / 2 * np.sin(th), z[::-1]]) + shift
    return rt, zt


def test_self_search_from_kept_pairs_is_a_fresh_search():
    """The self candidates of a closing hairpin, step by step (the pairs of an earlier
    wider search reused while they must hold every pair that qualifies), equal those of
    a fresh search at every step; most steps reuse, some search again, and the
    candidates appear as the legs close."""
    from casshell.discrete.contact import ContactGeometry
    from casshell.problem.contact import ContactSpec

    base, cs = sphere_contact_system(GAPS, n=64)
    spec = ContactSpec(self_contact=True, axis=False)
    kept = ContactGeometry(base.disc, base.nodes, spec)
    h = np.full(65, 0.05)
    rng = np.random.default_rng(8)
    reused, found = 0, 0
    for step, g in enumerate(np.linspace(0.2, 0.04, 80)):
        rt, zt = _hairpin(g, 0.002 * step)
        rt = rt + 1e-4 * rng.standard_normal(len(rt))
        before = kept._pairs
        got = kept.candidates(rt, zt, h)
        reused += before is not None and kept._pairs is before
        fresh = ContactGeometry(base.disc, base.nodes, spec).candidates(rt, zt, h)
        assert got == fresh
        found += len(got) > 0
    assert 40 < reused < 79 and found >= 6
