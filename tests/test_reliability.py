"""Reliability, round two (issue 11): each numbered item of the issue has its tests here.

Bad or extreme inputs are refused with a clear InputError (exit 2 on the command line)
before anything is computed or allocated; results that are not what they claim are not
reported as converged; outputs are checked before computing and written atomically;
loaders refuse damaged files with an error naming the file.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import casshell
from casshell.app.cli import main

REPO = Path(__file__).resolve().parents[1]


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    env.update(extra)
    return env


def _cli(*args, timeout=300, **env):
    """``python -m casshell ARGS`` in a fresh process (this checkout's casshell)."""
    return subprocess.run([sys.executable, "-m", "casshell", *args], capture_output=True,
                          text=True, env=_env(**env), timeout=timeout)


# ------------------------------------------------------------------ 3. derived parameters
UNIFORM = casshell.MeshSpec(kind="uniform")  # the same nodes for every parameter value


@pytest.mark.parametrize("method", ["arclength", "natural"])
def test_trace_in_s0_moves_sf_with_it(method):
    """sf defaults to s0: a trace in s0 must re-derive sf at every value, so its end is
    ``solve --set s0=1.7`` (not ``--set s0=1.7 --set sf=1.5``) on the same mesh."""
    br = casshell.trace("volvox", "classical", "s0", 1.5, 1.7, n=400, mesh=UNIFORM,
                        method=method, progress=False, contact=False)
    end = br.points[-1]
    assert end.value == 1.7 and br.derived == ("sf",)
    sol = casshell.solve("volvox", "classical", n=400, params={"s0": 1.7}, mesh=UNIFORM,
                         error_estimate=False, contact=False)
    assert end.energy == pytest.approx(sol.energy, rel=1e-9)
    assert end.d == pytest.approx(sol.d, rel=1e-9)
    frozen = casshell.solve("volvox", "classical", n=400,
                            params={"s0": 1.7, "sf": 1.5}, mesh=UNIFORM,
                            error_estimate=False, contact=False)
    assert abs(end.energy - frozen.energy) > 1e-3  # the old, frozen-sf answer


def test_given_sf_stays_fixed_along_an_s0_trace():
    br = casshell.trace("volvox", "classical", "s0", 1.5, 1.7, n=400,
                        params={"sf": 1.5}, mesh=UNIFORM,
                        progress=False, contact=False)
    sol = casshell.solve("volvox", "classical", n=400, params={"s0": 1.7, "sf": 1.5}, mesh=UNIFORM,
                         error_estimate=False, contact=False)
    assert br.derived == () and br.points[-1].energy == pytest.approx(sol.energy, rel=1e-9)


def test_derivative_along_s0_includes_sf():
    """dF/dmu of the continuation system is the derivative along the path (s0 and the sf
    that follows it): central differences of F agree."""
    from casshell.continuation.system import ShellSystem

    sc = casshell.get_scene("volvox")
    p = sc.resolve(s0=1.6)
    sy = ShellSystem(sc, casshell.get_model("classical"), "s0", p, 200,
                     derived=sc.derived(["s0"]))
    x = sy.disc.initial_guess(sy.nodes)
    z = sy.kkt.z_from(x, np.full(sy.m, 0.1))
    h = 1e-6
    F = [sy.evaluate(np.append(z, 1.6 + e), derivative=False).F for e in (h, -h)]
    fd = (F[0] - F[1]) / (2 * h)
    Fmu = sy.evaluate(np.append(z, 1.6)).Fmu
    assert np.max(np.abs(Fmu - fd)) <= 1e-6 * np.max(np.abs(fd))
    assert np.max(np.abs(fd)) > 0


def test_derived_parameters_follow_in_analysis_and_saved_branches(tmp_path):
    br = casshell.trace("volvox", "classical", "s0", 1.5, 1.7, n=400, mesh=UNIFORM,
                        progress=False, contact=False)
    back = casshell.Branch.load(br.save(tmp_path / "b.json", states=True))
    assert back.derived == ("sf",)
    eq = casshell.equilibria_at(back, 1.6)
    sol = casshell.solve("volvox", "classical", n=400, params={"s0": 1.6}, mesh=UNIFORM,
                         error_estimate=False, contact=False)
    assert len(eq) == 1 and eq[0].energy == pytest.approx(sol.energy, rel=1e-9)


def test_the_traced_parameter_is_not_also_in_params():
    with pytest.raises(casshell.InputError, match="continued parameter"):
        casshell.trace("volvox", "classical", "k", 0, 1, n=100, params={"k": 3}, contact=False)
    with pytest.raises(casshell.InputError, match="continued parameter"):
        casshell.trace("volvox", "classical", "k", 0, 1, n=100, params={"kb": -3}, contact=False)


# ------------------------------------------------------------------ 11. conflicting values
def test_a_value_given_twice_must_agree():
    with pytest.raises(casshell.InputError, match="given twice"):
        with pytest.warns(DeprecationWarning, match="params="):
            casshell.solve("volvox", "classical", n=100, params={"k": 3}, k=4, contact=False)
    with pytest.raises(casshell.InputError, match="given twice"):
        casshell.get_scene("volvox").resolve({"w": 0.3}, w=0.4)
    assert casshell.get_scene("volvox").resolve({"k": 3}, k=3.0)["k"] == 3.0  # the same value
    with pytest.raises(casshell.InputError, match="disagree"):
        casshell.get_scene("volvox").resolve(k=3, kb=-4)  # an alias and its target


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_booleans_are_not_numbers(value):
    with pytest.raises(casshell.InputError, match="not a number"):
        casshell.solve("volvox", "classical", n=100, params={"k": value}, contact=False)


def test_cli_repeated_set_is_refused(capsys):
    assert main(["solve", "volvox", "--set", "k=3", "--set", "k=5", "--n", "100"]) == 2
    assert "given twice" in capsys.readouterr().err


# ------------------------------------------------------------------ 4. the thinnest shell
@pytest.mark.parametrize("t", [1e-300, 1e-7, 5e-324])
def test_too_thin_shells_are_refused(t):
    with pytest.raises(casshell.InputError, match="thinnest shell"):
        casshell.solve("volvox", n=100, params={"t": t}, contact=False)


def test_cli_too_thin_shell_exits_2():
    out = _cli("solve", "volvox", "--set", "t=1e-300")
    assert out.returncode == 2 and "thinnest shell" in out.stderr
    assert "Traceback" not in out.stderr and out.stderr.count("\n") == 1


# ------------------------------------------------------------------ 2. the largest mesh
@pytest.mark.parametrize("n", [51202, 10**7, 10**12, 10**30, 10**400])
def test_meshes_beyond_the_limit_are_refused_before_anything_is_allocated(n):
    from casshell.discrete.mesh import MAX_N

    with pytest.raises(casshell.InputError, match=f"n <= {MAX_N}"):
        casshell.solve("volvox", n=n, contact=False)
    with pytest.raises(casshell.InputError, match="largest"):
        casshell.trace("volvox", "classical", n=n, contact=False)
    with pytest.raises(casshell.InputError, match="largest"):
        casshell.critical_width("volvox", n=n)


@pytest.mark.parametrize("n", ["10000000", "1000000000000"])
def test_cli_huge_mesh_exits_2_at_once(n):
    out = _cli("solve", "volvox", "--n", n, timeout=60)
    assert out.returncode == 2 and "largest" in out.stderr and "Traceback" not in out.stderr


def test_the_limit_is_stated_in_the_docs():
    from casshell.discrete.mesh import MAX_N

    text = (REPO / "docs" / "model.md").read_text()
    assert "Limits" in text and f"{MAX_N}" in text and "GiB" in text


# ------------------------------------------------------------------ 10. the advice on n
def test_advice_names_the_n_to_ask_for(capsys):
    """The resolution is checked on the n/2 mesh of the error estimate: the advice is
    the n to ask for (n = 84 needs 112, not the 56 intervals of its n/2 mesh)."""
    assert main(["solve", "volvox", "--n", "84"]) == 2
    assert "use n >= 112" in capsys.readouterr().err
    assert casshell.solve("volvox", n=112, contact=False).converged


@pytest.mark.parametrize("kw", [dict(n=84), dict(n=40, error_estimate=False),
                                dict(n=100, w=0.5, delta=0.01),
                                dict(n=40, params={"delta": 0.01, "w": 0.5}, error_estimate=False),
                                dict(n=200, mesh=UNIFORM),
                                dict(n=100, mesh=UNIFORM, error_estimate=False)])
def test_the_advised_n_is_enough(kw):
    import re

    with pytest.raises(casshell.InputError) as exc:
        casshell.solve("volvox", "classical", **kw)
    need = int(re.search(r"use n >= (\d+)", str(exc.value)).group(1))
    sol = casshell.solve("volvox", "classical", **{**kw, "n": need})
    assert sol.converged


# ------------------------------------------------------------------ 13. small ones
@pytest.mark.parametrize("delta", [1e-300, 5e-324, 1e-100])
def test_tiny_smoothing_width_one_short_line_no_numpy_warning(delta):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(casshell.InputError, match="no mesh up to the largest") as exc:
            casshell.solve("volvox", params={"delta": delta}, contact=False)
    assert len(str(exc.value)) < 300


# ------------------------------------------------------------------ 4. acceptance
def test_acceptance_refuses_a_floor_without_digits_and_unresolved_turning():
    from casshell.solvers.newton import MAX_FLOOR, accept

    # the numbers of t = 1e-300: KKT residual 4.1e-3 "within 10 x" a floor of 8.3e-2
    assert not accept(4.1e-3, 1e-12, floor=lambda: 8.3e-2).ok
    assert accept(1.4e-5, 1e-12, floor=lambda: 2.2e-4).ok  # the stiffest real cases
    assert not accept(5e-3, 1e-12, floor=lambda: 2 * MAX_FLOOR).ok
    assert not accept(1e-9, 1e-12, turn=1.8e9).ok  # tangent angles of 1e9 rad
    assert not accept(1e-9, 1e-12, turn=math.inf).ok
    assert accept(1e-9, 1e-12, turn=0.3).ok and accept(1e-9, 1e-12).ok


def test_ipopt_garbage_at_a_vanishing_thickness_is_not_converged():
    """What IPOPT returns at t = 1e-300 (bypassing the input check): "acceptable level",
    angles of 1e9 rad, a residual "within" a rounding floor measured on nonsense."""
    from casshell.discrete.boxscheme import get_discretisation
    from casshell.discrete.mesh import make_mesh
    from casshell.solvers.cascade import run_level

    sc, md = casshell.get_scene("volvox"), casshell.get_model("large-bending")
    p = {**sc.resolve(), "t": 1e-300}
    nodes = make_mesh(sc, p, 200)
    x0 = get_discretisation(sc, md, 200).initial_guess(nodes)
    run = run_level(sc, md, p, nodes, x0, solver="ipopt", quantities=False)
    assert not run.ok and not run.status.converged


def test_a_kinked_equilibrium_is_not_accepted():
    """Classical, k = 12, w = 0.6: on n = 400 IPOPT found a state turning by 1.3 rad in the
    last interval at the anterior pole (d = 0.883), a kink that is not on the traced branch
    (d = 1.4695, single-valued at k = 12); now every mesh gives the same equilibrium."""
    ds = []
    for n in (400, 800):
        sol = casshell.solve("volvox", "classical", n=n, params={"k": 12, "w": 0.6}, contact=False)
        assert sol.converged and np.max(np.abs(np.diff(sol.psit))) < 1.0
        ds.append(sol.d)
    assert ds[0] == pytest.approx(1.46952, abs=1e-3) and ds[1] == pytest.approx(ds[0], abs=1e-4)


# ------------------------------------------------------------------ 12. which equilibrium?
def test_a_solve_reports_its_stability(tmp_path):
    sol = casshell.solve("volvox", "classical", n=200, params={"k": 3}, contact=False)
    assert sol.n_negative == 0 and sol.stable and sol.other_equilibria == ()
    s = sol.summary()
    assert s["n_negative"] == 0 and s["stable"] is True and s["other_equilibria"] == []
    # files without the new keys (written before them) still load
    data = sol.to_dict()
    for key in ("n_negative", "stable", "other_equilibria"):
        data.pop(key)
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    old = casshell.Solution.load(path)
    assert old.n_negative == -1 and old.other_equilibria == ()
    back = casshell.Solution.load(sol.save(tmp_path / "new.json"))
    assert back.n_negative == 0 and back.stable


def test_cli_shows_stability(capsys):
    assert main(["solve", "volvox", "--model", "classical", "--n", "200", "--set", "k=3"]) == 0
    assert "stability      stable" in capsys.readouterr().out
    assert main(["solve", "volvox", "--model", "classical", "--n", "200", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_negative"] == 0


def test_nested_meshes_on_different_equilibria_say_so():
    """Between the folds of the classical w = 0.6 curve (k = 7.29 .. 7.33) the n/4 mesh of
    a cold solve finds another equilibrium: a warning and a message say that there are
    several, which one this is (its stability) and what the other one was."""
    with pytest.warns(casshell.CasshellWarning, match="several equilibria"):
        sol = casshell.solve("volvox", "classical", n=400,
                             params={"k": 7.325, "w": 0.6}, contact=False)
    assert sol.converged and sol.n_negative == 0
    assert "several equilibria" in sol.message and "trace()" in sol.message
    assert len(sol.other_equilibria) == 1
    other = sol.other_equilibria[0]
    assert other["n"] == 100 and abs(other["d"] - sol.d) > 0.01
    assert "lower_energy" in other


def test_an_unstable_equilibrium_says_so():
    """Started at the unstable middle of the S-curve, the solve returns that saddle: its
    n_negative says so, with a warning."""
    import types

    from casshell.discrete.boxscheme import get_discretisation

    br = casshell.trace("volvox", "classical", "k", 7.2, 7.4, n=400,
                        params={"w": 0.6}, progress=False, contact=False)
    middle = [i for i, p in enumerate(br.points) if p.n_negative == 1]
    i = middle[len(middle) // 2]
    u = get_discretisation(br.scene, br.model, br.n).split(br.states[i][0])
    guess = types.SimpleNamespace(s=br.nodes, rt=u.rt, psit=u.psit, fs=u.fs,
                                  sm=0.5 * (br.nodes[1:] + br.nodes[:-1]))
    with pytest.warns(casshell.CasshellWarning, match="unstable"):
        sol = casshell.solve("volvox", "classical", n=400,
                             params={"w": 0.6, "k": br.points[i].value_mesh},
                             guess=guess, error_estimate=False, contact=False)
    assert sol.converged and sol.n_negative == 1 and not sol.stable
    assert sol.d == pytest.approx(br.points[i].d_mesh, rel=1e-8)  # one mesh: mesh values


# ------------------------------------------------------------------ 5. huge ranges
def test_a_huge_range_finds_the_folds_of_the_interval():
    """k from 0 to 1e6: the branch turns back below k = 0 after its folds, as it does from
    0 to 40; it may not wander back and forth for 5 % of 1e6 collecting folds (109 for
    k < 40, against 9)."""
    kw = dict(n=200, max_points=1500, eigenvalues=False, progress=False, contact=False)
    small = casshell.trace("volvox", "classical", "k", 0, 40, **kw)
    huge = casshell.trace("volvox", "classical", "k", 0, 1e6, **kw)
    folds = [f.value for f in small.folds]
    assert len(folds) == 9 and "turned back" in small.stopped and "turned back" in huge.stopped
    assert [f.value for f in huge.folds if f.value < 40] == pytest.approx(folds, abs=1e-6)
    assert min(p.value for p in huge.points) > -0.06 * max(p.value for p in huge.points)


# ------------------------------------------------------------------ 6. trace options
@pytest.mark.parametrize("method", ["arclength", "natural"])
@pytest.mark.parametrize("option, value", [
    ("step", float("nan")), ("step", 0), ("step", -1), ("step", math.inf), ("step", True),
    ("max_step", float("nan")), ("max_step", 0), ("min_step", 0), ("min_step", -1e-9),
    ("max_points", 0), ("max_points", 1.5), ("max_angle", float("nan")), ("max_angle", 90),
    ("constriction_margin", 0), ("step", "0.1")])
def test_bad_trace_options_are_refused(method, option, value):
    with pytest.raises(casshell.InputError, match=option):
        casshell.trace("volvox", "classical", "k", 0, 1, n=100, method=method,
                       **{option: value})


def test_trace_options_step_bounds():
    with pytest.raises(casshell.InputError, match="below min_step"):
        casshell.TraceOptions(step=1e-9, min_step=1e-7)
    with pytest.raises(casshell.InputError, match="exceeds max_step"):
        casshell.TraceOptions(step=0.5, max_step=0.1)
    br = casshell.trace("volvox", "classical", "k", 0, 1, n=100, step=0.05, progress=False, contact=False)
    assert br.stopped.startswith("reached") and len(br.points) < 100


# ------------------------------------------------------------------ 7. output paths
def _never(*a, **k):
    raise AssertionError("computed before the output path was checked")


@pytest.fixture
def no_computing(monkeypatch):
    """The CLI's computations replaced by a failure: a refusal must come first."""
    from casshell.app.reproduce import paper
    from casshell.continuation import critical, trace
    from casshell.solvers import cascade

    for module, name in ((cascade, "solve"), (trace, "trace"), (critical, "critical_width"),
                         (paper, "fig3")):
        monkeypatch.setattr(module, name, _never)


@pytest.mark.parametrize("argv, words", [
    (["solve", "volvox", "--out", "/proc/x.json"], "cannot write /proc/x.json"),
    (["solve", "volvox", "--out", "{tmp}"], "is a directory"),
    (["solve", "volvox", "--out", "{tmp}/missing/x.json"], "does not exist"),
    (["solve", "volvox", "--out", "{file}/x.json"], "does not exist"),
    (["trace", "volvox", "--out", "/proc/x.json"], "cannot write /proc/x.json"),
    (["trace", "volvox", "--plot", "/proc/x.png"], "cannot write /proc/x.png"),
    (["trace", "volvox", "--plot", "{tmp}/x.xyz"], ".png"),
    (["trace", "volvox", "--plot", "{tmp}"], "is a directory"),
    (["reproduce", "--out", "/proc/sub"], "/proc/sub"),
    (["reproduce", "--out", "{file}"], "not a folder"),
    (["reproduce", "--out", "{file}/sub"], "{file}"),
])
def test_output_paths_are_checked_before_computing(argv, words, tmp_path, capsys,
                                                   no_computing):
    file = tmp_path / "a-file"
    file.write_text("x")
    subst = {"{tmp}": str(tmp_path), "{file}": str(file)}
    for key, value in subst.items():
        argv = [a.replace(key, value) for a in argv]
        words = words.replace(key, value)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_unwritable_output_exits_2_in_a_fresh_process():
    out = _cli("solve", "volvox", "--n", "200", "--out", "/proc/x.json", timeout=120)
    assert out.returncode == 2 and "cannot write" in out.stderr and not out.stdout
    assert "Traceback" not in out.stderr


def test_writes_are_atomic(tmp_path, monkeypatch):
    """A failed write leaves the previous file whole and no temporary files behind."""
    from casshell import files, viz

    target = tmp_path / "sol.json"
    target.write_text("previous")
    sol = casshell.solve("volvox", "classical", n=100, error_estimate=False, contact=False)

    def fail(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "replace", fail)
    with pytest.raises(casshell.InputError, match="No space left"):
        sol.save(target)
    br = casshell.trace("volvox", "classical", "k", 0, 0.5, n=100, progress=False, contact=False)
    with pytest.raises(casshell.InputError, match="No space left"):
        viz.save(viz.bifurcation_diagram([br]), tmp_path / "b.png")
    from casshell.app.report import Document

    with pytest.raises(casshell.InputError, match="No space left"):
        Document("t").write(tmp_path)
    assert target.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sol.json"]
    monkeypatch.undo()
    sol.save(target)
    viz.save(viz.bifurcation_diagram([br]), tmp_path / "b.png")
    assert casshell.Solution.load(target).energy == sol.energy
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.png", "sol.json"]


# ------------------------------------------------------------------ 8. loaders
@pytest.fixture(scope="module")
def loader_files(tmp_path_factory):
    import fuzzing_files as fc
    folder = tmp_path_factory.mktemp("files")
    return fc, folder, fc.loader_files(folder)


def test_branch_load_reads_what_trace_out_writes(tmp_path):
    out = tmp_path / "b.json"
    assert main(["trace", "volvox", "--model", "classical", "--n", "100", "--stop", "1",
                 "--out", str(out), "--json"]) == 0
    br = casshell.Branch.load(out)
    assert br.param == "k" and len(br.points) > 2 and br.points[-1].value == 1.0


def _damaged(fc, folder, files, what, kind, seed=0):
    draw = fc.NumpyDraw(np.random.default_rng(seed))
    data, expect, _ = fc.mutate_file(draw, kind, files[what], what)
    path = folder / f"{what}-{kind}-{seed}.json"
    if kind == "directory":
        path.mkdir()
    elif data is not None:
        path.write_bytes(data)
    return path, expect


def _every_case():
    import fuzzing_files as fc
    return ([("solution", k) for k in fc.LOADER_KINDS + fc.SOLUTION_KINDS]
            + [("branch", k) for k in fc.LOADER_KINDS + fc.BRANCH_KINDS])


@pytest.mark.parametrize("what, kind", _every_case())
@pytest.mark.parametrize("seed", [0, 1])
def test_damaged_files_are_refused_naming_the_file(loader_files, what, kind, seed):
    fc, folder, files = loader_files
    path, expect = _damaged(fc, folder, files, what, kind, seed)
    load = casshell.Solution.load if what == "solution" else casshell.Branch.load
    if expect == "load":
        load(path)
        return
    try:
        load(path)
    except casshell.InputError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
    else:
        assert expect == "either", f"{kind} loaded"


@pytest.mark.parametrize("change, words", [
    (lambda d: d.update(version=99), "version 99"),
    (lambda d: d.update(rt=d["rt"][:10]), "rt has 10 values"),
    (lambda d: d.update(params=[1, 2]), "params must be an object"),
    (lambda d: d.pop("energy"), "missing key 'energy'"),
    (lambda d: d.update(n=32.5), "n must be an integer"),
    (lambda d: d.update(scene="torus"), "custom scene 'torus'"),
])
def test_the_message_names_the_problem(loader_files, tmp_path, change, words):
    _, _, files = loader_files
    data = json.loads(json.dumps(files["solution"]))
    change(data)
    path = tmp_path / "x.json"
    path.write_text(json.dumps(data))
    with pytest.raises(casshell.InputError, match="x.json") as exc:
        casshell.Solution.load(path)
    assert words in str(exc.value)


@pytest.mark.parametrize("what", ["solution", "branch"])
@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_numbers_are_refused(loader_files, tmp_path, what, token):
    """casshell writes null for a missing number: NaN, Infinity or an overflowing number
    in a file is refused, naming the file and the token."""
    _, _, files = loader_files
    text = json.dumps(files[what])
    i = text.index('"d": ') + len('"d": ')
    j = min(k for k in (text.find(",", i), text.find("}", i)) if k > 0)
    path = tmp_path / "x.json"
    path.write_text(text[:i] + token + text[j:])
    load = casshell.Solution.load if what == "solution" else casshell.Branch.load
    with pytest.raises(casshell.InputError, match="x.json") as exc:
        load(path)
    assert token.lstrip("-") in str(exc.value)


def test_a_trace_without_error_bars_says_so_before_tracing():
    """levels=3 on a mesh whose n/2 does not resolve the scene: a warning with the n to
    use, before any work, instead of points whose error bars are silently missing."""
    with pytest.warns(casshell.CasshellWarning, match=r"no error bars .*use n >= 112"):
        br = casshell.trace("volvox", "classical", "k", 0, 0.2, n=100,
                            params={"w": 0.8}, progress=False,
                            contact=False)
    assert all(p.error.method == "none" for p in br.points)


def test_a_restart_on_another_mesh_keeps_its_branch():
    """A point just past a fold, restarted on a finer mesh (whose fold lies at a slightly
    smaller k): the trace starts on the same branch, at the same d, and says so (it
    jumped to the upper branch, d = 1.59, silently)."""
    br = casshell.trace("volvox", "classical", "k", 0, 8, n=200, params={"w": 0.8}, progress=False,
                        contact=False, levels=1)
    i = br.folds[0].after
    p = br.points[i]
    assert p.n_negative == 1 and abs(p.value - br.folds[0].value) < 1e-3
    with pytest.warns(casshell.CasshellWarning, match="no counterpart"):
        again = casshell.trace(start_from=br, index=i, stop=8.0, n=400, progress=False,
                               contact=False, levels=1)
    q = again.points[0]
    assert abs(q.d - p.d) < 1e-3 and q.n_negative == 1 and abs(q.value - p.value) < 1e-2


# ------------------------------------------------------------------ 9. critical width
@pytest.mark.parametrize("kw, words", [
    (dict(n=100), "use n >= 112"), (dict(n=20), "n/2 = 10"),
    (dict(params={"w": 0.5}), "conflicts"), (dict(params={"kb": -2}), "conflicts"),
    (dict(params={"k": 1}), "conflicts"), (dict(bracket=(0.4, math.inf)), "bracket"),
    (dict(n=100, bracket=(0.4, 1.2)), "use n >= 112")])
def test_critical_width_refuses_before_searching(monkeypatch, kw, words):
    from casshell.continuation import critical

    monkeypatch.setattr(critical, "_root", _never)
    with pytest.raises(casshell.InputError, match=words.replace("/", ".")):
        casshell.critical_width("volvox", "classical", **kw)


def test_critical_width_advice_is_enough(monkeypatch):
    from casshell.continuation import critical

    sc = casshell.get_scene("volvox")
    critical._check_before_searching(sc, 112, (0.4, 0.8), None, True)
    critical._check_before_searching(sc, 100, (0.4, 0.8), None, False)


@pytest.mark.parametrize("name", ["w", "k", "kb"])
def test_cli_critical_width_refuses_set_w_and_k(capsys, name):
    assert main(["critical-width", "volvox", "--set", f"{name}=0.5"]) == 2
    assert "conflicts" in capsys.readouterr().err


def test_ascii_terminal_gets_plus_minus():
    out = _cli("solve", "volvox", "--n", "200", PYTHONIOENCODING="ascii")
    assert out.returncode == 0, out.stderr
    assert "(+/- " in out.stdout and "Traceback" not in out.stderr


def test_broken_pipe_is_quiet():
    """``casshell ... | head``: the reader went away; no traceback, and not status 1 (a
    solve that did not converge) but 141, as a process ended by SIGPIPE."""
    for args in (["scenes"], ["solve", "volvox", "--n", "200", "--json"]):
        proc = subprocess.Popen([sys.executable, "-m", "casshell", *args], env=_env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdout.close()  # before anything is written
        err = proc.stderr.read().decode()
        proc.stderr.close()
        assert proc.wait(timeout=120) == 141, err
        assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_interrupt_while_importing_is_one_line(tmp_path):
    """Ctrl-C while CasADi is being imported (made certain here by a casadi that raises
    KeyboardInterrupt on import): "casshell: interrupted", status 130, no traceback."""
    fake = tmp_path / "casadi"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise KeyboardInterrupt\n")
    env = _env()
    env["PYTHONPATH"] = os.pathsep.join((str(tmp_path), env["PYTHONPATH"]))
    for args in (["solve", "volvox"], ["scenes"], ["--version"]):
        out = subprocess.run([sys.executable, "-m", "casshell", *args], capture_output=True,
                             text=True, env=env, timeout=60)
        if args == ["--version"]:  # needs nothing heavy at all
            assert out.returncode == 0 and out.stdout.startswith("casshell "), out.stderr
            continue
        assert out.returncode == 130 and out.stderr == "casshell: interrupted\n", out.stderr


def test_import_casshell_is_light():
    code = "import sys, casshell; print('casadi' in sys.modules); casshell.solve; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=_env(), timeout=120)
    assert out.stdout.split() == ["False", "True"], out.stderr


def test_progress_says_interrupted_not_done(capsys, monkeypatch):
    import io

    from casshell.progress import Progress
    from casshell.continuation.core import Continuer

    for exc, word in ((KeyboardInterrupt, "interrupted"), (RuntimeError, "stopped")):
        stream = io.StringIO()
        with pytest.raises(exc):
            with Progress("trace k", 0, 1, enabled=True, stream=stream):
                raise exc()
        assert word in stream.getvalue() and "done" not in stream.getvalue()

    calls = []

    def correct(self, *a, **k):
        calls.append(1)
        if len(calls) > 3:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    real = Continuer.correct
    monkeypatch.setattr(Continuer, "correct", correct)
    import casshell.progress as progress_mod

    monkeypatch.setattr(progress_mod, "_interactive", lambda: True)  # (as on a terminal)
    assert main(["trace", "volvox", "--model", "classical", "--n", "100", "--stop", "5"]) == 130
    err = capsys.readouterr().err
    assert "interrupted after" in err and "done" not in err
    assert err.rstrip().endswith("casshell: interrupted")


def test_atomic_writes_keep_ordinary_permissions(tmp_path):
    from casshell.files import atomic_write

    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    atomic_write(tmp_path / "new.txt", "x")
    assert (tmp_path / "new.txt").stat().st_mode == plain.stat().st_mode  # not 0600
    plain.chmod(0o640)
    atomic_write(plain, "y")
    assert plain.stat().st_mode & 0o777 == 0o640 and plain.read_text() == "y"
