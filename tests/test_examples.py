"""The examples run as scripts (quick settings) and give sensible numbers."""
import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_custom_scene_example(capsys):
    runpy.run_path(str(EXAMPLES / "custom_scene.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert out.count("converged=True") == 2
