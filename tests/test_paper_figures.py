"""Paper figures: coefficient functions (Fig. 3), shapes and strain profiles (Fig. 5a-f)."""
import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
from matplotlib.patches import Polygon, Rectangle  # noqa: E402

import casshell  # noqa: E402
from casshell import viz as plots  # noqa: E402
from casshell.problem.scenes import volvox  # noqa: E402

MODELS = ("large-bending", "classical")


@pytest.fixture(scope="module")
def early():
    """Fig. 5a-c: kb = -2, w = 0.2, both models."""
    return [casshell.solve("volvox", m,
                           params={"kb": -2.0, "w": 0.2}, contact=False) for m in MODELS]


@pytest.fixture(scope="module")
def late():
    """Fig. 5d-f: kb = -8.5, w = 0.5 (near the constriction limit), both models."""
    return [casshell.solve("volvox", m,
                           params={"kb": -8.5, "w": 0.5}, contact=False) for m in MODELS]


def _check_png(path):
    assert path.exists() and path.suffix == ".png"
    assert path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _line(ax, gid):
    found = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(found) == 1, gid
    return found[0]


def test_coefficient_figure(tmp_path):
    fig = plots.coefficient_figure()
    main = [ax for ax in fig.axes if ax.get_xlabel() == r"$\eta$" and ax.get_legend()]
    assert len(main) == 3
    a = main[0]
    assert "alpha" in a.get_ylabel()
    # (a): abar_ss / abar_ss is identically 1, a_phiphi / abar_ss is 1 at eta = 0
    x, y = _line(a, "coefficient:abar_ss").get_data()
    assert len(x) == 2001 and x[0] == -0.999 and x[-1] == 0.999
    assert np.all(y == 1.0)
    x, y = _line(a, "coefficient:a_phiphi").get_data()
    i = int(np.argmin(np.abs(x)))
    assert abs(x[i]) < 1e-12 and y[i] == pytest.approx(1.0, abs=1e-12)
    x, y = _line(a, "coefficient:abar_sphi").get_data()
    np.testing.assert_allclose(y, 0.5, rtol=1e-12)
    # four coupling and three bending lines, each labelled
    assert len([ln for ln in main[1].get_lines() if ln.get_gid()]) == 4
    assert len([ln for ln in main[2].get_lines() if ln.get_gid()]) == 3
    # the inset: unscaled abar_ss on a log scale, diverging towards |eta| = 1
    inset = [ax for ax in a.child_axes if ax.get_yscale() == "log"]
    assert len(inset) == 1
    yi = inset[0].get_lines()[0].get_ydata()
    assert yi.min() == pytest.approx(4.0) and yi.max() > 1e5
    _check_png(plots.save(fig, tmp_path / "x.png"))


def test_shape_figure_thickness_is_h0(early, tmp_path):
    fig = plots.shape_figure(early, title="kb = -2, w = 0.2")
    ax = fig.axes[0]
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "$r/R$" and ax.get_ylabel() == "$z/R$"
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "large-bending model" in texts and "classical model" in texts
    # midlines: large-bending solid, classical dashed, drawn as full cross-sections
    sol = early[0]
    mid = _line(ax, "midline:large-bending")
    assert mid.get_linestyle() == "-"
    assert _line(ax, "midline:classical").get_linestyle() == "--"
    xm, ym = mid.get_data()
    assert len(xm) == 2 * len(sol.s) and xm.min() < -0.9 and xm.max() > 0.9
    # the shaded polygon (upper surface, then reversed lower surface): its width at a
    # node near the equator is h0 = t / (f0s f0phi)
    N = len(sol.s)
    poly = [p for p in ax.patches if isinstance(p, Polygon)
            and p.get_gid() == "thickness:large-bending:right"]
    assert len(poly) == 1
    xy = poly[0].get_xy()
    upper, lower = xy[:N], xy[N:2 * N][::-1]
    j = int(np.argmin(np.abs(sol.s - np.pi / 2)))
    g = volvox.evaluate(sol.s, sol.params)
    h0 = sol.params["t"] / (g["f0s"][j] * g["f0phi"][j])
    assert np.hypot(*(upper[j] - lower[j])) == pytest.approx(h0, abs=1e-12)
    # ... and the midline is halfway between them
    np.testing.assert_allclose(0.5 * (upper[j] + lower[j]), [sol.rt[j], sol.zt[j]],
                               atol=1e-12)
    # the mirror half exists too
    assert any(p.get_gid() == "thickness:large-bending:left" for p in ax.patches)
    _check_png(plots.save(fig, tmp_path / "x.png"))


@pytest.mark.parametrize("quantity", ["es", "Ks"])
def test_profile_figure_bend_region(late, quantity, tmp_path):
    fig = plots.profile_figure(late, quantity)
    ax = fig.axes[0]
    assert (quantity == "es") == ("meridional strain" in ax.get_ylabel())
    assert {"es": "$e_s$", "Ks": "$K_s$"}[quantity] in ax.get_ylabel()
    lb = _line(ax, f"{quantity}:large-bending")
    cl = _line(ax, f"{quantity}:classical")
    assert lb.get_linestyle() == "-" and cl.get_linestyle() == "--"
    np.testing.assert_array_equal(lb.get_xdata(), late[0].sm)
    np.testing.assert_array_equal(lb.get_ydata(), getattr(late[0], quantity))
    s0, w = late[0].params["s0"], late[0].params["w"]
    region = r"bend region $s_0 - w < s < s_0$"  # the Volvox scene's region
    spans = [p for p in ax.patches if p.get_gid() == f"region:{region}"]
    assert len(spans) == 1
    p = spans[0]
    if isinstance(p, Rectangle):
        x0, x1 = p.get_x(), p.get_x() + p.get_width()
    else:  # matplotlib < 3.9 returns a Polygon
        x0, x1 = p.get_xy()[:, 0].min(), p.get_xy()[:, 0].max()
    assert (x0, x1) == pytest.approx((s0 - w, s0), abs=1e-14)
    _check_png(plots.save(fig, tmp_path / "x.png"))


def test_figure5_grid(early, late, tmp_path):
    fig = plots.figure5([(None, early), ("late stage", late)])
    axes = fig.axes
    assert len(axes) == 6
    titles = [ax.get_title(loc="left") for ax in axes]
    assert titles[0] == r"(a) $\kappa_\mathrm{b} = -2$, $w = 0.2$"
    assert titles[3] == "(d) late stage"
    assert titles[1].startswith("(b)") and "$e_s$" in titles[1]
    assert titles[5].startswith("(f)") and "$K_s$" in titles[5]
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert texts.count("large-bending model") == 1 and texts.count("classical model") == 1
    assert any("bend region" in t for t in texts)
    _check_png(plots.save(fig, tmp_path / "x.png"))


def test_drawing_into_given_axes(early):
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2)
    assert plots.shape_figure(early[0], ax=a) is fig
    assert plots.profile_figure(early, "Ks", ax=b) is fig
    assert len(fig.axes) == 2
    with pytest.raises(ValueError):
        plots.profile_figure(early, "nonsense", ax=b)
    plt.close(fig)
