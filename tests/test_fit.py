"""Fitting the theories to measured midlines (casshell.fit): the curve and its feet, the
sensitivities, recovery of known parameters, the theory comparison, identifiability,
the branch a target lies on, and bad targets."""
import json
import math
import warnings

import numpy as np
import pytest

import casshell
from casshell.app.cli import main
from casshell.errors import InputError
from casshell.fitting.curve import Midline
from casshell.fitting.shape import ShapeModel
from casshell.problem.models import get_model
from casshell.problem.scenes import get_scene

SC = get_scene("volvox")


def _target(model, free, theta, n, m=80, noise=0.0, offset=0.25, seed=0, params=None,
            state=None):
    """Points of the Hermite midline of the equilibrium at theta on n intervals."""
    sm = ShapeModel.for_values(SC, get_model(model), free, params or {}, np.array(theta), n)
    fs = sm.solve(np.array(theta)) if state is None else sm.at_state(np.array(theta), *state)
    mid = sm.midline(fs)
    rng = np.random.default_rng(seed)
    P = mid.at(rng.integers(0, mid.segments, m), rng.random(m))
    P[:, 1] += offset
    return P + noise * rng.standard_normal(P.shape)


def test_feet_on_a_circle_measure_the_distance_to_o_h4():
    """A circle of radius 1 by 24 Hermite segments: points at radius 1 + delta are at
    signed distance -delta (outside: the normal is the tangent turned left, inwards
    for a counter-clockwise circle) to 1e-6."""
    s = np.linspace(0.0, np.pi, 25)
    mid = Midline(np.sin(s), -np.cos(s), s, np.full(24, np.pi / 24))
    rng = np.random.default_rng(0)
    a = rng.uniform(0.05, np.pi - 0.05, 200)
    delta = rng.uniform(-0.2, 0.2, 200)
    P = np.column_stack([(1 + delta) * np.sin(a), -(1 + delta) * np.cos(a)])
    feet = mid.feet(P)
    assert np.max(np.abs(feet.distance + delta)) < 1e-6
    assert np.max(np.abs(np.hypot(*feet.C.T) - 1)) < 1e-6


def test_sensitivities_are_the_derivatives_of_the_equilibrium():
    """d(rt, zt, psit, L)/d(k, w) from the factorised KKT matrix against central
    differences of solutions (n = 100)."""
    sm = ShapeModel.for_values(SC, get_model("classical"), ("k", "w"), {}, [5.0, 0.6], 100)
    a = sm.solve(np.array([5.0, 0.6]))
    S = sm.sensitivities(a)
    h = 1e-5
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        up = sm.midline_parts(sm.solve(np.array([5.0, 0.6]) + e, a))
        down = sm.midline_parts(sm.solve(np.array([5.0, 0.6]) - e, a))
        for q in range(3):
            fd = (up[q] - down[q]) / (2 * h)
            assert np.max(np.abs(fd - S[q][:, j])) < 1e-6 * (1 + np.max(np.abs(fd)))
        fd = np.diff(sm.nodes) * (up[3] - down[3]) / (2 * h)
        assert np.max(np.abs(fd - S[3][:, j])) < 1e-6 * (1 + np.max(np.abs(fd)))


def test_sensitivities_follow_derived_parameters():
    """s0 fitted with sf left to follow it (volvox's sf = s0), first and second of the
    free parameters: the sensitivities move sf too, as the solves do (against central
    differences, n = 100)."""
    for free, theta, j in ((("s0", "k"), [1.5, 4.0], 0), (("k", "s0"), [4.0, 1.5], 1)):
        sm = ShapeModel.for_values(SC, get_model("classical"), free, {"w": 0.5}, theta, 100)
        assert "sf" in sm.derived
        a = sm.solve(np.array(theta))
        S = sm.sensitivities(a)
        e = np.zeros(2)
        e[j] = 1e-5
        up = sm.midline_parts(sm.solve(np.array(theta) + e, a))
        down = sm.midline_parts(sm.solve(np.array(theta) - e, a))
        for q in range(3):
            fd = (up[q] - down[q]) / 2e-5
            assert np.max(np.abs(fd - S[q][:, j])) < 1e-5 * (1 + np.max(np.abs(fd)))


@pytest.mark.parametrize("model", ["classical", "large-bending"])
def test_a_noise_free_target_gives_its_parameters_back(model):
    """A target of the fit's own discretisation (n = 200), unevenly sampled and offset:
    the finest mesh's parameters and the offset to 1e-8 from a start 10 % off, the
    residual at rounding; the equilibrium stable and the lowest on its branch."""
    P = _target(model, ("k", "w"), (5.0, 0.6), 200, m=60, offset=0.3)
    r = casshell.fit("volvox", model, P, ("k", "w"), start={"k": 4.5, "w": 0.55}, n=200)
    b = r.best
    assert abs(b.values_mesh["k"] - 5.0) < 1e-8 and abs(b.values_mesh["w"] - 0.6) < 1e-8
    assert abs(b.nuisance["z0"]["value"] - 0.3) < 1e-8 and b.rms < 1e-9
    assert b.stable and b.lowest and not b.undetermined
    # the best estimates moved from the mesh values by the discretisation, within its bar
    assert all(abs(b.values[k] - b.values_mesh[k]) < 50 * b.error[k] + 1e-12 for k in b.values)


def test_noise_is_estimated_and_intervals_hold_the_truth():
    """Noise 1e-3 on 100 points: the estimated noise within 20 % of it, each interval
    holding the true value (seeded), correlations in [-1, 1]."""
    P = _target("classical", ("k", "w"), (5.0, 0.6), 200, m=100, noise=1e-3, seed=3)
    seen = []
    b = casshell.fit("volvox", "classical", P, ("k", "w"), start={"k": 4.5, "w": 0.55}, n=200,
                     branches="none", lowest=False, starts=[{"k": 5.5}],
                     progress=lambda value, note: seen.append((value, note))).best
    assert [v for v, _ in seen] == [1, 2] and "start 2 of 2" in seen[-1][1]
    assert 0.8e-3 < b.noise < 1.2e-3
    for k, v in (("k", 5.0), ("w", 0.6)):
        lo, hi = b.intervals[k]
        assert lo < v < hi and hi - lo < 0.5
    C = np.array(b.correlation)
    assert np.all(np.abs(C) <= 1 + 1e-12) and np.allclose(np.diag(C), 1)


@pytest.mark.parametrize("truth, other", [("large-bending", "classical"),
                                          ("classical", "large-bending")])
def test_the_other_theory_fits_worse_and_the_better_is_named(truth, other):
    """A target of one theory (noise 1e-3) fitted by both: its own theory's residual at
    the noise and the lower AIC; the other's residual several times the noise."""
    P = _target(truth, ("k", "w"), (5.0, 0.6), 400, m=100, noise=1e-3, seed=4)
    cmp = casshell.fit_theories("volvox", target=P, free=("k", "w"), n=200,
                                start={"k": 4.5, "w": 0.55}, branches="none", lowest=False)
    rows = {r["model"]: r for r in cmp.table}
    assert cmp.better == truth
    assert rows[truth]["rms"] < 1.3e-3 < 3e-3 < rows[other]["rms"]
    assert rows[other]["rms_over_noise"] > 3 and abs(rows[truth]["rms_over_noise"] - 1) < 0.05
    # with the noise given, the chi^2 test refuses the other theory and not its own
    own = casshell.fit("volvox", truth, P, ("k", "w"), n=200, sigma=1e-3,
                       start={"k": 4.5, "w": 0.55}, branches="none", lowest=False).best
    wrong = casshell.fit("volvox", other, P, ("k", "w"), n=200, sigma=1e-3,
                         start={"k": 4.5, "w": 0.55}, branches="none", lowest=False).best
    assert own.p_value > 1e-3 > 1e-10 > wrong.p_value and "beyond the given noise" in wrong.line()


def test_a_parameter_the_shape_does_not_depend_on_is_diagnosed():
    """At k = -1 the bend region's intrinsic curvature equals the posterior's: w moves
    nothing; its interval is not given and the combination is named."""
    P = _target("classical", ("w",), (0.5,), 200, noise=1e-3, params={"k": -1.0}, seed=6)
    b = casshell.fit("volvox", "classical", P, ("w",), params={"k": -1.0}, n=200,
                     branches="none", lowest=False).best
    assert b.intervals["w"] is None and any("w" in u["unknowns"] for u in b.undetermined)


def test_a_stretch_trading_off_with_the_scale_is_diagnosed():
    """At k = -1 with fa = fp the shell is a sphere: a uniform stretch and the scale of
    the target trade off; the combination is named and no interval given for them."""
    P = _target("classical", ("fa", "fp"), (1.0, 1.0), 200, noise=1e-3, params={"k": -1.0},
                seed=5)
    b = casshell.fit("volvox", "classical", P, ("fa", "fp"), params={"k": -1.0}, n=200,
                     scale=True, branches="none", lowest=False).best
    names = {n for u in b.undetermined for n in u["unknowns"]}
    assert {"scale"} <= names and (names & {"fa", "fp"})
    assert b.nuisance["scale"]["interval"] is None


def test_a_target_on_the_upper_branch_is_fitted_there_and_not_called_lowest():
    """Classical w = 0.7, k = 5.9 (bistable): the stable invaginated state as target;
    the fit starts on every piece of the traced branch, and its best optimum is the
    upper one (d > 1.2) at the noise, stable, not the lowest in energy."""
    with warnings.catch_warnings():  # (deflation is contact-free: the upper states pass
        warnings.simplefilter("ignore", casshell.CasshellWarning)  # through the sheet)
        eq = casshell.equilibria("volvox", "classical", n=200, params={"k": 5.9, "w": 0.7},
                                 levels=1, max_solves=40)
    i = max((j for j, e in enumerate(eq.equilibria) if e.stable),
            key=lambda j: eq.equilibria[j].d)
    P = _target("classical", ("k",), (5.9,), 200, m=60, noise=1e-3, seed=7,
                params={"w": 0.7}, state=eq.states[i])
    r = casshell.fit("volvox", "classical", P, ("k",), params={"w": 0.7}, start={"k": 6.1},
                     n=200)
    b = r.best
    assert b.d > 1.2 and abs(b.values["k"] - 5.9) < 0.02 and b.rms < 1.3e-3
    assert b.stable and b.lowest is False and b.lower and b.lower[0]["d"] < 1.0
    assert len(r.optima) >= 2  # the other pieces' optima are reported too, worse


@pytest.mark.parametrize("bad, message", [
    (np.zeros((2, 2)), "fewer than 3 distinct"),
    (np.array([[0.1, 0.2], [0.3, np.nan], [0.5, 0.1], [0.2, 0.2]]), "not finite"),
    (np.array([[0.1, 0.2], [30.0, 0.0], [0.5, 0.1], [0.2, 0.3]]), "undeformed radius"),
    (np.ones((5, 4)), "m x 2"),
    (np.array([[0.1, 0.2], [0.3, 0.1], [0.5, 0.1]]), "needs more points than unknowns"),
])
def test_bad_targets_get_one_clear_error(bad, message):
    with pytest.raises(InputError, match=message):
        casshell.fit("volvox", "classical", bad, ("k", "w"), n=100)


def test_a_target_no_shape_of_the_model_fits_is_refused():
    """Points on a square of side 1.6: the best fit leaves them 0.1 radii away or more,
    which no measurement error explains: an InputError that says so."""
    t = np.linspace(0.0, 1.0, 40)
    P = np.concatenate([np.column_stack([0.8 * t, np.full(40, -0.8)]),
                        np.column_stack([np.full(40, 0.8), -0.8 + 1.6 * t]),
                        np.column_stack([0.8 * (1 - t), np.full(40, 0.8)])])
    with pytest.raises(InputError, match="off every classical shape"):
        casshell.fit("volvox", "classical", P, ("k", "w"), n=100, branches="none",
                     lowest=False)


def test_targets_read_from_csv_and_json_files(tmp_path):
    """The same points from a CSV with a header, a CSV without, a JSON object and a list;
    points with r < 0 mirrored; a CSV without numbers refused."""
    P = np.array([[0.5, -0.8], [-0.9, -0.1], [0.7, 0.6], [0.2, 0.95]])
    (tmp_path / "h.csv").write_text("r,z\n" + "\n".join(f"{r},{z}" for r, z in P))
    (tmp_path / "n.csv").write_text("\n".join(f"{r}, {z}" for r, z in P))
    (tmp_path / "o.json").write_text(json.dumps({"r": P[:, 0].tolist(), "z": P[:, 1].tolist()}))
    (tmp_path / "l.json").write_text(json.dumps(P.tolist()))
    for name in ("h.csv", "n.csv", "o.json", "l.json"):
        t = casshell.read_target(tmp_path / name)
        assert np.allclose(t.points, np.abs(P) * [1, 0] + P * [0, 1])
    sol = casshell.solve("volvox", "classical", n=128, params={"k": 2.0}, contact=False)
    t = casshell.read_target(sol.save(tmp_path / "sol.json"))
    assert np.allclose(t.points, np.column_stack([sol.rt, sol.zt]))
    (tmp_path / "bad.csv").write_text("r,z\nfoo,bar\n")
    with pytest.raises(InputError, match="not numbers"):
        casshell.read_target(tmp_path / "bad.csv")
    with pytest.raises(InputError, match="half='right'"):
        casshell.read_target(tmp_path / "h.csv", half="right")


def test_cli_fit_reports_and_saves_and_refuses_bad_input(tmp_path, capsys):
    P = _target("classical", ("k", "w"), (5.0, 0.6), 100, m=50, noise=1e-3, seed=8)
    path = tmp_path / "t.csv"
    np.savetxt(path, P, delimiter=",", header="r,z", comments="")
    out = tmp_path / "fit.json"
    assert main(["fit", "volvox", "--model", "classical", "--target", str(path), "--free", "k,w",
                 "--start", "k=4.5,w=0.55", "--n", "100", "--branches", "none",
                 "--out", str(out), "--plot", str(tmp_path / "fit.png"), "--json"]) == 0
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    data = json.loads(capsys.readouterr().out)
    k = data["optima"][0]["values"]["k"]
    assert math.isfinite(k) and casshell.load(out).best.values["k"] == k
    (tmp_path / "empty.csv").write_text("r,z\n")
    assert main(["fit", "volvox", "--target", str(tmp_path / "empty.csv"), "--free", "k"]) == 2
    err = capsys.readouterr().err
    assert "no numbers" in err and "Traceback" not in err
