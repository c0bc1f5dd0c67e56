"""The public analyses have one shape: ``f(scene, model, ..., *, n=, params=, options=)``,
one default model, and clear errors (naming the key) for what they do not take; the older
forms still run, with a DeprecationWarning."""
import inspect
import warnings

import pytest

import casshell
from casshell.problem.arguments import DEFAULT_MODEL, largest_mode, modes_list

#: every public analysis of a scene (casshell.__all__)
ANALYSES = ("solve", "trace", "equilibria", "fold_curve", "maxwell_curve", "cusp_curve",
            "sweep", "stability", "solve3d", "trace3d", "energy_profile",
            "deflated_continuation", "critical_width", "fit")
#: those that also take an equilibrium to start from or to examine: model None means
#: DEFAULT_MODEL, or the equilibrium's own
TAKES_EQUILIBRIUM = ("trace", "stability")


@pytest.mark.parametrize("name", ANALYSES)
def test_every_analysis_has_the_same_leading_parameters(name):
    sig = inspect.signature(getattr(casshell, name))
    ps = list(sig.parameters.values())
    assert [p.name for p in ps[:2]] == ["scene", "model"]
    assert all(p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD for p in ps[:2])
    for key in ("n", "params", "options"):
        assert sig.parameters[key].kind is inspect.Parameter.KEYWORD_ONLY, (name, key)
    default = sig.parameters["model"].default
    if name in TAKES_EQUILIBRIUM:
        assert default is None
        assert "large-bending" in inspect.getdoc(getattr(casshell, name))
    else:
        assert default == DEFAULT_MODEL == "large-bending"


def test_a_default_model_of_none_is_the_large_bending_one():
    br = casshell.trace("sphere", None, "k0", 1.0, 1.05, n=32, params={"f": 1.0}, levels=1,
                        contact=False, progress=False, max_points=4)
    assert br.model.name == DEFAULT_MODEL
    st = casshell.stability("sphere", n=32, params={"f": 1.05, "k0": 1.0}, modes=1,
                            eigenvalues=1)
    assert st.model.name == DEFAULT_MODEL
    assert casshell.solve("sphere", n=32, params={"f": 1.05}, contact=False,
                          error_estimate=False).model.name == DEFAULT_MODEL


def test_n_is_keyword_only():
    with pytest.raises(TypeError):
        casshell.solve("sphere", "classical", 32)
    with pytest.raises(TypeError):
        casshell.equilibria("sphere", "classical", 32)


@pytest.mark.parametrize("name, args", [
    ("solve", ("sphere", "classical")), ("trace", ("sphere", "classical", "k0", 1.0, 1.1)),
    ("equilibria", ("sphere", "classical")), ("fold_curve", ("volvox", "classical")),
    ("maxwell_curve", ("volvox", "classical")), ("cusp_curve", ("volvox", "classical")),
    ("sweep", ("volvox", "classical")), ("stability", ("sphere", "classical")),
    ("solve3d", ("volvox",)), ("trace3d", ("volvox", "large-bending", "k", 2.0, 3.0)),
    ("fit", ("volvox", "classical", [[0.1, 0.9], [0.9, 0.1], [0.5, -0.8], [0.2, 0.5]]))])
def test_an_unknown_option_is_refused_by_name(name, args, tmp_path):
    extra = {"over": {"w": [0.5]}, "store": tmp_path / "s"} if name == "sweep" else {}
    with pytest.raises(casshell.InputError, match="'bogus'"):
        getattr(casshell, name)(*args, n=32, options={"bogus": 1}, **extra)


@pytest.mark.parametrize("name, args", [
    ("solve", ("sphere", "classical")), ("trace", ("sphere", "classical", "k0", 1.0, 1.1)),
    ("equilibria", ("sphere", "classical")), ("solve3d", ("volvox",)),
    ("sweep", ("volvox", "classical")), ("trace3d", ("volvox", "large-bending", "k", 2.0, 3.0))])
def test_an_unknown_keyword_is_refused_by_name(name, args, tmp_path):
    extra = {"over": {"w": [0.5]}, "store": tmp_path / "s"} if name == "sweep" else {}
    with pytest.raises(casshell.InputError, match="'wdith'"):
        getattr(casshell, name)(*args, n=32, wdith=0.5, **extra)


def test_the_trace_tells_options_from_scene_parameters():
    kw = dict(n=32, levels=1, contact=False, progress=False)
    with pytest.raises(casshell.InputError, match="unknown keyword 'stepp'.*did you mean 'step'"):
        casshell.trace("sphere", "classical", "k0", 1.0, 1.1, stepp=0.1, **kw)
    with pytest.raises(casshell.InputError, match="unknown trace option.*'bogus'"):
        casshell.trace("sphere", "classical", "k0", 1.0, 1.1, options={"bogus": 1}, **kw)
    with pytest.raises(casshell.InputError, match="TraceOptions"):
        casshell.trace("sphere", "classical", "k0", 1.0, 1.1, options=3, **kw)
    # options as a mapping, as a TraceOptions, or as keywords: the same branch
    a = casshell.trace("sphere", "classical", "k0", 1.0, 1.05, n=32, params={"f": 1.0},
                       contact=False, options={"levels": 1, "progress": False, "step": 0.05})
    b = casshell.trace("sphere", "classical", "k0", 1.0, 1.05, n=32, params={"f": 1.0},
                       contact=False, options=casshell.TraceOptions(levels=1, progress=False),
                       step=0.05)
    assert a.options == b.options and [p.d for p in a.points] == [p.d for p in b.points]
    with pytest.warns(DeprecationWarning, match=r"params=\{'f': 1.0\}"):  # the old mixing
        c = casshell.trace("sphere", "classical", "k0", 1.0, 1.05, n=32, f=1.0, contact=False,
                           options={"levels": 1, "progress": False, "step": 0.05})
    assert [p.d for p in c.points] == [p.d for p in a.points]


def test_scene_parameters_as_keywords_still_work_with_a_warning():
    new = casshell.solve("sphere", "classical", n=32, params={"f": 1.05}, contact=False,
                         error_estimate=False)
    with pytest.warns(DeprecationWarning, match="scene parameters as keywords") as rec:
        old = casshell.solve("sphere", "classical", n=32, f=1.05, contact=False,
                             error_estimate=False)
    assert rec[0].filename == __file__  # the warning points at the caller's line
    assert old.energy == new.energy and old.params == new.params
    with pytest.warns(DeprecationWarning), pytest.raises(casshell.InputError, match="twice"):
        casshell.solve("sphere", "classical", n=32, params={"f": 1.05}, f=1.1)


def test_options_of_solve_as_a_mapping():
    a = casshell.solve("sphere", "classical", n=32, params={"f": 1.05}, contact=False,
                       options={"error_estimate": False})
    b = casshell.solve("sphere", "classical", n=32, params={"f": 1.05}, contact=False,
                       error_estimate=False)
    assert a.energy == b.energy and a.options == b.options
    with pytest.raises(casshell.InputError, match="'solver' given twice"):
        casshell.solve("sphere", "classical", n=32, solver="ipopt",
                       options={"solver": "newton", "error_estimate": False})
    with pytest.raises(casshell.InputError, match="options must be a mapping"):
        casshell.solve("sphere", "classical", n=32, options=["solver"])


def test_modes_are_the_largest_m():
    assert list(modes_list(3)) == [0, 1, 2, 3] and list(modes_list(range(0, 4))) == [0, 1, 2, 3]
    assert largest_mode(range(0, 6)) == 5 and largest_mode([0, 1, 2]) == 2
    assert casshell.TraceOptions(modes=range(0, 4)).modes == 3
    for bad in (-1, True, 0.5, "3", None):
        with pytest.raises(casshell.InputError, match="modes"):
            modes_list(bad)
    for bad in ([1, 2], range(1, 4), range(0, 0)):
        with pytest.raises(casshell.InputError, match="modes"):
            casshell.TraceOptions(modes=bad)
    sol = casshell.solve("sphere", "classical", n=40, params={"f": 1.05}, contact=False,
                         error_estimate=False)
    new = casshell.stability(sol, modes=2, eigenvalues=1)
    with pytest.warns(DeprecationWarning, match="modes="):
        old = casshell.stability(sol, range(0, 3), eigenvalues=1)
    assert [sp.m for sp in new.modes] == [sp.m for sp in old.modes] == [0, 1, 2]
    assert [sp.smallest_elastic for sp in new.modes] == [sp.smallest_elastic for sp in old.modes]
    with pytest.raises(casshell.InputError, match="classical"):
        casshell.stability(sol, "large-bending", modes=1)
    with pytest.raises(casshell.InputError, match="params"):
        casshell.stability(sol, params={"f": 1.1})


def test_the_sweep_takes_param_and_options(tmp_path):
    kw = {"store": tmp_path / "s"}
    with pytest.raises(casshell.InputError, match="'w' is both swept and traced"):
        casshell.sweep("volvox", "classical", "w", over={"w": [0.5]}, **kw)
    with pytest.warns(DeprecationWarning, match="param="), \
            pytest.raises(casshell.InputError, match="'w' is both swept and traced"):
        casshell.sweep("volvox", "classical", trace="w", over={"w": [0.5]}, **kw)
    with pytest.warns(DeprecationWarning, match="options="), \
            pytest.raises(casshell.InputError, match="the sweep's to set"):
        casshell.sweep("volvox", "classical", over={"w": [0.5]}, trace_options={"shapes": False},
                       **kw)
    with pytest.raises(casshell.InputError, match="contact-free"):
        casshell.sweep("volvox", "classical", over={"w": [0.5]}, contact=True, **kw)
    with pytest.raises(casshell.InputError, match="over"):
        casshell.sweep("volvox", "classical", **kw)


def test_solve3d_takes_the_old_forms_with_a_warning():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        with pytest.raises(casshell.InputError, match="unknown parameter 'q'"):
            casshell.solve3d("volvox", {"q": 1.0}, ns=8)
    assert sum(issubclass(w.category, DeprecationWarning) for w in rec) == 2
    with pytest.warns(DeprecationWarning), \
            pytest.raises(casshell.InputError, match="n=8 and ns=16"):
        casshell.solve3d("volvox", n=8, ns=16)


def test_trace3d_takes_the_old_forms_with_a_warning():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        with pytest.raises(casshell.InputError, match="unknown parameter 'q'"):
            casshell.trace3d("volvox", {"q": 1.0}, "k", 2.0, 3.0, 0.5, ns=8)
    assert sum(issubclass(w.category, DeprecationWarning) for w in rec) == 2
    with pytest.warns(DeprecationWarning), \
            pytest.raises(casshell.InputError, match="n=8 and ns=16"):
        casshell.trace3d("volvox", "large-bending", "k", 2.0, 3.0, n=8, ns=16)
    with pytest.raises(casshell.InputError, match="model must be"):
        casshell.trace3d("volvox", 0.5, "k", 2.0, 3.0)


def test_no_test_imports_a_benchmark():
    """The tests share code with the benchmarks through tests/ modules (fuzzing,
    fuzzing_files, fuzzing_env, env_faults), never by importing a benchmarks/ script;
    they run a benchmark only as a program (a subprocess)."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    scripts = {p.stem for p in (root / "benchmarks").glob("*.py")}
    for path in (root / "tests").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert name.split(".")[0] not in scripts | {"benchmarks"}, (path.name, name)
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") in (
                    "spec_from_file_location", "run_path"):
                assert "benchmarks" not in ast.unparse(node), (path.name, ast.unparse(node))
