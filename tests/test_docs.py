"""The project's own documents say what the code does."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

import casshell

ROOT = Path(__file__).resolve().parents[1]


def test_api_reference_is_up_to_date():
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "make_api.py"), "--check"])
    assert r.returncode == 0, "docs/api.md is stale: run python docs/make_api.py"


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


@pytest.mark.slow
def test_readme_python_blocks_run_verbatim(tmp_path):
    """The README's API blocks run as written (the sweep block's Dask cluster aside)."""
    code = "\n".join(["import casshell", "import warnings",
                      "warnings.simplefilter('ignore', casshell.CasshellWarning)"]
                     + [b for b in _readme_python_blocks() if "casshell.sweep(" not in b])
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                       text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
