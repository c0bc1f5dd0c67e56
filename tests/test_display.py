"""Rich display of the results: readable reprs with the headline numbers, HTML tables,
PNG figures through the registry of casshell.display (registered by casshell.viz,
loaded on the first figure asked for, not at ``import casshell``)."""
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import casshell
from casshell import display
from casshell.display import pm

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def branch(lb_branch_64):
    return lb_branch_64


@pytest.fixture(scope="module")
def solution():
    return casshell.solve("volvox", params={"k": 3.0, "w": 0.8}, n=128)


@pytest.fixture(scope="module")
def equilibria():
    with warnings.catch_warnings():  # (one of them passes through itself: said, not tested)
        warnings.simplefilter("ignore", casshell.CasshellWarning)
        return casshell.equilibria("volvox", params={"k": 6.0, "w": 0.8}, n=64)


@pytest.fixture(scope="module")
def stability(solution):
    return casshell.stability(solution, modes=range(0, 3))


def _is_table(text):
    assert text.startswith("<table>") and text.endswith("</table>")
    assert text.count("<tr>") == text.count("</tr>") >= 3


def test_solution(solution):
    r = repr(solution)
    assert f"E={solution.energy:.10g} ± {solution.error.energy:.1e}" in r
    assert f"d={solution.d:.10g} ± {solution.error.d:.1e}" in r
    html = solution._repr_html_()
    _is_table(html)
    assert pm(solution.d, solution.error.d, 10) in html
    assert "k = 3, w = 0.8" in html  # the parameters that differ from the defaults


def test_branch(branch):
    r = repr(branch)
    assert len(branch.folds) == 2
    for f in branch.folds:
        assert f"fold at k = {pm(f.value, f.error.value)}" in r
    html = branch._repr_html_()
    _is_table(html)
    assert "w = 0.8" in html and html.count("fold ") == 2


def test_equilibria(equilibria):
    r = repr(equilibria)
    assert f"{len(equilibria)} found" in r
    for e in equilibria.equilibria:
        assert f"d = {pm(e.d, e.error.d)}" in r
    assert "lowest" in r and "stable" in r and "1 negative" in r
    html = equilibria._repr_html_()
    _is_table(html)
    assert html.count("equilibrium ") == len(equilibria)


def test_stability(stability):
    r = repr(stability)
    assert pm(stability.energy, stability.error.energy, 10) in r
    assert ("stable" if stability.stable else "unstable") in r
    for sp in stability.modes:
        assert f"m={sp.m}: {sp.smallest_elastic:.3g}" in r
    assert "eigenvalues=" not in r  # not the dataclass's repr of the arrays
    _is_table(stability._repr_html_())


@pytest.mark.parametrize("name", ["solution", "branch", "equilibria", "stability"])
def test_png(name, request):
    from PIL import Image
    import io

    result = request.getfixturevalue(name)
    data = result._repr_png_()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(io.BytesIO(data)) as im:
        assert 150 < im.size[0] < 800 and 150 < im.size[1] < 800


def test_no_renderer_no_png(solution, monkeypatch):
    monkeypatch.setattr(display, "RENDERERS", {})
    monkeypatch.setattr(display, "_LOADERS", [])
    assert solution._repr_png_() is None
    _is_table(solution._repr_html_())  # the table needs no figure


def test_import_casshell_loads_no_figures():
    """``import casshell`` loads neither matplotlib nor casshell.viz; the first figure
    asked for loads casshell.viz, which registers the renderers."""
    code = ("import sys, json, casshell\n"
            "before = [m for m in ('matplotlib', 'casshell.viz', 'numpy') if m in sys.modules]\n"
            "from casshell import display\n"
            "kinds = sorted(display.RENDERERS)\n"
            "class R(casshell.ResultBase): kind = 'nothing-to-draw'\n"
            "none = display.png(R())\n"
            "print(json.dumps([before, kinds, sorted(display.RENDERERS), none,"
            " 'casshell.viz' in sys.modules]))\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True).stdout
    before, kinds, after, none, viz = json.loads(out)
    assert before == [] and kinds == []
    assert after == ["branch", "equilibria", "solution", "stability"]
    assert none is None and viz
