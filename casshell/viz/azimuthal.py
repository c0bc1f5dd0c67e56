"""The (k, d) branches marked by their stability against non-axisymmetric modes m."""
from __future__ import annotations

import numpy as np

from .branches import width_colour

__all__ = ["modes_diagram"]

K_LABEL = r"$k = -\kappa_\mathrm{b}$ (bend-region curvature)"
D_LABEL = r"posterior displacement $d$ (units of $R$)"


def _runs(k, d, mask):
    """The branch's (k, d) where ``mask`` holds, NaN elsewhere, each run extended by one
    point so that stable and unstable pieces join."""
    grow = mask | np.concatenate([[False], mask[:-1]])
    return np.where(grow, d, np.nan)


def modes_diagram(studies, ax=None):
    """One panel per model: each branch's (k, d) curve at every traced point, solid where
    it is axisymmetrically stable and dashed where not, with red crosses at the examined
    points that are axisymmetrically stable but unstable to some m >= 1 and grey circles
    at the points whose modes could not be examined.  ``studies``:
    [(model, w, BranchStability), ...]."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    models = list(dict.fromkeys(m for m, _, _ in studies))
    if ax is None:
        fig, axes = plt.subplots(1, len(models), figsize=(6.2 * len(models) + 2.4, 4.6),
                                 squeeze=False)
        axes = axes[0]
    else:
        fig, axes = ax.figure, [ax]
    widths = sorted({w for _, w, _ in studies})
    every = set()
    for axi, model in zip(axes, models):
        for m, w, res in studies:
            if m != model:
                continue
            c = width_colour(w)
            pts = getattr(getattr(res, "branch", None), "points", None)
            if pts:  # the whole traced branch, at full resolution
                k = np.array([p.value for p in pts])
                d = np.array([p.d for p in pts])
                neg = np.array([p.n_negative for p in pts])
            else:
                k = np.array([r["value"] for r in res.points])
                d = np.array([r["d"] for r in res.points])
                neg = np.array([r["n_negative"] for r in res.points])
            axi.plot(k, _runs(k, d, neg == 0), "-", color=c, lw=1.8)
            axi.plot(k, _runs(k, d, neg != 0), "--", color=c, lw=1.4)
            ke = np.array([r["value"] for r in res.points])
            de = np.array([r["d"] for r in res.points])
            ne = np.array([r["n_negative"] for r in res.points])
            other = np.array([r["negative"] is not None and any(
                cnt > 0 for mm, cnt in r["negative"].items() if int(mm) >= 1) for r in res.points])
            skipped = np.array([r["negative"] is None for r in res.points])
            bad = other & (ne == 0)
            if bad.any():
                axi.plot(ke[bad], de[bad], "x", color="red", ms=7, mew=1.6, zorder=5)
                every.add("bad")
            if skipped.any():  # the modes' discretisation has no equilibrium nearby
                axi.plot(ke[skipped], de[skipped], "o", mfc="none", color="0.45", ms=5, zorder=4)
                every.add("skipped")
            modes = list(getattr(res, "modes", []))
        axi.set_xlabel(K_LABEL)
        axi.set_ylabel(D_LABEL)
        axi.set_title(f"{model}: modes m = 0 ... {max(modes) if modes else '?'}", fontsize=10)
        axi.grid(True, color="0.92", lw=0.6, zorder=0)
    handles = [Line2D([], [], color=width_colour(w), lw=2.0, label=f"w = {w:g}") for w in widths]
    handles += [Line2D([], [], color="black", lw=1.8, label="axisymmetrically stable"),
                Line2D([], [], color="black", lw=1.4, ls="--",
                       label="axisymmetrically unstable")]
    if "bad" in every:
        handles.append(Line2D([], [], ls="none", marker="x", color="red", ms=7, mew=1.6,
                              label="stable in m = 0, unstable\nto some m >= 1"))
    if "skipped" in every:
        handles.append(Line2D([], [], ls="none", marker="o", mfc="none", color="0.45", ms=5,
                              label="not examined (no equilibrium\nof the modes' mesh nearby)"))
    axes[-1].legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                    borderaxespad=0.0, frameon=False)
    fig.tight_layout()
    return fig
