"""The examples run as scripts (quick settings) and give sensible numbers."""
import importlib.util
import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_custom_scene_example(capsys):
    runpy.run_path(str(EXAMPLES / "custom_scene.py"), run_name="__main__")
    out = capsys.readouterr().out
    # repr(Solution) shows the status, "<solver>: converged[ at the rounding floor]"
    assert out.count(": converged") == 2 and "not converged" not in out


def test_energy_landscape_example(tmp_path, capsys):
    br = _load("energy_landscape").main(["--quick", "--out", str(tmp_path / "e.png")])
    out = capsys.readouterr().out
    assert len(br.folds) == 2 and "lowest" in out and "Maxwell point" in out
    assert (tmp_path / "e.png").stat().st_size > 10000


def test_compare_models_example(tmp_path, capsys):
    lb, cl = _load("compare_models").main(["--quick", "--out", str(tmp_path / "c.png")])
    assert lb.converged and cl.converged
    assert cl.d_mesh > lb.d_mesh  # the classical model is more invaginated at kb = -8.5, w = 0.5
    assert (tmp_path / "c.png").stat().st_size > 10000
