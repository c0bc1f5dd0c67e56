"""Deflation: all the equilibria at given parameters from the undeformed shape alone,
against the equilibria of the branch traced from it."""
import json
import warnings

import numpy as np
import pytest

import casshell
from casshell.app.cli import main
from casshell.continuation.levels import LevelSystem

CASES = [("classical", 0.8, 5.0), ("classical", 0.9, 3.0),
         ("large-bending", 0.8, 5.0), ("large-bending", 0.9, 3.0)]


@pytest.mark.parametrize("model,w,k", CASES)
def test_deflation_finds_every_equilibrium_of_the_traced_branch(model, w, k):
    """On the same mesh (n = 100, one level): every equilibrium equilibria_at finds on
    the branch traced from k = 0 is found by deflation from the undeformed shape, with
    d and E equal to 1e-8 and the same stability, and nothing else is found."""
    found = casshell.equilibria("volvox", model, n=100, levels=1, params={"w": w, "k": k})
    br = casshell.trace("volvox", model, "k", 0.0, 12.0, n=100,
                        params={"w": w}, levels=1, contact=False,
                        progress=False)
    traced = sorted(casshell.equilibria_at(br, k), key=lambda e: e.d)
    assert len(traced) == 3 and len(found) == 3
    for f, e in zip(found, traced):
        assert abs(f.d_mesh - e.d_mesh) < 1e-8 and abs(f.energy_mesh - e.energy_mesh) < 1e-8
        assert f.n_negative == e.n_negative
    assert [f.n_negative for f in found] == [0, 1, 0]
    assert [f.lowest for f in found] == [e.lowest for e in traced]
    assert found.starts >= 1 and found.solves >= found.starts and found.iterations > 0


def test_deflation_extrapolates_like_the_traces():
    """With nested meshes (n = 200, 100) the found equilibria are extrapolated with error
    bars, equal to those of equilibria_at on the traced branch."""
    found = casshell.equilibria("volvox", "classical", n=200, levels=2, params={"w": 0.8, "k": 5.0})
    br = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=200, params={"w": 0.8}, levels=2,
                        contact=False, progress=False)
    traced = sorted(casshell.equilibria_at(br, 5.0), key=lambda e: e.d)
    assert found.levels == 2 and len(found) == len(traced) == 3
    for f, e in zip(found, traced):
        assert abs(f.d - e.d) < 1e-8 and abs(f.energy - e.energy) < 1e-8
        assert f.error.method == e.error.method and np.isclose(f.error.d, e.error.d, rtol=1e-6)


def test_equilibria_command_line_json(capsys):
    assert main(["equilibria", "volvox", "--model", "classical", "--set", "w=0.8",
                 "--set", "k=5", "--n", "100", "--levels", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    eqs = out["equilibria"]
    assert len(eqs) == 3 and [e["n_negative"] for e in eqs] == [0, 1, 0]
    for e in eqs:
        assert {"d", "energy", "error", "n_negative", "self_intersects", "stable"} <= set(e)
    assert out["starts"] >= 1 and out["solves"] >= 1


def test_equilibria_refuses_bad_input():
    with pytest.raises(casshell.InputError, match="levels"):
        casshell.equilibria("volvox", "classical", n=100, levels=4, params={"w": 0.8, "k": 5.0})
    with pytest.raises(casshell.InputError):
        casshell.equilibria("volvox", "classical", n=100, wdith=0.8)
    with pytest.raises(casshell.InputError, match="max_solves"):
        casshell.equilibria("volvox", "classical", n=100, max_solves=0)
    with pytest.raises(casshell.InputError, match="max_points"):
        casshell.energy_profile("volvox", "classical", n=100, max_points=0,
                                params={"w": 0.8, "k": 5.0})


def test_a_search_cut_short_says_so():
    """A budget of two deflated runs at the bistable point: the search stops with starts
    left, warns, and records it (unexplored > 0)."""
    with pytest.warns(casshell.CasshellWarning, match="not complete"):
        res = casshell.equilibria("volvox", "classical", n=100, levels=1, max_solves=2,
                                  params={"w": 0.8, "k": 5.0})
    assert res.unexplored > 0 and res.to_dict()["unexplored"] == res.unexplored
    assert res.options["max_solves"] == 2


@pytest.fixture(scope="module")
def s_curve_n100():
    return casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=100, params={"w": 0.8}, levels=1,
                          contact=False, progress=False)


def test_energy_profile_is_stationary_at_the_equilibria():
    """The family of stationary points of E at prescribed d, followed in the force
    conjugate to d, passes through all three equilibria (located where the force
    vanishes: equal to deflation's to 1e-8), and E along it obeys the envelope identity
    dE/dd = -force (integrated along the curve, to the trapezoidal rule's error)."""
    pr = casshell.energy_profile("volvox", "classical", n=100, params={"w": 0.8, "k": 5.0})
    found = pr.equilibria
    assert len(pr.stationary) == len(found) == 3
    for q, e in zip(pr.stationary, found):
        assert abs(q["d"] - e.d_mesh) < 1e-8 and abs(q["energy"] - e.energy_mesh) < 1e-10
    for c in pr.curves:
        f = 0.5 * (c["force"][1:] + c["force"][:-1])
        integral = np.concatenate([[0.0], np.cumsum(-f * np.diff(c["d"]))])
        variation = np.ptp(c["energy"])
        assert variation > 0.01
        assert np.max(np.abs(integral - (c["energy"] - c["energy"][0]))) < 1e-3 * variation


def test_barriers_equal_the_branch_energies_and_vanish_at_the_folds(s_curve_n100):
    """The barriers between the found equilibria are E(saddle) - E(minimum) of the
    branch's equilibria; along the branch they fall to zero at the folds."""
    br = s_curve_n100
    found = casshell.equilibria("volvox", "classical", n=100, levels=1, params={"w": 0.8, "k": 5.0})
    traced = sorted(casshell.equilibria_at(br, 5.0), key=lambda e: e.d)
    bars = {b["side"]: b["barrier"] for b in found.barriers()}
    assert set(bars) == {"below", "above"}
    assert abs(bars["below"] - (traced[1].energy_mesh - traced[0].energy_mesh)) < 1e-8
    assert abs(bars["above"] - (traced[1].energy_mesh - traced[2].energy_mesh)) < 1e-8
    lo, hi = sorted(f.value for f in br.folds)
    rows = casshell.barriers_along(br, [lo + 1e-4, 0.5 * (lo + hi), hi - 1e-4])
    assert rows[0]["above"] < 1e-5 and rows[2]["below"] < 1e-5  # the minimum meets the saddle
    assert rows[1]["below"] > 1e-3 and rows[1]["above"] > 1e-4
    assert all(r["below"] >= 0 and r["above"] >= 0 for r in rows)


def test_equilibria_command_line_draws_the_landscape(tmp_path, capsys):
    out = tmp_path / "landscape.png"
    assert main(["equilibria", "volvox", "--model", "classical", "--set", "w=0.8",
                 "--set", "k=5", "--n", "100", "--levels", "1", "--profile", str(out)]) == 0
    text = capsys.readouterr().out
    assert out.stat().st_size > 10000 and text.count("barrier from") == 2
    assert main(["equilibria", "volvox", "--set", "k=5", "--profile", str(tmp_path / "x.txt")]) == 2


def _coarse_levels_refusing(monkeypatch, refused):
    """Coarse levels that find no equilibrium at the values ``refused(value)`` (a
    coarse mesh that cannot follow the finest one there, as where it reaches the
    constriction limit first)."""
    at_value, at_coordinate = LevelSystem.at_value, LevelSystem.at_coordinate
    monkeypatch.setattr(LevelSystem, "at_value", lambda self, w0, mu: (
        None if refused(mu) else at_value(self, w0, mu)))
    monkeypatch.setattr(LevelSystem, "at_coordinate", lambda self, w0, mu0, name, c: (
        None if refused(mu0) else at_coordinate(self, w0, mu0, name, c)))


def test_a_branch_whose_coarse_levels_miss_a_tail_keeps_them(monkeypatch):
    """Large-bending w = 0.9 (n = 400) folds twice, the second time at k = 1.01.  Coarse
    levels that miss the points of its last piece beyond k = 7 (as a trace ending at
    the constriction limit, which the coarse meshes reach first) are kept for the
    rest: the tail has no error bars, the equilibria at k = 3 are extrapolated and
    equal deflation's (the same three meshes) to 1e-8.  (The trace to the limit
    itself, k = 8.5248, is no test case: there every mesh is on the rounding floor
    of its stationarity, 1e-7 to 5e-5, and which coarse solve is accepted is chance.)"""
    _coarse_levels_refusing(monkeypatch, lambda mu: mu > 7.0)
    br = casshell.trace("volvox", "large-bending", "k", 0.0, 8.0, n=400, params={"w": 0.9},
                        contact=False, progress=False)
    assert [lv.n for lv in br.levels] == [200, 100] and len(br.folds) == 2
    values = [p.value_mesh for p in br.points]
    tail = [i for i, v in enumerate(values) if v > 7.0]
    assert len(tail) >= 3 and tail == list(range(len(values) - len(tail), len(values)))
    assert all(br.points[i].error.method == "none" for i in tail)
    assert all(p.error.method == "romberg-3" for p in br.points[: tail[0]])
    assert all(len(lv.points) == tail[0] for lv in br.levels)
    traced = sorted(casshell.equilibria_at(br, 3.0), key=lambda e: e.d)
    found = casshell.equilibria("volvox", "large-bending", n=400, params={"w": 0.9, "k": 3.0})
    assert len(traced) == len(found) == 3
    for f, e in zip(found, traced):
        assert e.error.method == "romberg-3" and 0 < e.error.d < 1e-5
        assert abs(f.d - e.d) < 1e-8 and abs(f.energy - e.energy) < 1e-8


def test_a_branch_whose_coarse_levels_miss_a_point_before_its_last_fold_drops_them(
        monkeypatch):
    """The same branch (n = 200) with coarse levels that miss its points between k = 2
    and 3 (on each of its three pieces, the first one before both folds): the pieces
    between folds would differ between the meshes, so no coarse level is kept."""
    _coarse_levels_refusing(monkeypatch, lambda mu: 2.0 < mu < 3.0)
    br = casshell.trace("volvox", "large-bending", "k", 0.0, 8.0, n=200, params={"w": 0.9},
                        contact=False, progress=False)
    assert len(br.folds) == 2 and br.levels == []


def test_where_newton_from_the_undeformed_shape_fails_the_homotopy_starts_the_search():
    """Classical k = 12, w = 0.6: deflated Newton from the undeformed shape diverges; the
    search starts from the minimum solve() reaches (it returned nothing, silently)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", casshell.CasshellWarning)  # (past constriction; budget)
        eq = casshell.equilibria("volvox", "classical", n=200,
                                 params={"k": 12.0, "w": 0.6}, levels=1,
                                 max_solves=6)
        sol = casshell.solve("volvox", "classical", n=200,
                             params={"k": 12.0, "w": 0.6}, contact=False,
                             error_estimate=False)
    assert eq.equilibria, "nothing found"
    best = min(eq, key=lambda e: abs(e.d - sol.d_mesh))
    assert abs(best.d - sol.d_mesh) < 1e-8 and best.n_negative == 0


def test_equilibria_that_pass_through_themselves_are_flagged_with_a_warning():
    with pytest.warns(casshell.CasshellWarning, match="pass through the sheet itself"):
        eq = casshell.equilibria("volvox", "classical", n=200,
                                 params={"k": 5.0, "w": 0.8}, levels=1)
    assert any(e.interpenetrates or e.self_intersects for e in eq)
