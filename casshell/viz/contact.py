"""The (k, d) diagrams with and without contact, side by side per model."""
from __future__ import annotations

from .branches import _colours, bifurcation_diagram

__all__ = ["contact_diagram"]


def contact_diagram(free, contact, models=("large-bending", "classical")):
    """One panel per model: the branches traced with contact (coloured by w: stable
    solid, unstable dashed, folds circled, the first contact a filled triangle) over
    the contact-free branches of the same widths (grey; the points that pass through
    themselves marked with crosses).  Returns the Figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(models), figsize=(6.2 * len(models), 4.8), sharey=True)
    axes = [axes] if len(models) == 1 else list(axes)
    for ax, model in zip(axes, models):
        cb = [b for b in contact if b.model.name == model]
        widths = {round(float(b.params["w"]), 6) for b in cb}
        fb = [b for b in free if b.model.name == model and round(float(b.params["w"]), 6) in widths]
        for b in fb:
            k = [p.value for p in b.points]
            d = [p.d for p in b.points]
            ax.plot(k, d, color="0.72", lw=1.0, zorder=1)
            bad = [(p.value, p.d) for p in b.points if p.self_intersects or p.interpenetrates]
            if bad:
                ax.plot(*zip(*bad), ls="none", marker="x", ms=3, color="0.6", zorder=1)
        if cb:
            bifurcation_diagram(cb, ax=ax)
            for b, col in zip(cb, _colours(cb)):
                ev = [e for e in (b.contact or {}).get("events", []) if e["kind"] == "contact"]
                if ev:
                    ax.plot(ev[0]["value"], ev[0]["d"], marker="^", color=col, ms=7,
                            zorder=6, ls="none")
        ax.set_title(f"{model}: with contact (colour), without (grey; x: through itself)",
                     fontsize="small")
    fig.tight_layout()
    return fig

