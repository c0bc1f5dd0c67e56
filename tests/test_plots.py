"""Plots: the (k, d) bifurcation diagram and the energy diagram of traced Volvox branches."""
import subprocess
import sys

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from casshell.viz import branches as plots  # noqa: E402
from casshell.continuation.branch import Maxwell  # noqa: E402
from casshell.continuation.trace import trace  # noqa: E402

CONSTRICTION = 2 * 0.8**2 / 0.15  # k where |eta| = 1 at the posterior end of the bend region


@pytest.fixture(scope="module")
def branches(s_curve):
    kw = dict(n=200, progress=False, contact=False)
    return {
        "classical-0.7": s_curve,
        "lb-0.5": trace("volvox", "large-bending", "k", 0.0, 12.0, params={"w": 0.5}, **kw),
        "lb-0.3": trace("volvox", "large-bending", "k", 0.0, 12.0, params={"w": 0.3}, **kw),
    }


def _maxwell(br):
    """A Maxwell point of an S-shaped branch: where its two stable pieces have equal energy."""
    e = plots._monotone_pieces(plots._vertices(br, "energy"))
    d = plots._monotone_pieces(plots._vertices(br, "d"))
    lo, up = e[0], e[-1]
    x = np.linspace(max(lo[0][0], up[0][0]), min(lo[0][-1], up[0][-1]), 4001)
    i = int(np.argmin(np.abs(np.interp(x, *lo) - np.interp(x, *up))))
    k = float(x[i])
    return Maxwell(k, float(np.interp(k, *lo)), float(np.interp(k, *d[0])),
                   float(np.interp(k, *d[-1])))


def _dashed(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_linestyle() == "--"]


def _check_png(path):
    assert path.exists() and path.suffix == ".png"
    assert path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_classical_s_curve_png_with_folds_and_maxwell(branches, tmp_path):
    br = branches["classical-0.7"]
    assert len(br.folds) == 2
    mw = _maxwell(br)
    fig = plots.bifurcation_diagram([br], maxwell=[mw])
    ax = fig.axes[0]
    assert "kappa" in ax.get_xlabel() and "displacement" in ax.get_ylabel()
    # one fold marker per fold, placed at the folds
    markers = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert len(markers) == 1
    np.testing.assert_allclose(markers[0].get_xdata(), [f.value for f in br.folds])
    # the Maxwell jump: a vertical dotted segment from d_from to d_to
    dotted = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    assert len(dotted) == 1
    np.testing.assert_allclose(dotted[0].get_xdata(), [mw.value] * 2)
    np.testing.assert_allclose(sorted(dotted[0].get_ydata()), sorted([mw.d_from, mw.d_to]))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "w = 0.7" in labels and "stable" in labels and "unstable" in labels
    _check_png(plots.save(fig, tmp_path / "sub" / "classical_w07.png"))
    assert not plt.fignum_exists(fig.number)  # save closes the figure


def test_large_bending_png_with_constriction_line(branches, tmp_path):
    br = branches["lb-0.5"]
    assert br.points[-1].value < CONSTRICTION
    fig = plots.bifurcation_diagram([br], constriction=CONSTRICTION)
    ax = fig.axes[0]
    vlines = [ln for ln in ax.get_lines()
              if np.allclose(ln.get_xdata(), CONSTRICTION) and len(ln.get_xdata()) == 2]
    assert len(vlines) == 1
    assert any("|\\eta| = 1" in t.get_text() for t in ax.texts)
    assert ax.get_xlim()[1] > CONSTRICTION  # the line is inside the frame
    _check_png(plots.save(fig, tmp_path / "lb_w05.png"))


def test_energy_diagram_relative_to_lowest(branches, tmp_path):
    br = branches["classical-0.7"]
    mw = _maxwell(br)
    fig = plots.energy_diagram([br], maxwell=[mw], relative_to="lowest")
    ax = fig.axes[0]
    ys = np.concatenate([ln.get_ydata() for ln in ax.get_lines()
                         if ln.get_linestyle() in ("-", "--")])
    span = ys.max()
    assert span > 0
    assert ys.min() > -1e-9 * max(1.0, span)  # nothing below the lowest equilibrium
    # the swallowtail: the unstable middle part lies above zero, the lowest is 0
    assert max(ln.get_ydata().min() for ln in _dashed(fig)) > 0
    assert np.isclose(np.min(np.abs(ys)), 0.0, atol=1e-12)
    # zoomed to where equilibria coexist
    lo, hi = sorted(f.value for f in br.folds)
    x0, x1 = ax.get_xlim()
    assert x0 < lo and x1 > hi and x1 - x0 < 0.5 * (br.points[-1].value - br.points[0].value)
    _check_png(plots.save(fig, tmp_path / "energy_rel.png"))
    # absolute energies too
    fig = plots.energy_diagram([br], maxwell=[mw])
    assert "energy" in fig.axes[0].get_ylabel()
    _check_png(plots.save(fig, tmp_path / "energy_abs.png"))
    with pytest.raises(ValueError):
        plots.energy_diagram([br], relative_to="highest")


def test_stable_solid_unstable_dashed(branches):
    s_curve = plots.bifurcation_diagram([branches["classical-0.7"]])
    assert len(_dashed(s_curve)) > 0
    single = plots.bifurcation_diagram([branches["lb-0.3"]])
    assert not branches["lb-0.3"].folds and len(_dashed(single)) == 0
    plt.close(s_curve)
    plt.close(single)


def test_runs_share_endpoints_no_gap(branches):
    br = branches["classical-0.7"]
    runs = plots._styled_runs(plots._vertices(br, "d"))
    assert [c for c, _, _ in runs] == [1, 0, 1]  # stable, unstable middle, stable
    for (_, x0, y0), (_, x1, y1) in zip(runs[:-1], runs[1:]):
        assert (x0[-1], y0[-1]) == (x1[0], y1[0])
    # the style changes exactly at the folds
    np.testing.assert_allclose([r[1][-1] for r in runs[:-1]], [f.value for f in br.folds])
    # a change of stability away from a fold is split at the middle of the edge
    v = [(0.0, 0.0, 1), (1.0, 1.0, 0), (2.0, 2.0, 0)]
    (c1, xa, _), (c2, xb, _) = plots._styled_runs(v)
    assert (c1, c2) == (1, 0) and xa[-1] == xb[0] == 0.5


def test_mixed_models_highlight_and_given_axes(branches):
    fig, (ax1, ax2) = plt.subplots(1, 2)
    bs = list(branches.values())
    out = plots.bifurcation_diagram(bs, ax=ax1, highlight=0.5, constriction=CONSTRICTION)
    assert out is fig
    widths = {}
    for ln in ax1.get_lines():
        if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 2:
            widths.setdefault(round(ln.get_color()[0], 6), set()).add(ln.get_linewidth())
    assert max(max(w) for w in widths.values()) >= 2 * min(min(w) for w in widths.values())
    labels = [t.get_text() for t in ax1.get_legend().get_texts()]
    assert "w = 0.5 (thick)" in labels and any("classical" in t for t in labels)
    assert plots.energy_diagram(bs, ax=ax2, relative_to="lowest") is fig
    plt.close(fig)


def test_import_does_not_import_matplotlib():
    out = subprocess.run([sys.executable, "-c",
                          "import casshell.viz, sys; print('matplotlib' in sys.modules)"],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _line_colour(fig, w):
    """The colour of the legend entry of width w."""
    ax = fig.axes[0]
    for h in ax.get_legend().legend_handles:
        if h.get_label().startswith(f"w = {w:g}"):
            return tuple(h.get_color())
    raise AssertionError(f"no legend entry for w = {w:g}")


def test_a_width_has_one_colour_in_every_figure(branches):
    """w = 0.7 in a figure of all widths and in one of a subset: the same colour."""
    every = [branches["classical-0.7"], branches["lb-0.5"], branches["lb-0.3"]]
    a = plots.bifurcation_diagram(every)
    b = plots.energy_diagram([branches["classical-0.7"]])
    c = plots.bifurcation_diagram([branches["lb-0.5"], branches["classical-0.7"]])
    assert _line_colour(a, 0.7) == _line_colour(b, 0.7) == _line_colour(c, 0.7)
    assert _line_colour(a, 0.5) == _line_colour(c, 0.5) != _line_colour(a, 0.7)
    plt.close("all")
