"""The (k, d) branches marked by their stability against non-axisymmetric modes m."""
from __future__ import annotations

import numpy as np

__all__ = ["modes_diagram"]


def modes_diagram(studies, ax=None):
    """One panel per model: each branch's (k, d) curve, solid where every mode examined is
    stable, dashed where it is axisymmetrically unstable, with red crosses where it is
    axisymmetrically stable but unstable to some m >= 1, grey circles where the modes
    were not examined.  ``studies``:
    [(model, w, BranchStability), ...]."""
    import matplotlib.pyplot as plt

    models = list(dict.fromkeys(m for m, _, _ in studies))
    if ax is None:
        fig, axes = plt.subplots(1, len(models), figsize=(6.2 * len(models), 4.4), squeeze=False)
        axes = axes[0]
    else:
        fig, axes = ax.figure, [ax]
    import matplotlib

    widths = sorted({w for _, w, _ in studies})
    cm = matplotlib.colormaps["viridis"]
    colours = {w: cm(0.85 * i / max(1, len(widths) - 1)) for i, w in enumerate(widths)}
    for axi, model in zip(axes, models):
        for m, w, res in studies:
            if m != model:
                continue
            k = np.array([r["value"] for r in res.points])
            d = np.array([r["d"] for r in res.points])
            axi_neg = np.array([r["n_negative"] for r in res.points])
            other = np.array([r["negative"] is not None and any(
                c > 0 for mm, c in r["negative"].items() if int(mm) >= 1) for r in res.points])
            skipped = np.array([r["negative"] is None for r in res.points])
            c = colours[w]
            axi.plot(k, d, "-", color=c, lw=0.6, alpha=0.5)  # the whole branch, thin
            stable = np.where(axi_neg == 0, d, np.nan)
            unstable = np.where(axi_neg != 0, d, np.nan)
            axi.plot(k, stable, "-", color=c, lw=1.8, label=f"w = {w:g}")
            axi.plot(k, unstable, "--", color=c, lw=1.8)
            bad = other & (axi_neg == 0)
            if bad.any():
                axi.plot(k[bad], d[bad], "x", color="red", ms=6)
            if skipped.any():  # the modes' discretisation has no equilibrium nearby
                axi.plot(k[skipped], d[skipped], "o", mfc="none", color="0.5", ms=4)
        axi.set_xlabel("k")
        axi.set_ylabel("d")
        axi.set_title(f"{model} (dashed: axisymmetrically unstable; x: unstable to m >= 1)",
                      fontsize=10)
        axi.legend(fontsize=8)
    fig.tight_layout()
    return fig
