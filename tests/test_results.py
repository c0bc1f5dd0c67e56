"""One result base: every result type saved, loaded by casshell.load as its own type and
equal to the original (arrays and floats exactly); custom scenes by their importable
source; files of a newer version, or of another kind, refused."""
import dataclasses
import functools
import json
import math
import sys
import textwrap
import warnings

import numpy as np
import pytest

import casshell
from casshell.results import KINDS, PROVENANCE, ErrorEstimate, ResultBase, equal


def _roundtrip(obj, tmp_path, name: str, **save_kw):
    """obj saved, loaded by casshell.load and by its own type: both equal to it."""
    path = obj.save(tmp_path / f"{name}.json", **save_kw)
    data = json.loads(path.read_text())
    assert data["format"] == f"casshell.{obj.kind}" and data["version"] == obj.version
    back = casshell.load(path)
    assert type(back) is type(obj)
    for f in dataclasses.fields(obj):  # field by field: a failure names the field
        if f.compare:  # (not a live object, which is not saved)
            assert equal(getattr(back, f.name), getattr(obj, f.name)), f.name
    assert back == obj and type(obj).load(path) == obj
    return path, back


def _newer_refused(path, kind):
    data = json.loads(path.read_text())
    data["version"] += 1
    path.write_text(json.dumps(data))
    with pytest.raises(casshell.InputError, match=f"unsupported {kind} file version"):
        casshell.load(path)


# ------------------------------------------------------------------ the base
def test_every_kind_declares_the_provenance_fields():
    for kind in KINDS:
        cls = casshell.results.kind_class(kind)
        assert issubclass(cls, ResultBase) and cls.kind == kind
        names = {f.name for f in dataclasses.fields(cls)}  # (or a property, a constant:
        assert all(p in names or hasattr(cls, p) for p in PROVENANCE), kind  # n, model)


def test_equal_compares_exactly_with_nan_equal_to_nan():
    a = ErrorEstimate(method="richardson-2", energy=1e-9)
    assert equal(a, ErrorEstimate(method="richardson-2", energy=1e-9))  # the NaN fields
    assert not equal(a, dataclasses.replace(a, energy=1e-9 * (1 + 2**-50)))
    assert equal(np.array([1.0, math.nan]), np.array([1.0, math.nan]))
    assert not equal(np.array([1.0, 2.0]), np.array([1.0, 2.0 + 1e-15]))
    assert not equal(np.zeros(2), np.zeros(3))
    assert equal({"a": [1.0, None]}, {"a": (1.0, math.nan)})  # JSON null: a missing number
    assert not equal({"a": 1.0}, {"b": 1.0})


def test_error_estimate_reads_like_the_dicts_it_replaces():
    e = ErrorEstimate.bars("richardson-2", value=1e-4, value2=None)
    assert e.get("value") == 1e-4 and e.get("value2") is None and e.get("nope") is None
    assert math.isnan(e.value2) and e.get("value2", 0.0) == 0.0
    assert e["value"] == 1e-4 and math.isnan(e["value2"])
    with pytest.raises(KeyError):
        e["w"]


# ------------------------------------------------------------------ the result types
def _quiet(make):
    """``make()`` with casshell's warnings recorded (:data:`_WARNED`), not raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", casshell.CasshellWarning)
        obj = make()
    _WARNED[obj.kind] = [str(w.message) for w in caught]
    return obj


_WARNED: dict = {}

#: one small, fast instance of every kind of result (built once, by :func:`built`)
_BUILDERS = {
    "solution": lambda: casshell.solve("volvox", "classical", n=200,
                                       params={"k": 3.0}, contact=False),
    "branch": lambda: casshell.trace("volvox", "classical", "k", 0.0, 4.0, n=100, params={"w": 0.8},
                                     levels=1, progress=False, contact=False),
    "foldcurve": lambda: _quiet(lambda: casshell.fold_curve(
        "volvox", "classical", n=128, levels=2, hi=0.8, others=False)),
    "maxwellcurve": lambda: casshell.maxwell_curve("volvox", "classical", n=100, levels=1,
                                                   lo=0.7, hi=0.8),
    "criticalwidth": lambda: casshell.critical_width("volvox", "classical", n=128,
                                                     bracket=(0.55, 0.62), progress=False),
    "cuspcurve": lambda: casshell.cusp_curve("volvox", "classical", values=(0.15, 0.16),
                                             n=100, levels=1),
    "equilibria": lambda: _quiet(lambda: casshell.equilibria(
        "volvox", "classical", n=100, levels=1, params={"w": 0.8, "k": 5.0}, max_solves=12)),
    "energyprofile": lambda: casshell.energy_profile(
        "volvox", "classical", n=100, params={"w": 0.8, "k": 5.0}, found=built("equilibria"),
        max_points=40),
    "deflatedbranches": lambda: casshell.deflated_continuation(
        "volvox", "classical", "k", [4.5, 5.0], n=100, params={"w": 0.8}),
    "stability": lambda: casshell.stability(built("solution"), modes=2),
    "branchstability": lambda: casshell.stability_along(casshell.trace(
        "volvox", "classical", "k", 0.0, 12.0, n=120, params={"w": 0.9}, levels=1, progress=False,
        contact=False), 2, every=4),
    "solid3d": lambda: casshell.solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=32, nz=2),
    "trace3d": lambda: casshell.trace3d("volvox", "large-bending", "k", 3.5, 4.5, 0.5, n=64,
                                         params={"w": 0.5}, nz=2,
                                        tol=1e-2),
    "shellcomparison": lambda: casshell.compare_shells(built("solid3d"), n=200),
    "fit": lambda: casshell.fit("volvox", "classical", _fit_target(), ("k",), n=120,
                                params={"w": 0.6}, start={"k": 4.5}, levels=2),
    "fitcomparison": lambda: casshell.fit_theories("volvox", target=_fit_target(), free=("k",),
                                                   n=120, params={"w": 0.6}, start={"k": 4.5},
                                                   levels=1, branches="none", lowest=False),
}


def _fit_target():
    """Points of a classical midline (k = 5, w = 0.6, n = 120), offset, with noise 1e-3."""
    rng = np.random.default_rng(5)
    sol = casshell.solve("volvox", "classical", n=120, params={"k": 5.0, "w": 0.6},
                         contact=False)
    P = np.column_stack([sol.rt, sol.zt + 0.2])[::2]
    return P + 1e-3 * rng.standard_normal(P.shape)
_SAVE = {"branch": {"states": True}}  # (a lean branch file is a lean branch)


@functools.cache
def built(kind: str):
    """The instance of ``kind`` of :data:`_BUILDERS` (not to be changed by a test)."""
    return _BUILDERS[kind]()


def test_every_kind_is_built_here():
    assert set(_BUILDERS) == set(KINDS)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_round_trips_equal(kind, tmp_path):
    """Saved, loaded by casshell.load and by its type as its type, equal to the original
    field by field; a file of the next version is refused."""
    obj = built(kind)
    assert type(obj) is casshell.results.kind_class(kind)
    path, back = _roundtrip(obj, tmp_path, kind, **_SAVE.get(kind, {}))
    assert json.loads(path.read_text())["scene"] == obj.scene.name
    assert not [p for p in tmp_path.iterdir() if p != path]  # (atomic: no temporary left)
    _newer_refused(path, kind)


def test_loaded_stability_and_solid3d_carry_error_estimates(tmp_path):
    st = casshell.load(built("stability").save(tmp_path / "st.json"))
    assert isinstance(st.error, ErrorEstimate) and st.error.method == "against-best"
    assert 0 < st.error.energy < 1e-3 and st.system is None
    # the bar of the modes' energy on a coarser mesh holds the finer mesh's energy
    coarse = casshell.stability(built("solution"), modes=0, n=120)
    assert abs(coarse.energy - st.energy) <= coarse.error.energy
    r = casshell.load(built("solid3d").save(tmp_path / "r.json"))
    assert isinstance(r.error, ErrorEstimate) and r.error.method == "halving"
    assert all(isinstance(e, ErrorEstimate) for e in r.error_parts.values())
    fine, along, across = r.levels  # the bars from the levels' values, independently
    for q in ("d", "energy"):
        assert r.error[q] == abs(along[q] - fine[q]) + abs(across[q] - fine[q]) > 0
    bs = casshell.load(built("branchstability").save(tmp_path / "bs.json"))
    for f in (bs.first, bs.first_on_stable):  # the crossing inside its bracket
        e = f["error"]
        assert isinstance(e, ErrorEstimate) and e.method == "bracket"
        assert abs(f["value"] - f["value_point"]) <= e.value and abs(f["d"] - f["d_point"]) <= e.d
    assert bs.branch is None and bs.points[0]["negative"].keys() == {0, 1, 2}
    c = casshell.load(built("shellcomparison").save(tmp_path / "c.json"))
    row = c["classical"]
    assert isinstance(row.error, ErrorEstimate) and isinstance(row.difference, ErrorEstimate)
    assert row["d_bar"] == row.error.d + r.error.d and c["d3_error"] == r.error.d


def test_solution_and_branch_round_trip(tmp_path):
    sol = built("solution")
    back = casshell.load(sol.save(tmp_path / "solution.json"))
    assert back.summary() == sol.summary()
    br = casshell.trace("volvox", "classical", "k", 0.0, 4.0, n=100, params={"w": 0.8}, levels=1,
                        progress=False, contact=False)
    br.switched = {"from": "k", "value": 1.0, "which": 0, "side": 1}  # a declared extra
    assert br.extras["switched"]["value"] == 1.0
    path, back = _roundtrip(br, tmp_path, "branch", states=True)
    assert back.switched == br.switched and back.contact is None
    lean = casshell.load(br.save(tmp_path / "lean.json"))  # without states
    assert lean.states == [] and equal(lean.points, br.points)


def test_branch_extras_are_declared():
    br = built("branch")
    with pytest.raises(ValueError, match="undeclared"):
        dataclasses.replace(br, extras={"mine": 1})
    copy = dataclasses.replace(br, extras={"azimuthal": {"examined": False, "why": "test"}})
    again = dataclasses.replace(copy)  # its own extras: setting one leaves the other alone
    again.azimuthal = None
    assert copy.azimuthal == {"examined": False, "why": "test"} and "azimuthal" not in again.extras


def test_an_older_branch_file_still_loads(tmp_path):
    """Version 2 files written before the error records were complete: the points' and
    folds' error dicts held the parameter's, d's and energy's bars and the method."""
    br = casshell.trace("volvox", "classical", "k", 0.0, 3.0, n=200, params={"w": 0.8}, levels=2,
                        progress=False, contact=False)
    data = br.to_dict()
    for p in data["points"] + data["folds"]:
        p["error"] = {k: p["error"][k] for k in ("k", "d", "energy", "method")}
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    back = casshell.Branch.load(path)
    assert np.array_equal(back.values(), br.values())
    bars = [(p.error.value, p.error.d, p.error.energy, p.error.method) for p in br.points]
    assert [(p.error.value, p.error.d, p.error.energy, p.error.method)
            for p in back.points] == bars
    assert br.points[-1].error.method == "richardson-2" and br.points[-1].error.d > 0
    assert math.isnan(back.points[-1].error.richardson_d)  # (not in the old file)


def test_curves_and_critical_width_carry_their_error_bars():
    fc = built("foldcurve")
    assert fc.cusp is not None and math.isfinite(fc.cusp.error.value2)
    assert len(built("maxwellcurve").points) >= 2
    cw = built("criticalwidth")
    assert cw.error.method == "richardson-2" and cw.error_estimate["w"] == cw.error.value2
    assert cw.error_estimate["mesh"]["w"] == cw.w_mesh
    assert sum(c is not None for c in built("cuspcurve").cusps) >= 2


def test_deflation_profile_and_deflated_continuation(tmp_path):
    found = built("equilibria")
    assert any("not complete" in w for w in _WARNED["equilibria"])  # (a short search)
    assert len(found) == 3 and len(found.states) == 3 and found.unexplored > 0
    assert "states" not in found.to_dict()  # (the command line's JSON: without them)
    lean = casshell.load(found.save(tmp_path / "lean.json", states=False))
    assert lean.states == [] and equal(lean.equilibria, found.equilibria)
    back = casshell.load(found.save(tmp_path / "full.json"))
    assert [b["barrier"] for b in back.barriers()] == [b["barrier"] for b in found.barriers()]
    assert built("deflatedbranches").branches


def test_a_file_of_another_kind_or_damaged_is_refused(tmp_path):
    sol = casshell.solve("volvox", "classical", n=100, params={"k": 1.0}, error_estimate=False,
                         contact=False)
    path = sol.save(tmp_path / "s.json")
    with pytest.raises(casshell.InputError, match="not a casshell equilibria file"):
        casshell.Equilibria.load(path)
    data = json.loads(path.read_text())
    data["format"] = "casshell.foldcurve"
    path.write_text(json.dumps({**data, "version": 1}))
    with pytest.raises(casshell.InputError, match="not a valid casshell foldcurve"):
        casshell.load(path)


# ------------------------------------------------------------------ custom scenes
_SCENE_MODULE = '''
import math
import casadi as ca
import casshell


def midline(s):
    return ca.sin(s), -ca.cos(s), s


def intrinsic(s, p):
    return 1 + 0 * s, 1 + 0 * s, p["k0"] + 0 * s, 1 + 0 * s


def make():
    return casshell.Scene(name="{name}", length=math.pi / 2, midline=midline,
                          intrinsic=intrinsic,
                          params=(casshell.Param("t", 0.1, "thickness", lower=0),
                                  casshell.Param("k0", 1.5, "curvature")),
                          ends=(casshell.POLE, casshell.FREE))


{name} = make()
'''


def _scene_module(tmp_path, monkeypatch, name: str):
    (tmp_path / f"{name}_mod.py").write_text(textwrap.dedent(_SCENE_MODULE.format(name=name)))
    monkeypatch.syspath_prepend(str(tmp_path))
    __import__(f"{name}_mod")
    monkeypatch.setitem(sys.modules, f"{name}_mod", sys.modules[f"{name}_mod"])
    return sys.modules[f"{name}_mod"]


def test_custom_scene_round_trip_by_its_source(tmp_path, monkeypatch):
    mod = _scene_module(tmp_path, monkeypatch, "rtcap")
    sol = casshell.solve(mod.rtcap, "classical", n=100, error_estimate=False, contact=False)
    path = sol.save(tmp_path / "cap.json")
    assert json.loads(path.read_text())["scene_source"] == "rtcap_mod:rtcap"
    back = casshell.load(path)
    assert back.scene is mod.rtcap and back == sol
    del sys.modules["rtcap_mod"]  # a new process: the module imported again
    again = casshell.load(path)
    assert again.scene is not mod.rtcap and again.scene.name == "rtcap" and again == sol
    # a scene made by a factory: declared
    other = mod.make()
    casshell.define_source(other, "rtcap_mod:make")
    sol2 = dataclasses.replace(sol, scene=other)
    assert casshell.load(sol2.save(tmp_path / "cap2.json")).scene.name == "rtcap"


def test_custom_scene_that_cannot_be_imported_is_a_clear_error(tmp_path, monkeypatch):
    mod = _scene_module(tmp_path, monkeypatch, "gonecap")
    sol = casshell.solve(mod.gonecap, "classical", n=100, error_estimate=False, contact=False)
    path = sol.save(tmp_path / "cap.json")
    data = json.loads(path.read_text())
    for ref, words in (("no_such_module_casshell:gonecap", "cannot be imported"),
                       ("gonecap_mod:midline", "calling it failed"),
                       ("math:pi", "not a Scene")):
        path.write_text(json.dumps({**data, "scene_source": ref}))
        with pytest.raises(casshell.InputError, match=words) as exc:
            casshell.load(path)
        assert "scene=" in str(exc.value) and str(path) in str(exc.value)
    assert casshell.load(path, scene=mod.gonecap).scene is mod.gonecap  # given: no import
    orphan = mod.make()  # at no module's top level: stored by name only
    path = dataclasses.replace(sol, scene=orphan).save(tmp_path / "orphan.json")
    assert "scene_source" not in json.loads(path.read_text())
    with pytest.raises(casshell.InputError, match="custom scene 'gonecap': pass scene="):
        casshell.load(path)
    with pytest.raises(casshell.InputError, match="module:qualname"):
        casshell.define_source(orphan, "not a reference")


def test_an_unregistered_model_is_stored_by_its_source(tmp_path, monkeypatch):
    from poisson_model import PoissonClassical

    mod = _scene_module(tmp_path, monkeypatch, "modelcap")
    mod.half = PoissonClassical(0.25)  # a model of no registry, at a module's top level
    assert "classical-nu0.25" not in casshell.MODELS
    sol = casshell.solve("volvox", mod.half, n=100, params={"k": 1.0}, error_estimate=False,
                         contact=False)
    path = sol.save(tmp_path / "half.json")
    assert "model_source" not in json.loads(path.read_text())  # (its class's module: not it)
    with pytest.raises(casshell.InputError, match="unknown model 'classical-nu0.25'"):
        casshell.load(path)
    casshell.define_source(mod.half, "modelcap_mod:half")
    path = sol.save(tmp_path / "half.json")
    assert json.loads(path.read_text())["model_source"] == "modelcap_mod:half"
    back = casshell.load(path)
    assert back.model is mod.half and back == sol
