"""The project's own documents say what the code does."""
import re
import subprocess
import sys
from pathlib import Path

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
