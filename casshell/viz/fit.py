"""Fits to measured shapes: the target, the fitted midlines, the residuals."""
from __future__ import annotations

import numpy as np

from .branches import save

__all__ = ["fit_figure"]

_COLOURS = {"classical": "tab:blue", "large-bending": "tab:red"}


def fit_figure(fits, path=None):
    """The target points with each fit's best midline (one per model: ``fits`` are
    :class:`~casshell.FitResult` of one target, or a :class:`~casshell.FitComparison`),
    and the residual of each point (its signed distance from the midline, weighted)
    against the undeformed arclength s of its foot point.  Returns the Figure (saved to
    ``path`` if given)."""
    import matplotlib.pyplot as plt

    fits = list(getattr(fits, "fits", fits))
    fig, (a, b) = plt.subplots(1, 2, figsize=(11.5, 5.0), gridspec_kw={"width_ratios": [1.0, 1.3]})
    tg = fits[0].target
    a.plot(tg["r"], tg["z"], "o", ms=3.5, color="0.25", label=f"target ({len(tg['r'])} points)",
           zorder=3)
    for i, f in enumerate(fits):
        o = f.best
        colour = _COLOURS.get(f.model.name, f"C{i}")
        vals = ", ".join(f"{k} = {v:.4g}" for k, v in o.values.items())
        a.plot(o.curve["r"], o.curve["z"], "-", color=colour, lw=1.5,
               label=f"{f.model.name}: {vals}")
        w = np.asarray(tg["weight"]) if tg.get("weighted") else np.ones(len(tg["r"]))
        order = np.argsort(o.curve["s"])
        b.plot(np.asarray(o.curve["s"])[order], (w * np.asarray(o.curve["distance"]))[order],
               ".-", ms=3, lw=0.8, color=colour,
               label=f"{f.model.name}: rms {o.rms:.3g}, AIC {o.aic:.1f}")
    a.set_aspect("equal")
    a.set_xlabel("r (undeformed radii)")
    a.set_ylabel("z (undeformed radii)")
    a.legend(fontsize="x-small", loc="best")
    a.set_title("target and fitted midlines", fontsize="small")
    b.axhline(0.0, color="0.6", lw=0.8)
    b.set_xlabel("undeformed arclength s of the foot point")
    b.set_ylabel("residual (signed distance" + (", weighted)" if tg.get("weighted") else ")"))
    b.legend(fontsize="x-small", loc="best")
    b.grid(True, color="0.92", lw=0.6)
    b.set_title("residuals along the midline", fontsize="small")
    fig.tight_layout()
    if path is not None:
        save(fig, path)
    return fig
