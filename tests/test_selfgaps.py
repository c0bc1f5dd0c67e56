"""The compiled self-contact candidate search (casshell.discrete.selfgaps) against the
numpy path it replaces: the same candidates, sides included, on the shapes of a trace
with contact and on seeded random sheets folded onto themselves."""
import numpy as np
import pytest

import casshell
from casshell.discrete import contact as dc
from casshell.discrete.contact import ContactGeometry
from casshell.discrete.selfgaps import self_candidates


def _both(geom, rt, zt, h, previous, monkeypatch):
    """The candidates by the compiled routine and by the numpy path (fresh searches)."""
    geom._last_search = geom._pairs = None
    fast = geom.candidates(rt, zt, h, previous)
    with monkeypatch.context() as m:
        m.setattr(dc, "self_candidates", lambda *a: None)
        geom._last_search = geom._pairs = None
        plain = geom.candidates(rt, zt, h, previous)
    return fast, plain


pytestmark = pytest.mark.skipif(
    self_candidates(np.zeros((2, 2)), np.ones(2), np.arange(2.0), 0.25, 3,
                    *(np.zeros(0, int),) * 4) is None, reason="no C compiler")


def test_the_candidates_of_a_trace_s_shapes_are_the_numpy_path_s(monkeypatch):
    """Every shape of a Volvox trace with contact (w = 0.9, n = 100): the same gaps,
    with their previous sides (up to 14 of them on a shape)."""
    br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, params={"w": 0.9}, n=100,
                        levels=1, contact=True, progress=False, shapes=True)
    from casshell.continuation.system import ShellSystem

    sc, md = br.scene, br.model
    p0 = {**br.params, "k": 0.0}
    base = ShellSystem(sc, md, "k", sc.resolve(p0), br.n, casshell.TraceOptions().mesh)
    geom = ContactGeometry(base.disc, base.nodes, casshell.ContactSpec())
    most, previous = 0, []
    for pt, (x, _), info in zip(br.points, br.states, br.contact["states"]):
        rt, zt = geom.positions(x, info["zeta"])
        h = np.asarray(info["thickness"])
        fast, plain = _both(geom, rt, zt, h, previous, monkeypatch)
        assert [g.key() + (g.side,) for g in fast] == [g.key() + (g.side,) for g in plain]
        most = max(most, len(fast))
        previous = fast
    assert most >= 10


@pytest.mark.parametrize("seed", range(6))
def test_the_candidates_of_folded_random_sheets_are_the_numpy_path_s(seed, monkeypatch):
    """A sheet folded back onto itself at about its thickness (seeded jitter, random
    thickness), with random previous sides: the same gaps and sides."""
    rng = np.random.default_rng(seed)
    base = ShellLike(rng)
    fast, plain = _both(base.geom, base.rt, base.zt, base.h, base.previous, monkeypatch)
    assert [g.key() + (g.side,) for g in fast] == [g.key() + (g.side,) for g in plain]
    assert len(fast) >= 10


class ShellLike:
    """Positions of a U-shaped sheet (two layers 1.1 thicknesses apart between their
    centres, jittered), its thicknesses, the sphere's contact geometry on as many nodes,
    and previous self gaps with random sides."""

    def __init__(self, rng):
        from helpers import sphere_contact_system

        n = 120
        base, cs = sphere_contact_system([], n=n)
        self.geom = ContactGeometry(base.disc, base.nodes, casshell.ContactSpec())
        s = np.linspace(0.0, 1.0, n + 1)
        h = 0.05 * (1 + 0.2 * rng.random(n + 1))
        turn = 0.5
        theta = np.clip((s - turn + 0.05) / 0.1, 0, 1) * np.pi
        r0 = 0.3 + 0.55 * h.mean() * (1 - np.cos(theta))
        z = np.where(s < turn - 0.05, s, np.where(s > turn + 0.05, 2 * turn - s, turn - 0.05 + 0.05 * np.sin(theta)))
        self.rt = r0 + 1e-3 * rng.standard_normal(n + 1)
        self.zt = z + 1e-3 * rng.standard_normal(n + 1)
        self.h = h
        first = self.geom.candidates(self.rt, self.zt, h)
        self.previous = [dc.Gap("self", g.node, g.segment, float(rng.choice([-1.0, 1.0])))
                         for g in first if g.kind == "self"][::2]
