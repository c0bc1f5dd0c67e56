"""Progress bars advance while the work runs (not only when it ends)."""
import io

import pytest

import casshell
from casshell import progress as progress_mod
from casshell.progress import Progress


class _Clock:
    """A clock that advances by ``dt`` each time it is read."""

    def __init__(self, dt):
        self.t, self.dt = 1000.0, dt

    def __call__(self):
        self.t += self.dt
        return self.t


def _drive(monkeypatch, dt, count=10):
    monkeypatch.setattr(progress_mod.time, "perf_counter", _Clock(dt))
    out = io.StringIO()
    seen = []
    with Progress("fake loop", 0, count, enabled=True, stream=out) as bar:
        for i in range(1, count + 1):
            bar.update(i, f"point {i} of {count}")
            seen.append(out.getvalue())
    return seen, out.getvalue()


def test_bar_redraws_during_a_slow_loop(monkeypatch):
    # one second between updates: every update is drawn before the loop ends
    seen, final = _drive(monkeypatch, 1.0)
    for i in (1, 5, 9):
        assert f"point {i} of 10" in seen[i - 1]
    assert "done in" in final and "point 10 of 10" in final


def test_bar_throttles_fast_updates(monkeypatch):
    # updates every millisecond: drawn about once per REFRESH seconds, not every time
    seen, final = _drive(monkeypatch, 1e-3, count=400)
    drawn = [i for i in range(1, 401) if f"point {i} of 400" in seen[-1]]
    assert 2 <= len(drawn) < 100
    assert "done in" in final


def test_a_trace_bar_says_which_model_and_parameters(capsys):
    import casshell

    casshell.trace("volvox", "classical", "k", 0.0, 0.3, n=120, params={"w": 0.8}, levels=1,
                   contact=False, progress=True)
    err = capsys.readouterr().err
    assert "trace k (classical, volvox, w = 0.8)" in err and "done in" in err


def test_context_names_what_nested_bars_work_on(monkeypatch):
    from casshell.progress import context

    out = io.StringIO()
    with context("large-bending, w = 0.9"):
        with Progress("modes", 0, 3, enabled=True, stream=out) as bar:
            bar.update(1, "point 1 of 3")
    assert "modes (large-bending, w = 0.9)" in out.getvalue()


def test_a_bar_advances_in_a_notebook(tmp_path):
    """In a notebook executed by nbclient the bar is tqdm's widget, and it advances: the
    cell's output holds the widget, and its updates reach the kernel before the end."""
    nbformat = __import__("pytest").importorskip("nbformat")
    nbclient = __import__("pytest").importorskip("nbclient")
    __import__("pytest").importorskip("ipywidgets")
    code = "\n".join([
        "import time",
        "from casshell.progress import Progress",
        "seen = []",
        "with Progress('fake loop', 0, 5, enabled=None) as bar:",
        "    assert bar.enabled and hasattr(bar._bar, 'container')  # (tqdm's notebook widget)",
        "    for i in range(1, 6):",
        "        bar.update(i, f'point {i} of 5')",
        "        seen.append(bar._bar.n)",
        "        time.sleep(0.12)",
        "print('advanced', seen)",
    ])
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(code)])
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outs = nb.cells[0].outputs
    widgets = [o for o in outs if "application/vnd.jupyter.widget-view+json"
               in o.get("data", {})]
    assert widgets, outs
    text = "".join(o.get("text", "") for o in outs if o.get("output_type") == "stream")
    assert "advanced [200, 400, 600, 800, 1000]" in text


_LONG_CALLS = {  # every long call of the API, on coarse meshes: its progress keyword
    "equilibria": lambda pr: casshell.equilibria("volvox", "classical", n=64, levels=1,
                                                 params={"k": 5.0, "w": 0.8}, max_solves=4,
                                                 progress=pr),
    "fold_curve": lambda pr: casshell.fold_curve("volvox", "classical", n=100, levels=1,
                                                 hi=0.8, others=False, progress=pr),
    "maxwell_curve": lambda pr: casshell.maxwell_curve("volvox", "classical", n=100, levels=1,
                                                       lo=0.7, hi=0.8, progress=pr),
    "cusp_curve": lambda pr: casshell.cusp_curve("volvox", "classical", values=(0.15, 0.16),
                                                 n=100, levels=1, progress=pr),
    "solve3d": lambda pr: casshell.solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=32, nz=2,
                                           progress=pr),
    "deflated_continuation": lambda pr: casshell.deflated_continuation(
        "volvox", "classical", "k", [4.5, 5.0], n=64, params={"w": 0.8}, progress=pr),
    "energy_profile": lambda pr: casshell.energy_profile(
        "volvox", "classical", n=64, params={"w": 0.8, "k": 5.0}, max_points=20, progress=pr),
}


@pytest.mark.parametrize("name", sorted(_LONG_CALLS))
def test_every_long_call_reports_progress(name):
    """Each long call takes ``progress`` (the bar of terminals and notebooks, or a
    callable): a callable is called, the values rising to the end of its work."""
    import warnings

    seen = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", casshell.CasshellWarning)
        _LONG_CALLS[name](lambda value, note: seen.append(value))
    assert seen and seen == sorted(seen), seen
