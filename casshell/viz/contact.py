"""The (k, d) diagrams with and without contact, side by side per model."""
from __future__ import annotations

import numpy as np

from .branches import _colours, bifurcation_diagram
from .shapes import _draw_shape, _pair_legend

__all__ = ["contact_diagram", "contact_figure", "contact_zone_spacing"]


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



def contact_zone_spacing(sol) -> float:
    """The largest spacing in s of a solution's mesh over its contact zone (the nodes
    that carry a force, and one beyond either end; NaN without any): where it is above
    ``pressure_width`` the smoothed pressure keeps each force on its node."""
    s = np.asarray(sol.s)
    on = np.flatnonzero(np.asarray(sol.contact.get("nodal_pressure", sol.contact["pressure"])) > 0)
    if not len(on):
        return float("nan")
    return float(np.max(np.diff(s[max(on[0] - 1, 0):on[-1] + 2])))


def contact_figure(sol):
    """A solution with contact: its shape (the meridional section with the shell's
    thickness) with the nodes in contact marked by their ring force, and the contact
    pressure against the undeformed arclength s over the contact zone (the smoothed
    pressure as a line, each node's ring force over its area as markers).  Returns the
    Figure."""
    import matplotlib.pyplot as plt

    if getattr(sol, "contact", None) is None:
        raise ValueError("the solution has no contact data: solve it with contact=True")
    fig, (a, b) = plt.subplots(1, 2, figsize=(11.5, 5.0),
                               gridspec_kw={"width_ratios": [1.0, 1.2]})
    handles = _draw_shape(a, [sol])
    pr = np.asarray(sol.contact["pressure"], dtype=float)
    nodal = np.asarray(sol.contact.get("nodal_pressure", pr), dtype=float)
    width = sol.contact.get("pressure_width")
    on = nodal > 0
    if np.any(on):
        size = 12 + 60 * nodal[on] / nodal[on].max()
        for sgn in (1, -1):
            dots = a.scatter(sgn * np.asarray(sol.rt)[on], np.asarray(sol.zt)[on], s=size,
                             color="crimson", zorder=8, edgecolor="white", lw=0.4)
        handles.append((dots, "nodes in contact (size: their ring force)"))
    _pair_legend(a, handles, outside=False)
    a.set_title(f"{sol.model.name}: {sol.contact['in_contact']} node(s) in contact",
                fontsize="small")
    s = np.asarray(sol.s)
    zone = np.flatnonzero(pr > 1e-3 * max(float(pr.max(initial=0.0)), 1e-300))
    if width is not None:
        b.plot(s, pr, color="crimson", lw=1.6,
               label=f"contact pressure, smoothed over {width:g} in s (converges with n)")
    b.plot(s[on], nodal[on], ls="none", marker="o", ms=3.5, mfc="none", color="0.35",
           label="each node's ring force over its area (does not converge node by node)")
    if len(zone):
        pad = width or 0.0
        b.set_xlim(s[zone[0]] - pad, s[zone[-1]] + pad)
        spacing = contact_zone_spacing(sol)
        if width is not None and spacing > width:
            b.text(0.98, 0.97, f"mesh spacing {spacing:.3g} > width {width:g}:\nthe forces stay "
                   "on their nodes (a finer mesh resolves the profile)", ha="right", va="top",
                   transform=b.transAxes, fontsize="x-small", color="0.3")
    b.legend(fontsize="x-small", loc="upper left")
    b.set_xlabel("undeformed arclength $s$")
    b.set_ylabel("contact pressure $p$ (per unit deformed area, $C = 1$)")
    b.grid(True, color="0.92", lw=0.6)
    b.set_title(f"total ring force {sol.contact['force']:.4g}; min gap {sol.min_gap:.2e}",
                fontsize="small")
    fig.tight_layout()
    return fig
