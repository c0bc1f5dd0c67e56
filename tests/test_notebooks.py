"""The tutorial notebooks (docs/notebooks/*.py, jupytext percent format) run on their
coarse meshes in a Jupyter kernel (nbclient) without an error, and draw their figures."""
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "docs" / "notebooks").glob("*.py"))
#: figures each notebook must have drawn
FIGURES = {"first_solve": 2, "branches": 3, "landscape": 1, "shells_vs_3d": 1}


def test_every_notebook_is_checked_here():
    assert {p.stem for p in NOTEBOOKS} == set(FIGURES)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_and_draws_its_figures(path, tmp_path):
    jupytext = pytest.importorskip("jupytext")
    nbclient = pytest.importorskip("nbclient")
    nb = jupytext.read(path)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors, errors
    images = [o for c in nb.cells for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert len(images) >= FIGURES[path.stem], (path.stem, len(images))


def test_a_long_call_shows_a_bar_in_a_notebook_unless_silenced(tmp_path):
    """casshell.trace in a notebook kernel: tqdm's widget among the cell's outputs; with
    progress=False none."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipywidgets")
    call = ('casshell.trace("volvox", "classical", "k", 0.0, 2.0, n=64, levels=1, '
            'contact=False{})')
    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell("import casshell\nbr = " + call.format("")),
        nbformat.v4.new_code_cell("br = " + call.format(", progress=False"))])
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()

    def widgets(cell):
        return [o for o in cell.outputs
                if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
    assert widgets(nb.cells[0]), nb.cells[0].outputs
    assert not widgets(nb.cells[1]), nb.cells[1].outputs
