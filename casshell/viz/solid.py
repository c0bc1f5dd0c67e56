"""Figures of the 3D check of the shell theories (docs/model.md, section 7f)."""
from __future__ import annotations

from ..solid.api import BIOT_STRETCH, CREASE_STRETCH

__all__ = ["shell_errors_figure"]

_MARK = {"classical": "o", "large-bending": "s"}
_BAR = {"d_error": "d_bar", "energy_error_rel": "energy_bar_rel"}  # each error's error bar


def _with_bars(ax, x, rows, model, key, bar, label):
    """|error| against x with its error bar (the shell's and the 3D body's bars added;
    the lower end kept above zero on the log scale)."""
    import numpy as np

    y = np.array([abs(r[model][key]) for r in rows])
    e = np.array([r[model].get(bar, np.nan) for r in rows], dtype=float)
    e = np.where(np.isfinite(e), e, 0.0)
    ax.errorbar(x, y, yerr=[np.minimum(e, 0.9 * y), e], fmt=_MARK[model] + "-", capsize=3,
                label=label)


def shell_errors_figure(eta_rows, thickness, along_k):
    """Six panels.  Top: each theory's |d(shell) - d(3D)| against t at fixed eta
    (``thickness``: {w: rows}) and against max|eta| (``eta_rows``), and the (k, d)
    curves of 3D and both theories (``along_k``: [{"w", "traces", "shells"}]) with the
    discrete 3D onset (x) and the creasing stretch (v).  Bottom: the same for
    |E(shell) - E(3D)| / E(3D), and the smallest stretch along a face against k with the
    creasing threshold.  The rows as written by benchmarks/solid3d.py and casshell
    reproduce."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 3, figsize=(15, 8.2))
    for row, (key, label) in enumerate((("d_error", "|d(shell) - d(3D)|"),
                                        ("energy_error_rel", "|E(shell) - E(3D)| / E(3D)"))):
        bar = _BAR[key]
        for w, rows in thickness.items():
            ts = [r["t"] for r in rows]
            for m in _MARK:
                _with_bars(ax[row, 0], ts, rows, m, key, bar, f"{m}, w = {w}")
        ax[row, 0].set_xscale("log")
        ax[row, 0].set_yscale("log")
        ax[row, 0].set_xlabel("t (eta fixed: k t = 0.3)")
        ax[row, 0].set_ylabel(label)
        ax[row, 0].legend(fontsize=7)
        for m in _MARK:
            _with_bars(ax[row, 1], [r["max_abs_eta"] for r in eta_rows], eta_rows, m, key, bar, m)
        ax[row, 1].set_yscale("log")
        ax[row, 1].set_xlabel("max |eta| (t = 0.15, w = 0.2)")
        ax[row, 1].set_ylabel(label)
        ax[row, 1].legend(fontsize=7)
    ax[0, 0].set_title("error against the thickness")
    ax[0, 1].set_title("error against eta")
    colours = ("C0", "C1", "C2", "C3")
    for block, col in zip(along_k, colours):
        w = block["w"]
        for m, ls in (("classical", ":"), ("large-bending", "--")):
            ax[0, 2].plot(block["shells"][m]["k"], block["shells"][m]["d"], ls, color=col, lw=1)
        tr = block["traces"][-1]
        ks = [p["value"] for p in tr["points"]]
        ax[0, 2].plot(ks, [p["d"] for p in tr["points"]], "-", color=col, lw=2,
                      label=f"3D, w = {w} ({tr['ns']} x {tr['nz']})")
        ax[1, 2].plot(ks, [p["face_stretch"] for p in tr["points"]], "-", color=col,
                      label=f"w = {w}")
        for key, mk in (("crease", "v"), ("onset", "x")):
            if tr[key]:
                ax[0, 2].plot(tr[key]["value"], tr[key]["d"], mk, color=col, ms=9)
    d3 = [p["d"] for b in along_k for p in b["traces"][-1]["points"]]
    k3 = [p["value"] for b in along_k for p in b["traces"][-1]["points"]]
    if d3:  # (zoomed on the 3D states: the shells' S-curves reach d = 2)
        ax[0, 2].set_ylim(min(d3) - 0.03, max(d3) + 0.12)
        ax[0, 2].set_xlim(0, max(k3) + 1.0)
    ax[0, 2].set_xlabel("k = -kb")
    ax[0, 2].set_ylabel("d")
    ax[0, 2].set_title("(k, d): 3D (solid), classical (dotted), large-bending (dashed);\n"
                       "x: the discrete 3D inertia turns negative, v: creasing stretch", fontsize=9)
    ax[0, 2].legend(fontsize=7)
    for value, name in ((CREASE_STRETCH, "creasing"), (BIOT_STRETCH, "Biot")):
        ax[1, 2].axhline(value, color="grey", ls="--", lw=0.8)
        ax[1, 2].text(ax[1, 2].get_xlim()[0], value, f" {name} {value:g}", fontsize=7,
                      va="bottom", color="grey")
    ax[1, 2].set_xlabel("k = -kb")
    ax[1, 2].set_ylabel("smallest stretch along a face (3D)")
    ax[1, 2].legend(fontsize=7)
    fig.tight_layout()
    return fig
