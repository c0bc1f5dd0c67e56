"""The energy landscape at fixed parameters: E along d and the equilibria on it."""
from __future__ import annotations

import numpy as np

__all__ = ["landscape_figure"]


def landscape_figure(profile, ax=None):
    """E - E_lowest against d along the curves of an
    :class:`~casshell.continuation.profile.EnergyProfile` (the stationary points of E at
    prescribed d), with the equilibria deflation found (filled: stable, open: unstable)
    and the barriers from each minimum to the saddle.  Returns the Figure."""
    import matplotlib.pyplot as plt

    fig, ax = (plt.subplots(figsize=(6.4, 4.4)) if ax is None else (ax.figure, ax))
    eqs = list(profile.equilibria)
    ref = min(e.energy_mesh for e in eqs)
    for i, c in enumerate(profile.curves):
        ax.plot(c["d"], np.asarray(c["energy"]) - ref, color="C0", lw=1.3,
                label="E at prescribed d (stationary)" if i == 0 else None)
    for e in eqs:
        ax.plot(e.d_mesh, e.energy_mesh - ref, ls="none", marker="o", ms=7, color="C3",
                mfc="C3" if e.stable else "white", zorder=5)
    for b in profile.equilibria.barriers():
        s = next(e for e in eqs if abs(e.d - b["saddle_d"]) < 1e-12)
        m = next(e for e in eqs if abs(e.d - b["from_d"]) < 1e-12)
        ax.annotate("", xy=(m.d_mesh, s.energy_mesh - ref), xytext=(m.d_mesh, m.energy_mesh - ref),
                    arrowprops=dict(arrowstyle="<->", color="0.4", lw=0.8))
        ax.annotate(f"barrier {b['barrier']:.2e}",  # beside the arrow, clear of the markers
                    xy=(m.d_mesh, 0.5 * (s.energy_mesh + m.energy_mesh) - ref),
                    xytext=(9, 0), textcoords="offset points", fontsize="x-small",
                    color="0.3", va="center", ha="left")
    ax.plot([], [], ls="none", marker="o", color="C3", label="stable equilibrium")
    ax.plot([], [], ls="none", marker="o", color="C3", mfc="white", label="unstable (saddle)")
    p = profile.params
    ax.set_title(f"{profile.model.name}, " + ", ".join(f"{k} = {p[k]:g}" for k in ("k", "w") if k in p)
                 + f", n = {profile.n}", fontsize="small")
    ax.set_xlabel(r"posterior displacement $d$ (units of $R$)")
    ax.set_ylabel(r"$E - E_\mathrm{lowest}$")
    ax.legend(fontsize="x-small")
    fig.tight_layout()
    return fig
