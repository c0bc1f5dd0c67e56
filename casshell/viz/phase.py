"""Phase diagrams: of a sweep (:func:`plot_phase`), and of fold curves
(:func:`fold_curve_diagram`).

The phase diagram of a sweep: how many equilibria coexist in the plane of a swept
parameter and the traced one (the Volvox (w, k) plane), with the folds that bound the
multistable region and the Maxwell points inside it, every model of the sweep overlaid.

One panel per model (shaded by the number of coexisting equilibria on the sweep's grid),
and a last panel with the fold and Maxwell points of all models together (large-bending
filled, classical open).  Other swept parameters are held at their first value unless
``select`` picks others.
"""
from __future__ import annotations

import json

import numpy as np

from ..errors import InputError
from .branches import save

__all__ = ["plot_phase", "fold_curve_diagram"]

_MARK = {"classical": ("o", "none"), "large-bending": ("o", "full")}


def plot_phase(ds, x: str | None = None, select: dict | None = None, path=None):
    """The phase diagram of the sweep Dataset ``ds`` with the swept parameter ``x``
    (default the first) horizontal and the traced one vertical; saved to ``path`` if
    given.  Returns the Figure."""
    import matplotlib.pyplot as plt

    swept = json.loads(ds.attrs["swept"])
    traced = ds.attrs["traced"]
    x = x or swept[0]
    if x not in swept:
        raise InputError(f"{x!r} is not a swept parameter of this sweep ({swept})")
    sel = {k: (select or {}).get(k, ds[k].values[0]) for k in swept if k != x}
    try:
        sub = ds.sel(sel) if sel else ds
    except KeyError as exc:
        raise InputError(f"select {sel} is not on the sweep's grid: {exc}") from None
    models = [str(m) for m in sub["model"].values]
    fig, axes = plt.subplots(1, len(models) + 1, figsize=(4.2 * (len(models) + 1), 3.8),
                             squeeze=False, constrained_layout=True)
    xs, ks = sub[x].values, sub[traced].values
    top = int(np.nanmax(sub["n_equilibria"].values)) if np.isfinite(
        np.nanmax(sub["n_equilibria"].values)) else 1
    cmap = plt.get_cmap("Blues", max(top, 1) + 1)
    for ax, m in zip(axes[0], models):
        count = sub["n_equilibria"].sel(model=m).transpose(traced, x).values
        im = ax.pcolormesh(_edges(xs), _edges(ks), count, shading="flat", cmap=cmap,
                           vmin=-0.5, vmax=top + 0.5)
        _points(ax, sub.sel(model=m), x, traced, m)
        ax.set_title(f"{m}: coexisting equilibria")
        ax.set_xlabel(x)
        ax.set_ylabel(traced)
        fig.colorbar(im, ax=ax, ticks=range(top + 1), shrink=0.8)
    ax = axes[0][-1]
    for m in models:
        _points(ax, sub.sel(model=m), x, traced, m, label=True)
    ax.set_title("folds and Maxwell points")
    ax.set_xlabel(x)
    ax.set_ylabel(traced)
    ax.set_ylim(ks.min(), ks.max())
    ax.legend(fontsize=7, loc="best")
    if sel:
        fig.suptitle(", ".join(f"{k} = {v:g}" for k, v in sel.items()), fontsize=9)
    if path is not None:
        save(fig, path)
    return fig


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around grid values (midpoints; a single value gets a cell of 5 %)."""
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        h = 0.05 * max(1.0, abs(v[0]))
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _points(ax, sub, x, traced, model, label=False):
    marker, fill = _MARK.get(model, ("s", "full"))
    xs = sub[x].values
    fk = sub[f"fold_{traced}"].transpose(x, "fold").values
    mk = sub[f"maxwell_{traced}"].transpose(x, "maxwell").values
    xf = np.repeat(xs[:, None], fk.shape[1], axis=1)
    xm = np.repeat(xs[:, None], mk.shape[1], axis=1)
    ax.plot(xf.ravel(), fk.ravel(), marker, fillstyle=fill, color="C3", ms=4, ls="none",
            label=f"folds ({model})" if label else None)
    ax.plot(xm.ravel(), mk.ravel(), "x" if fill == "full" else "+", color="k", ms=5,
            ls="none", label=f"Maxwell points ({model})" if label else None)


_CURVE_STYLE = {"classical": dict(color="C0", alpha=0.6, lw=1.2),
                "large-bending": dict(color="C3", lw=1.8)}


def fold_curve_diagram(curves: dict, maxwell: dict | None = None,
                       constriction: tuple[float, str] | None = None,
                       xlim=(0.55, 0.92), ylim=(0, 12), path=None, cusps_in: dict | None = None,
                       contact_starts: dict | None = None):
    """The fold curves (model -> :class:`~casshell.continuation.foldcurve.FoldCurve`)
    in the (param2, param) plane, each piece a line (the second and later dashed), with
    their cusps and error bars, the Maxwell curves (model ->
    :class:`~casshell.continuation.maxwell.MaxwellCurve`, or a list of (param2, param)
    points) and a constriction limit (value, label) as a horizontal line; with
    ``cusps_in`` (model -> :class:`~casshell.continuation.foldcurve.CuspCurve`) a second
    panel of the cusp's param2 over the third parameter; ``contact_starts`` (model ->
    [(param2, param)]) marks where the branches traced with contact first touch.  Saved
    to ``path`` if given.  Returns the Figure."""
    import matplotlib.pyplot as plt

    if cusps_in:
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13.5, 4.8), constrained_layout=True,
                                      gridspec_kw={"width_ratios": [1.6, 1]})
    else:
        fig, ax = plt.subplots(figsize=(9.0, 4.8), constrained_layout=True)
    for model, pts in (contact_starts or {}).items():
        if pts:
            style = _CURVE_STYLE.get(model, dict(color="k", lw=1.2))
            ax.plot(*zip(*pts), ls="none", marker="^", ms=6, color=style["color"],
                    markerfacecolor="white", zorder=6, label=f"contact starts ({model})")
    for model, fc in curves.items():
        style = _CURVE_STYLE.get(model, dict(color="k", lw=1.2))
        for piece in range(fc.pieces):
            ax.plot(fc.column("value2", piece), fc.column("value", piece), **style,
                    ls="-" if piece == 0 else "--",
                    label=(f"folds ({model})" if piece == 0 else
                           f"folds ({model}), another piece" if piece == 1 else None))
        if fc.cusp is not None:
            c = fc.cusp
            ax.errorbar([c.value2], [c.value], xerr=[c.error.get("value2") or 0],
                        yerr=[c.error.get("value") or 0], fmt="o", ms=6, color=style["color"],
                        label=f"cusp ({model}): {fc.param2} = {c.value2:.5f}")
        mw = (maxwell or {}).get(model)
        if mw is not None and hasattr(mw, "points"):
            if mw.points:
                ax.plot(mw.column("value2"), mw.column("value"), ":", color=style["color"],
                        lw=1.6, label=f"Maxwell curve ({model})")
        elif mw:
            ax.plot(*zip(*mw), "x", color=style["color"], ms=7,
                    label=f"Maxwell points ({model})")
    if constriction is not None:
        ax.axhline(constriction[0], color="0.4", ls=":", lw=1, label=constriction[1])
    fc = next(iter(curves.values()))
    ax.set_xlabel(r"bend-region width $w$" if fc.param2 == "w" else fc.param2)
    ax.set_ylabel(r"$k = -\kappa_\mathrm{b}$" if fc.param == "k" else fc.param)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              frameon=False)  # (outside: inside it covered the curves)
    ax.set_title("bistable region: between the fold curves of each model")
    if cusps_in:
        for model, cc in cusps_in.items():
            style = _CURVE_STYLE.get(model, dict(color="k", lw=1.2))
            v = np.array(cc.values, dtype=float)
            w = cc.column("value2")
            err = np.array([np.nan if c is None else (c.error.get("value2") or 0.0)
                            for c in cc.cusps])
            ok = np.isfinite(w)
            ax2.errorbar(v[ok], w[ok], yerr=err[ok], fmt="o-", ms=4, color=style["color"],
                         lw=style.get("lw", 1.2), label=f"cusp ({model})")
        ax2.set_xlabel(f"thickness {cc.param3}" if cc.param3 == "t" else cc.param3)
        ax2.set_ylabel(f"critical {cc.param2} (the cusp)")
        ax2.legend(fontsize=7, loc="lower right")
        ax2.set_title("critical width against the third parameter")
    if path is not None:
        save(fig, path)
    return fig
