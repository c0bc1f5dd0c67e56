"""The project's own documents say what the code does."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

import casshell

ROOT = Path(__file__).resolve().parents[1]


REFERENCE = ROOT / "docs" / "reference"
#: public functions whose docstrings do not name every parameter, and the parameters
#: missing: none (a test checks this exactly, so a new gap fails it).
UNDOCUMENTED_PARAMETERS: dict[str, set] = {}


def _public_names() -> list[str]:
    return [name for name in casshell.__all__ if not name.startswith("__")]


def _reference_entries() -> list[tuple[str, str]]:
    """(page, identifier) of every mkdocstrings directive ``::: identifier``."""
    return [(page.name, ident) for page in sorted(REFERENCE.glob("*.md"))
            for ident in re.findall(r"^::: (\S+)", page.read_text(), flags=re.M)]


def _resolve(identifier: str):
    """The object an identifier ``package.module.Name`` names, imported."""
    import importlib

    module, _, name = identifier.rpartition(".")
    return getattr(importlib.import_module(module), name)


def test_reference_pages_list_every_public_name_once_at_its_home():
    """The API reference (mkdocstrings pages, rendered from the docstrings at build time)
    lists every name of ``casshell.__all__`` once, by an identifier that resolves to the
    public object itself (or, for an entry point with its higher layers bound, to the
    function it wraps): the reference cannot miss or misplace a public name."""
    entries = _reference_entries()
    listed = [ident.rsplit(".", 1)[1] for _, ident in entries]
    assert sorted(listed) == sorted(_public_names()), \
        (set(_public_names()) - set(listed), [n for n in listed if listed.count(n) > 1])
    for page, ident in entries:
        public = getattr(casshell, ident.rsplit(".", 1)[1])
        found = _resolve(ident)
        assert found is public or found is getattr(public, "__wrapped__", None), (page, ident)


def test_reference_index_names_every_reference_page():
    index = (REFERENCE / "index.md").read_text()
    for page in REFERENCE.glob("*.md"):
        if page.name != "index.md":
            assert f"]({page.name})" in index, page.name


def test_public_functions_document_their_parameters():
    """Every public function has a docstring naming each of its parameters (in a numpy
    Parameters section or in its text); the known gaps are listed above and stay
    exact, so that the list shrinks as they are filled."""
    import inspect

    gaps = {}
    for name in _public_names():
        obj = getattr(casshell, name)
        if inspect.isclass(obj) or not callable(obj):
            continue
        doc = inspect.getdoc(obj)
        assert doc and len(doc) > 40, f"{name} has no docstring"
        params = [p.name for p in inspect.signature(obj).parameters.values()
                  if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
                  and not p.name.startswith("_")]
        missing = {p for p in params if not re.search(rf"\b{re.escape(p)}\b", doc)}
        if missing:
            gaps[name] = missing
    assert gaps == UNDOCUMENTED_PARAMETERS


def test_public_classes_and_errors_have_docstrings():
    import inspect

    for name in _public_names():
        obj = getattr(casshell, name)
        if inspect.isclass(obj):
            assert (obj.__doc__ or "").strip(), f"{name} has no docstring"


def _hook():
    """The site's build hook (docs/hooks/generated.py) as a module."""
    import importlib.util

    pytest.importorskip("mkdocs")
    spec = importlib.util.spec_from_file_location("generated", ROOT / "docs" / "hooks" / "generated.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _nav_pages() -> list[str]:
    """The pages mkdocs.yml's nav names (``- Title: path`` or ``- path``)."""
    text = (ROOT / "mkdocs.yml").read_text().split("\nnav:\n", 1)[1]
    return re.findall(r"^\s*- (?:[^:\n]+: )?(\S+\.(?:md|py))\s*$", text, flags=re.M)


def test_every_page_of_the_site_is_in_the_nav_and_exists():
    """The nav names every page under docs/ (hand-written, notebooks and the pages the
    hook generates: one per section of docs/model.md, the command line) and nothing
    else; the model pages together hold every line of docs/model.md (display formulas
    inside paragraphs as inline ones)."""
    hook = _hook()
    generated = hook.generated_pages()
    written = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")
               if "hooks" not in p.parts} - {"model.md"}
    notebooks = {f"notebooks/{p.name}" for p in (ROOT / "docs" / "notebooks").glob("*.py")}
    nav = _nav_pages()
    assert len(nav) == len(set(nav))
    assert set(nav) == written | notebooks | set(generated)
    sections = re.findall(r"^## (\d+[a-z]?)\. ", (ROOT / "docs" / "model.md").read_text(), flags=re.M)
    model_pages = [name for name in generated if name.startswith("model/") and name != "model/index.md"]
    assert [name.split("/")[1].split("-")[0] for name in model_pages] == sections
    joined = "\n".join(generated[name] for name in generated if name.startswith("model/"))
    for line in hook.display_inline((ROOT / "docs" / "model.md").read_text()).splitlines():
        if line.strip() and not line.startswith("#"):
            assert line in joined, line


def test_command_line_page_gives_every_commands_help():
    """The command line page has a section for every command of COMMANDS with every
    option its parser takes."""
    from casshell.app.cli import build_parser
    from casshell.app.commands import COMMANDS

    page = _hook().cli_page()
    sub = next(a for a in build_parser(full=True)._actions if a.dest == "command")
    for name, _ in COMMANDS:
        assert f"\n## casshell {name}\n" in page, name
        section = page.split(f"\n## casshell {name}\n", 1)[1].split("\n## ", 1)[0]
        for action in sub.choices[name]._actions:
            for option in action.option_strings:
                assert option in section, (name, option)


def test_documents_named_in_the_project_exist():
    """Every ``docs/...`` file the README, the package, the tests and the benchmarks name
    is in the repository (docs/model.md is the single-file model document)."""
    paths = [ROOT / "README.md", *(ROOT / "casshell").rglob("*.py"), *(ROOT / "tests").glob("*.py"),
             *(ROOT / "benchmarks").glob("*.py")]
    named = {m for p in paths for m in re.findall(r"\bdocs/[\w/.-]+\.(?:md|py)\b", p.read_text())}
    assert "docs/model.md" in named
    for doc in named:
        assert (ROOT / doc).is_file(), doc


def _guide_python_blocks() -> list[str]:
    return [block for page in sorted((ROOT / "docs").rglob("*.md"))
            for block in re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)]


def test_guide_python_blocks_are_valid_and_name_real_functions():
    """Every Python block of the site's pages compiles and every ``casshell.name`` it
    uses exists (as the README's blocks, below)."""
    import ast

    blocks = _guide_python_blocks()
    assert len(blocks) >= 9
    for block in blocks:
        for node in ast.walk(ast.parse(block)):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and node.value.id == "casshell":
                assert hasattr(casshell, node.attr), f"casshell.{node.attr}"


def test_model_document_is_in_the_project_and_referenced():
    model = (ROOT / "docs" / "model.md").read_text()
    for term in ("eq:edensk", "eq:edens2", "energy_mesh", "d_mesh", "pole", "contact",
                 "axisymmetric"):
        assert term in model, term
    for path in list((ROOT / "casshell").rglob("*.py")) + [ROOT / "README.md"]:
        assert "MODEL.md" not in path.read_text(), f"{path} points to a document users do not have"


def test_one_version():
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'dynamic = \["version"\]', text) and 'version = {attr = "casshell.__version__"}' in text
    assert re.fullmatch(r"\d+\.\d+\.\d+", casshell.__version__)
    assert (ROOT / "LICENSE").is_file()


def _readme_python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_python_blocks_are_valid_and_name_real_functions():
    """Every Python block of the README compiles as it stands (no ``...`` in a call) and
    every ``casshell.name`` it uses exists."""
    import ast

    blocks = _readme_python_blocks()
    assert len(blocks) >= 3
    for block in blocks:
        tree = ast.parse(block)
        for node in ast.walk(tree):
            assert not (isinstance(node, ast.Constant) and node.value is Ellipsis), \
                f"a placeholder '...' in:\n{block}"
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and node.value.id == "casshell":
                assert hasattr(casshell, node.attr), f"casshell.{node.attr}"


#: a measured midline for the blocks that fit one (``shape.csv``): a large-bending
#: equilibrium's nodes with seeded noise of 1e-3 undeformed radii
_SHAPE = """import numpy as _np
_sol = casshell.solve("volvox", "large-bending", params={"k": 5.5, "w": 0.55}, contact=False)
_pts = _np.column_stack([_sol.rt, _sol.zt])[::8]
_pts = _pts + _np.random.default_rng(31).normal(0.0, 1e-3, _pts.shape)
_np.savetxt("shape.csv", _pts, delimiter=",", header="r,z", comments="")
"""


def _run_verbatim(blocks: list[str], cwd) -> subprocess.CompletedProcess:
    code = "\n".join(["import casshell", "import warnings",
                      "warnings.simplefilter('ignore', casshell.CasshellWarning)", _SHAPE]
                     + [b for b in blocks if "casshell.sweep(" not in b])
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True,
                          text=True, timeout=1800)


@pytest.mark.slow
def test_readme_python_blocks_run_verbatim(tmp_path):
    """The README's API blocks run as written (the sweep block's Dask cluster aside; the
    fit's target file made first)."""
    r = _run_verbatim(_readme_python_blocks(), tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]


@pytest.mark.slow
def test_guide_python_blocks_run_verbatim(tmp_path):
    """The site's Python blocks run as written, likewise."""
    r = _run_verbatim(_guide_python_blocks(), tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
