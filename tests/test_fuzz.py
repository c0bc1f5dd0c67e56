"""Reliability: an independent stationarity check and property-based fuzzing of solve().

* :mod:`casshell.verify.stationarity` re-implements the discrete energy and constraints
  of the box scheme in numpy; its gradient and Jacobian are checked here against
  central finite differences, its energy against casshell's, and its measure against
  converged and perturbed Volvox solutions (the threshold's measurements).
* The property (hypothesis): on random smooth scenes and random, also bad, inputs,
  ``casshell.solve`` either returns a converged solution that passes the independent
  check, or returns ``converged=False`` with a message, or raises a CasshellError
  (InputError for bad input) with a message; never another exception.  The generator
  and the classification are those of the fuzz campaign (tests/fuzzing.py, shared with
  ``benchmarks/fuzz_campaign.py``).
"""
from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import casshell
from casshell.problem.scenes import volvox
from casshell.verify import stationarity
from casshell.verify.stationarity import THRESHOLD, BoxProblem, projected_gradient
import fuzzing as fc
import fuzzing_env

VOLVOX_CASES = [("classical", -2.0, 0.2), ("large-bending", -2.0, 0.2),
                ("classical", -8.5, 0.5), ("large-bending", -8.5, 0.5)]


@pytest.fixture(scope="module")
def volvox_solutions():
    return {(m, kb, w): casshell.solve("volvox", m, params={"kb": kb, "w": w}, contact=False)
            for m, kb, w in VOLVOX_CASES}


# ------------------------------------------------------------------ the numpy problem
def _test_problems():
    """(scene, model, nodes, params) on which to check derivatives: Volvox and fuzz scenes
    with every kind of end (pole/pole, pole/free, free/pole, free/free)."""
    out = []
    for model in ("classical", "large-bending"):
        p = volvox.resolve(kb=-5, w=0.4)
        out.append((volvox, model, np.linspace(0, math.pi, 25), p))
    draw = fc.NumpyDraw(np.random.default_rng(7))
    for geom in fc.GEOMETRIES:
        sc = fc.template(geom, fc.LENGTHS[geom][0], 2, 1, False)
        for model in ("classical", "large-bending"):
            while True:
                case = fc.make_case(draw, bad_rate=0.0)
                case = _on_template(case, sc, model)
                if not fc.expected_input_errors(case):
                    break
            nodes = np.sort(np.concatenate([[0, sc.length],
                                            draw.rng.uniform(0, sc.length, 19)]))
            out.append((sc, model, nodes, {**sc.defaults(), **case.params}))
    return out


def _on_template(case, sc, model):
    """A valid parameter set of ``sc`` (structure 2 steps, 1 sine) from a random case."""
    p = {k: v for k, v in case.params.items() if k in sc.names}
    for name, default in sc.defaults().items():
        p.setdefault(name, default)
    p["t"] = min(p["t"], 0.2)
    for k in range(2):
        p[f"w{k}"] = max(p[f"w{k}"], 0.3)  # smooth on the coarse test mesh
    return fc.Case(sc, model, 24, p)


def _random_state(prob, rng):
    n = prob.n
    r = np.interp(prob.nodes, 0.5 * (prob.nodes[1:] + prob.nodes[:-1]), prob.r)
    x = np.concatenate([r * (1 + 0.05 * rng.standard_normal(n + 1)),
                        0.3 * rng.standard_normal(n + 1) + np.linspace(0, 1, n + 1),
                        1 + 0.05 * rng.standard_normal(n)])
    x[prob.fixed] = prob.fixed_values[prob.fixed]
    return x


@pytest.mark.parametrize("k", range(len(_test_problems())))
def test_gradient_and_jacobian_match_central_differences(k):
    sc, model, nodes, p = _test_problems()[k]
    prob = BoxProblem.from_scene(sc, model, nodes, p)
    rng = np.random.default_rng(k)
    x = _random_state(prob, rng)
    g = prob.gradient(x)
    A = prob.jacobian(x, dense=True)
    mag = np.zeros_like(g)
    for idx, val in prob.gradient_terms(x):
        np.add.at(mag, idx, np.abs(val))
    fd_g = np.zeros_like(g)
    fd_A = np.zeros_like(A)
    for j in range(x.size):
        d = 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += d
        xm[j] -= d
        fd_g[j] = (prob.energy(xp) - prob.energy(xm)) / (2 * d)
        fd_A[:, j] = (prob.constraints(xp) - prob.constraints(xm)) / (2 * d)
    scale = np.max(mag)
    np.testing.assert_allclose(fd_g, g, rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(fd_A, A, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("key", [VOLVOX_CASES[1], VOLVOX_CASES[3]])
def test_dense_and_sparse_multipliers_agree(volvox_solutions, key):
    sol = volvox_solutions[key]
    dense = projected_gradient(sol, method="dense")
    sparse = projected_gradient(sol)
    np.testing.assert_allclose(sparse["lam"], dense["lam"], rtol=1e-9,
                               atol=1e-12 * np.max(np.abs(dense["lam"])))
    assert sparse["relative"] < 10 * max(dense["relative"], 1e-14)


# ------------------------------------------------------------------ threshold, Volvox
@pytest.mark.parametrize("model, kb, w", VOLVOX_CASES)
def test_volvox_threshold_measurements(volvox_solutions, model, kb, w):
    """Converged Volvox solutions pass far below THRESHOLD (measured: relative 2.3e-13,
    1.1e-13, 6.7e-14, 1.4e-10 in the order of VOLVOX_CASES), and the numpy energy is
    casshell's to 1e-12 of the magnitudes summed (the large-bending energy at kb=-8.5
    is a cancellation, stretch 325 + couple -650 + bend 325 = 0.096, so rounding is
    relative to the parts, not to E)."""
    sol = volvox_solutions[(model, kb, w)]
    assert sol.converged
    chk = projected_gradient(sol)
    print(f"{model} kb={kb} w={w}: relative {chk['relative']:.2e} global "
          f"{chk['global_relative']:.2e} (casshell {sol.stationarity:.2e})")
    assert chk["relative"] < 1e-2 * THRESHOLD
    assert chk["global_relative"] <= chk["relative"]
    assert chk["constraint"] < 1e-10 and chk["boundary"] == 0.0
    scale = sum(abs(v) for v in sol.energy_split_mesh.values())
    assert abs(chk["energy"] - sol.energy_mesh) <= 1e-12 * scale
    assert stationarity.passes(chk)


@pytest.mark.parametrize("model, kb, w", VOLVOX_CASES)
@pytest.mark.parametrize("where", [1, 0.25, 0.5, 0.75, -2])
def test_perturbed_psit_fails(volvox_solutions, model, kb, w, where):
    """1e-4 added to one interior psit (next to a pole, or a quarter, half, three
    quarters along): the check fails by four orders or more (measured >= 1.3e-3)."""
    sol = volvox_solutions[(model, kb, w)]
    j = where if isinstance(where, int) else int(where * sol.n)
    psit = sol.psit.copy()
    psit[j] += 1e-4
    chk = projected_gradient(dataclasses.replace(sol, psit=psit))
    assert chk["relative"] > 1e3 * THRESHOLD
    assert not stationarity.passes(chk)


def test_one_global_scale_would_miss_a_perturbation_in_a_stiff_scene(volvox_solutions):
    """Why the measure is per unknown: in the stiff large-bending kb=-8.5 scene the
    largest term size is ~1e5 times that of the soft anterior, where a 1e-4 error in psit
    hides below THRESHOLD in the global measure."""
    sol = volvox_solutions[("large-bending", -8.5, 0.5)]
    psit = sol.psit.copy()
    psit[int(0.75 * sol.n)] += 1e-4
    chk = projected_gradient(dataclasses.replace(sol, psit=psit))
    assert chk["global_relative"] < THRESHOLD < 1e3 * THRESHOLD < chk["relative"]


@pytest.mark.slow  # n = 1600, twice
def test_near_constriction_solution_is_stationary_everywhere():
    """|eta| = 0.99996 (moduli ~ 4e7 times the classical ones), n = 1600: the answer is
    stationary to the rounding floor of the problem by the independent check (measured:
    relative 3e-5, floor 9e-4), and Newton and IPOPT agree on it."""
    sol = casshell.solve("volvox", "large-bending", n=1600,
                         params={"k": 8.533, "w": 0.5}, contact=False)
    assert sol.converged, sol.message  # the default solve must converge here
    chk = projected_gradient(sol)
    floor = stationarity.rounding_floor(sol)
    assert stationarity.passes(
        chk, threshold=max(THRESHOLD, 10 * floor)), (sol.stationarity, chk["relative"], floor)
    other = casshell.solve("volvox", "large-bending", n=1600,
                           params={"k": 8.533, "w": 0.5}, solver="ipopt", contact=False)
    assert other.converged, other.message  # measured: both converge (at the rounding floor)
    assert abs(sol.d_mesh - other.d_mesh) < 1e-8


def test_non_finite_solution_fails(volvox_solutions):
    sol = volvox_solutions[("classical", -2.0, 0.2)]
    rt = sol.rt.copy()
    rt[5] = np.nan
    chk = projected_gradient(dataclasses.replace(sol, rt=rt))
    assert chk["relative"] == math.inf and not stationarity.passes(chk)


def test_custom_scene_needs_the_scene_object(tmp_path):
    """A Solution keeps its Scene object, so the check needs no scene argument; a saved
    custom-scene solution holds only the scene's name and needs the object to load."""
    sc = fc.template("cap", 1.8, 0, 0, False)
    sol = casshell.solve(sc, "classical", n=64, params={"t": 0.1, "k0s_c": 2.0,
                                                        "k0phi_c": 2.0}, contact=False)
    assert sol.converged
    chk = projected_gradient(sol, sc)
    assert stationarity.passes(chk)
    assert projected_gradient(sol)["relative"] == chk["relative"]  # sol.scene is sc
    with pytest.raises(casshell.InputError, match="unknown scene"):
        projected_gradient(sol, sc.name)  # a name alone: not a built-in scene
    path = sol.save(tmp_path / "custom.json")
    with pytest.raises(casshell.InputError, match="custom scene"):
        casshell.Solution.load(path)
    back = casshell.Solution.load(path, scene=sc)
    assert stationarity.passes(projected_gradient(back))


# ------------------------------------------------------------------ property
class HypothesisDraw:
    """fuzz_campaign's draw interface on hypothesis data (shrinks towards good input)."""

    def __init__(self, data):
        self.data = data

    def uniform(self, lo, hi):
        return self.data.draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))

    def loguniform(self, lo, hi):
        u = self.data.draw(st.floats(math.log(lo), math.log(hi)))
        return min(max(math.exp(u), lo), hi)

    def integer(self, lo, hi):
        return self.data.draw(st.integers(lo, hi))

    def choice(self, seq):
        return self.data.draw(st.sampled_from(list(seq)))

    def chance(self, p):
        return self.data.draw(st.floats(0.0, 1.0)) > 1.0 - p


def known_bug(case) -> bool:
    """Bug 1 of the report: a scene whose t has no lower bound accepts t <= 0."""
    lenient = case.template_key and case.template_key[-1]
    t = case.params.get("t", 1.0)
    return bool(lenient) and isinstance(t, float) and math.isfinite(t) and t <= 0


def check_property(case):
    res = fc.run_case(case)
    cat = res["category"]
    event(cat)
    if cat != "converged_ok":
        event(f"{cat}: {fc._message_kind(res.get('message', ''))[:40]}")
    info = {k: res.get(k) for k in ("category", "message", "problem", "error_type",
                                    "check", "anomalies", "bad_input_accepted")}
    assert cat not in ("crash", "converged_but_failed_check"), (info, res.get("traceback"))
    assert not res["anomalies"], info
    if cat == "converged_ok":  # below THRESHOLD, or a stiff case at its rounding floor
        assert (res["check"]["relative"] <= THRESHOLD
                or res["check"]["relative"] <= 10 * res["check"]["rounding_floor"])
    return res


def _fuzz(data, n_range):
    case = fc.make_case(HypothesisDraw(data), n_range=n_range)
    if known_bug(case):  # test the same values on the strict variant of the template
        case = dataclasses.replace(case, scene=fc.template(*case.template_key[:-1], False))
        case.bad = fc.expected_input_errors(case)
    check_property(case)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_solve_outcomes_are_clean(data):
    _fuzz(data, (16, 800))


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_solve_outcomes_are_clean_many(data):
    _fuzz(data, (16, 800))


@pytest.mark.parametrize("t", [-0.1, 0.0])
def test_nonpositive_thickness_is_input_error_for_any_scene(t):
    sc = casshell.Scene(
        name="cap_unbounded_t", length=1.0, midline=lambda s: (ca.sin(s), -ca.cos(s), s),
        intrinsic=lambda s, p: (1 + 0 * s, 1 + 0 * s, 2 + 0 * s, 2 + 0 * s),
        params=(casshell.Param("t", 0.1, "thickness"),), ends=("pole", "free"))
    with pytest.raises(casshell.InputError):
        casshell.solve(sc, "classical", n=64, params={"t": t}, contact=False)


@pytest.mark.parametrize("ipopt", [{"nonsense": 1}, {"tol": "abc"}])
def test_bad_ipopt_option_is_input_error(ipopt):
    with pytest.raises(casshell.InputError):
        casshell.solve("sphere", "classical", n=32, ipopt=ipopt, contact=False)


def _bad_features_scene():
    return casshell.Scene(
        name="cap_bad_features", length=1.0, midline=lambda s: (ca.sin(s), -ca.cos(s), s),
        intrinsic=lambda s, p: (1 + 0 * s, 1 + 0 * s, 1 + 0 * s, 1 + 0 * s),
        params=(casshell.Param("t", 0.1, "thickness", lower=0),), ends=("pole", "free"),
        features=lambda p: [0.5])


@pytest.mark.parametrize("what", ["features", "params", "guess"])
def test_wrong_typed_arguments_are_input_errors(what):
    call = {"features": lambda: casshell.solve(_bad_features_scene(), "classical", n=32, contact=False),
            "params": lambda: casshell.solve("sphere", "classical", n=32, params=[1, 2], contact=False),
            "guess": lambda: casshell.solve("sphere", "classical", n=32, guess=3, contact=False)}[what]
    with pytest.raises(casshell.InputError):
        call()


def test_campaign_script_smoke(tmp_path):
    out = tmp_path / "fc.json"
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz_campaign.py"
    code = subprocess.run([sys.executable, str(script), "--cases", "4", "--seed", "3",
                           "--n-min", "40", "--n-max", "60", "--loader-cases", "30",
                           "--environment", "0", "--out", str(out)],
                          capture_output=True, text=True, timeout=600).returncode

    res = json.loads(out.read_text())
    assert sum(res["counts"].values()) == 4
    assert sum(res["loaders"]["counts"].values()) == 30 and "environment" not in res
    assert not any(res["loaders"]["anomalies"].values())
    assert code == (1 if res["counts"]["crash"] + res["counts"]["converged_but_failed_check"]
                    + sum(res["anomalies"].values()) else 0)


@pytest.mark.slow  # n = 1600
def test_rounding_floor_of_the_independent_check():
    """The change of the independent residual under a few-ulp perturbation: far below
    THRESHOLD at the default Volvox point, within two decades of it at |eta| = 0.999
    (moduli ~ 2.5e5 times the classical ones), where a converged solution sits within
    10 x that floor."""
    default = casshell.solve("volvox", "large-bending", n=400,
                             params={"kb": -8.5, "w": 0.5}, contact=False)
    assert stationarity.rounding_floor(default) < 1e-1 * THRESHOLD
    t = 0.15
    stiff = casshell.solve("volvox", "large-bending", n=1600, contact=False,
                           params={"t": t, "k": 0.999 * 2 * 0.64 / t, "delta": 0.02, "w": 0.5})
    assert stiff.converged
    floor = stationarity.rounding_floor(stiff)
    assert floor > 1e-2 * THRESHOLD
    assert projected_gradient(stiff)["relative"] <= 10 * floor


@pytest.mark.skipif(not casshell.jit.jit_available(), reason="no C compiler")
def test_campaign_environment_cases():
    """Two faults of the compiled-kernel cache in fresh processes (the campaign's first
    kinds: truncated and half-written libraries): the same numbers, one line at most, a
    healed cache."""
    res = fuzzing_env.environment_campaign(2, seed=5, progress=False)
    assert res["counts"]["ok"] == 2, res["failures"]
    assert set(res["by_fault"]) == set(fuzzing_env.ENV_FAULTS[:2])
