"""The small figures of a notebook's rich display (:mod:`casshell.display`): the shape
of a Solution, the (k, d) diagram of a Branch, d against the energy of the equilibria
found by deflation, the spectra of the modes of a Stability.  Registered when
:mod:`casshell.viz` is imported; each draws on a Figure of its own (no pyplot state,
so nothing is shown twice) and returns PNG bytes.  They compute nothing: what is drawn
is what the result holds."""
from __future__ import annotations

import io

import numpy as np

from .. import display
from .branches import bifurcation_diagram
from .shapes import _draw_shape

__all__ = ["solution_png", "branch_png", "equilibria_png", "stability_png", "DPI"]

DPI = 80


def _figure(figsize):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots()


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return buf.getvalue()


def solution_png(sol) -> bytes:
    fig, ax = _figure((4.2, 4.2))
    _draw_shape(ax, [sol])
    ax.set_title(f"{sol.model.name}: d = {sol.d:.4g}, E = {sol.energy:.6g}", fontsize="small")
    return _png(fig)


def branch_png(br) -> bytes:
    fig, ax = _figure((6.0, 3.8))
    bifurcation_diagram([br], ax=ax)
    return _png(fig)


def equilibria_png(eqs) -> bytes:
    fig, ax = _figure((5.0, 3.6))
    for e in eqs.equilibria:
        stable = e.n_negative == 0
        ax.errorbar(e.energy, e.d, xerr=_bar(e.error.energy), yerr=_bar(e.error.d),
                    marker="o", ms=7, ls="none", color="#1f4e99",
                    mfc="#1f4e99" if stable else "white", mec="#1f4e99", capsize=2)
        if e.lowest:
            ax.annotate("lowest", (e.energy, e.d), xytext=(6, 4), textcoords="offset points",
                        fontsize="x-small")
    ax.set_xlabel("energy $E$")
    ax.set_ylabel("posterior displacement $d$")
    ax.set_title(f"{len(eqs.equilibria)} equilibria (filled: stable, open: unstable)",
                 fontsize="small")
    ax.grid(True, color="0.92", lw=0.6)
    return _png(fig)


def stability_png(st) -> bytes:
    fig, ax = _figure((5.0, 3.6))
    for sp in st.modes:
        ev = np.asarray(sp.eigenvalues, float)
        ax.plot(np.full(ev.shape, sp.m), ev, ls="none", marker="_", ms=14, mew=1.6,
                color="0.35")
        neg = ev[ev < 0]
        ax.plot(np.full(neg.shape, sp.m), neg, ls="none", marker="_", ms=14, mew=2.2,
                color="crimson")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ev = np.concatenate([np.asarray(sp.eigenvalues, float) for sp in st.modes] or [[1.0]])
    tiny = float(np.min(np.abs(ev[ev != 0]))) if np.any(ev != 0) else 1.0
    if np.any(ev < 0):
        ax.set_yscale("symlog", linthresh=tiny)
    else:
        ax.set_yscale("log")
    ax.set_xticks([sp.m for sp in st.modes])
    ax.set_xlabel("azimuthal mode $m$")
    ax.set_ylabel("smallest eigenvalues (red: negative)")
    ax.set_title("stable" if st.stable else f"unstable: critical m = {st.critical_m}",
                 fontsize="small")
    ax.grid(True, color="0.92", lw=0.6)
    return _png(fig)


def _bar(err):
    return None if err is None or not np.isfinite(err) else err


for _kind, _render in (("solution", solution_png), ("branch", branch_png),
                       ("equilibria", equilibria_png), ("stability", stability_png)):
    display.register(_kind, _render)
