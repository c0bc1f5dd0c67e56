"""The corrector and the step of traces with contact (casshell.continuation.contactstep):
the safeguard of the forces against the smoothed condition computed on its own, the
step after a change of candidates against the continuer's rule, and a trace with the
safeguard against the same trace without it."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

import casshell
from casshell.continuation import contactstep
from casshell.continuation.contactstep import next_step, safeguard
from casshell.discrete.contact import Gap

from helpers import random_contact_state, sphere_contact_system

S = 0.01  # a smoothing whose forces s^2 h / gap are far above rounding


def _gaps_at(cs, w):
    """The gaps of cs at the coordinates P of w, by the geometry's own gap measure on
    positions (not the system's evaluation of P), and the nodes' thicknesses."""
    rt, zt = cs.positions(w)
    rt, zt = rt.copy(), zt.copy()
    P = w[cs.sP]
    rt[cs.pnodes], zt[cs.pnodes] = P[0::2], P[1::2]
    h, _ = cs.geometry.thickness(cs.base.pvec(float(w[-1])))
    return cs.geometry.line_gaps(cs.gaps, rt, zt, h), h[[g.node for g in cs.gaps]]


@pytest.mark.parametrize("gaps", [
    [Gap("wall", i) for i in range(1, 16)],
    [Gap("self", 2, 12, 1.0), Gap("self", 3, 11, -1.0), Gap("node", 4, 13), Gap("axis", 5)]])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_safeguard_gives_negative_and_corner_forces_the_smoothed_condition_s(gaps, seed):
    """An update that would make forces negative, or leave them below CORNER times the
    smoothing: those forces become s^2 h / gap of their gap at the updated coordinates
    where it is open (the smoothed condition holds there to rounding); a negative one
    at a closed gap stays as it was, a small positive one there keeps its update; every
    other unknown and force keeps its update; an update without such forces is returned
    as it is."""
    base, cs = sphere_contact_system(gaps, S)
    rng = np.random.default_rng(seed)
    w = random_contact_state(base, cs, rng)
    dw = 1e-3 * rng.standard_normal(len(w))
    nu = w[cs.sNu]
    corner = contactstep.CORNER * S
    kind = rng.integers(0, 3, cs.mc)  # 0: overshoots below zero, 1: to a corner force
    dw[cs.sNu] = np.where(kind == 0, -nu * rng.uniform(1.0, 3.0, cs.mc),
                          corner * np.where(kind == 1, rng.uniform(0.1, 0.9, cs.mc),
                                            rng.uniform(1.5, 3.0, cs.mc)) - nu)
    kept = kind == 2
    dw[cs.sP] *= 10  # (moves some gaps through zero)
    out = safeguard(cs, w, dw)
    rest = np.ones(len(w), bool)
    rest[cs.sNu] = False
    assert np.array_equal(out[rest], dw[rest])
    gap, h = _gaps_at(cs, w + out)
    gh = gap / h
    new = (w + out)[cs.sNu]
    opened = ~kept & (gh > 0)
    assert np.array_equal(out[cs.sNu][kept], dw[cs.sNu][kept])
    assert opened.any()
    assert np.allclose(new[opened], S**2 / gh[opened], rtol=1e-10, atol=0)
    fb = gh + new - np.sqrt(gh**2 + new**2 + 2 * S**2)
    assert np.max(np.abs(fb[opened])) < 1e-12
    closed = gh <= 0
    assert np.array_equal(new[closed & (kind == 0)], nu[closed & (kind == 0)])
    assert np.array_equal(out[cs.sNu][closed & (kind == 1)], dw[cs.sNu][closed & (kind == 1)])
    assert np.all(new > 0)
    calm = dw.copy()
    calm[cs.sNu] = 2 * corner - nu
    assert safeguard(cs, w, calm) is calm


class _Stub(SimpleNamespace):
    pass


def test_next_step_is_the_continuer_s_next_step():
    """The first step after a change of candidates: the W-chord of the step that reached
    the state, times 1.5 after at most 3 iterations and 0.7 after 6 or more (the rule
    of Continuer.follow), within [min_step, max_step]; the default from the curve's
    first state."""
    W = np.array([1.0, 4.0, 0.25])
    a, b = np.array([0.0, 0.0, 0.0]), np.array([0.003, 0.001, 0.004])
    chord = math.sqrt(0.003**2 + 4 * 0.001**2 + 0.25 * 0.004**2)
    for its, factor in [(1, 1.5), (3, 1.5), (4, 1.0), (5, 1.0), (6, 0.7), (10, 0.7)]:
        s0, s1 = _Stub(w=a, iterations=2), _Stub(w=b, iterations=its)
        fol = _Stub(states=[s0, s1])
        assert next_step(fol, W, s1, 1e-7, 1.0, 0.5) == pytest.approx(factor * chord, rel=1e-14)
        assert next_step(fol, W, s1, 1e-7, 1e-3, 0.5) == 1e-3
        assert next_step(fol, W, s1, 0.1, 1.0, 0.5) == 0.1
        assert next_step(fol, W, s0, 1e-7, 1.0, 0.5) == 0.5


def test_trace_with_the_safeguard_finds_the_branch_without_it(monkeypatch):
    """A trace with contact (Volvox, n = 100) with the safeguard and without it: it
    engages, and both find the same folds (to their
    location's tolerance) and the same events in the same order, each event within the
    spacing of the points that bracket it in the two traces."""
    changed = []
    real = contactstep.safeguard

    def counted(system, w, dw):
        out = real(system, w, dw)
        changed.append(out is not dw)
        return out

    runs = {}
    for name, guard in (("with", counted), ("without", lambda system, w, dw: dw)):
        monkeypatch.setattr(contactstep, "safeguard", guard)
        runs[name] = casshell.trace("volvox", "classical", "k", 0.0, 8.0, params={"w": 0.9},
                                    n=100, levels=1, contact=True, progress=False)
    a, b = runs["with"], runs["without"]
    assert any(changed)
    assert a.complete and b.complete and len(a.folds) == len(b.folds) == 2
    for f, g in zip(a.folds, b.folds):
        assert abs(f.value - g.value) < 1e-8 and abs(f.d - g.d) < 1e-7
    ea, eb = a.contact["events"], b.contact["events"]
    assert [e["kind"] for e in ea] == [e["kind"] for e in eb]

    def spacing(br, e):
        i = e["after"]
        return abs(br.points[i].value - br.points[i - 1].value)

    for e, g in zip(ea, eb):
        assert abs(e["value"] - g["value"]) <= spacing(a, e) + spacing(b, g)
    assert all(p.min_gap > -1e-6 and not p.self_intersects for p in a.points)


def _cubic(count):
    """Newton's linearisation of x^3 - 2 x + 2 (from 0 it cycles 0, 1, 0, ...),
    counting its calls."""
    def linearise(x):
        count.append(1)
        f, df = x**3 - 2 * x + 2, 3 * x**2 - 2
        return f, lambda rhs: rhs / df
    return linearise


def test_newton_gives_up_on_a_cycle_and_only_there():
    """newton(cycling=...) ends the 2-cycle of Newton's method on x^3 - 2x + 2 from 0 at
    its fourth linearisation (the residuals of the first two again) instead of the
    iteration limit, and leaves a converging iteration (from -2, to the real root) as it
    is."""
    from casshell.solvers.newton import newton

    for cycling, calls in ((None, 10), (0.01, 4)):
        count = []
        assert newton(np.array([0.0]), _cubic(count), 10, cycling=cycling) is None
        assert len(count) == calls
    out = [newton(np.array([-2.0]), _cubic([]), 10, cycling=c) for c in (None, 0.01)]
    assert out[0] is not None and out[1] is not None
    assert np.array_equal(out[0][0], out[1][0]) and out[0][1] == out[1][1]
    assert abs(out[0][0][0] ** 3 - 2 * out[0][0][0] + 2) < 1e-12


def _sequence(residuals, count):
    """A linearisation whose residuals are ``residuals`` in turn (updates 1e-3 of it)."""
    def linearise(x):
        count.append(1)
        r = residuals[min(len(count), len(residuals)) - 1]
        return np.array([r]), lambda rhs: 1e-3 * rhs
    return linearise


def test_newton_gives_up_where_four_updates_gain_nothing():
    """With ``cycling``, newton stops at the fifth linearisation where the residual has
    not fallen below STALL times the first since (a wandering that repeats no residual
    exactly), and goes on where it has, by a hair, and without ``cycling``."""
    from casshell.solvers.newton import STALL, newton

    first = 1e-3
    wander = [first, 0.8 * first, 2 * first, 0.6 * first, 1.1 * STALL * first, 1e-12]
    count = []
    assert newton(np.array([1.0]), _sequence(wander, count), 10, cycling=0.01) is None
    assert len(count) == 5
    for cycling, seq in ((None, wander), (0.01, wander[:4] + [0.9 * STALL * first, 1e-12])):
        count = []
        newton(np.array([1.0]), _sequence(seq, count), 6, cycling=cycling)
        assert len(count) == 6


def test_trace_is_the_same_with_the_cycle_test(monkeypatch):
    """The corrector's cycle test ends only runs that fail anyway: a trace with contact
    (Volvox, n = 100) has the same points, folds and events to the last bit with it and
    without it, in fewer linearisations with it (it ended a cycle)."""
    from casshell.continuation import core

    out, count = [], []
    real = core.newton

    def newton(w0, linearise, *a, **k):
        def counted(w):
            count[-1] += 1
            return linearise(w)
        return real(w0, counted, *a, **k)

    # (a process's first trace evaluates its first points' energies through interpreted
    # kernels, which round differently in the last bit from the compiled ones after)
    casshell.trace("volvox", "classical", "k", 0.0, 1.0, params={"w": 0.9}, n=100,
                   levels=1, contact=True, progress=False)
    monkeypatch.setattr(core, "newton", newton)  # (the corrector's: the core's Newton)
    for cycling in (contactstep.CYCLING, None):
        monkeypatch.setattr(contactstep.ContactContinuer, "cycling", cycling)
        count.append(0)
        br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, params={"w": 0.9}, n=100,
                            levels=1, contact=True, progress=False)
        out.append((np.array([[p.value, p.d, p.energy, p.n_negative] for p in br.points]),
                    [(f.value, f.d) for f in br.folds],
                    [(e["kind"], e["value"], e["d"]) for e in br.contact["events"]]))
    (pa, fa, ea), (pb, fb, eb) = out
    assert br.complete and pa.shape == pb.shape and np.array_equal(pa, pb)
    assert fa == fb and ea == eb
    assert count[0] < count[1]
