"""Figures of single equilibria: shapes with their thickness, strain profiles, and the
paper's Fig. 3 (coefficient functions) and Fig. 5a-f.

Large-bending solid, classical dashed, as in the paper; the two models also get
different colours, so that the overlapping shaded thicknesses can be told apart.  Any
other model gets a colour of its own.  Scene regions (:attr:`Scene.regions`, e.g. the
bend region of the Volvox scene) are shaded.  matplotlib is imported inside the
functions only; every function draws into ``ax`` when given one and returns the Figure.
"""
from __future__ import annotations

import numpy as np

from ..geometry import deformed_thickness
from ..problem.coefficients import coefficients
from .branches import _axes, save  # noqa: F401  (save re-exported)

__all__ = ["coefficient_figure", "shape_figure", "profile_figure", "figure5", "save"]

_MODEL_STYLE = {
    "large-bending": dict(color="#1f4e99", ls="-"),
    "classical": dict(color="#c0392b", ls="--"),
}
_MODEL_NAME = {"large-bending": "large-bending model", "classical": "classical model"}
_THICKNESS_ALPHA = 0.22
_BEND_COLOUR = "0.88"

#: labels of the Solution's midpoint quantities for ``profile_figure``
_PROFILE_LABEL = {
    "es": r"$e_s$ (meridional strain)",
    "ephi": r"$e_\phi$ (circumferential strain)",
    "Ks": r"$K_s$ (meridional curvature strain)",
    "Kphi": r"$K_\phi$ (circumferential curvature strain)",
    "eta": r"$\eta$ (large-bending parameter)",
    "fs": r"$f_s$ (meridional stretch)",
}
_PROFILE_SHORT = {"es": r"$e_s$", "ephi": r"$e_\phi$", "Ks": r"$K_s$",
                  "Kphi": r"$K_\phi$", "eta": r"$\eta$", "fs": r"$f_s$"}


def _layer(model: str, lw: float) -> tuple[float, float]:
    """(zorder, line width) of a model's lines: the classical (dashed) lines go on top
    of the large-bending (solid) ones and are a little thinner, so that where the two
    models agree both remain visible (the solid line shows between the dashes)."""
    if model == "large-bending":
        return 2.0, lw
    return 3.0, 0.7 * lw


def _pair_legend(ax, pairs, outside=True):
    """``_legend`` for (handle, label) pairs; a handle may be a tuple of artists, which
    are drawn on top of each other (a line over a shaded patch)."""
    if not pairs:
        return
    kw = dict(fontsize="small", handlelength=2.8)
    h, lab = [p[0] for p in pairs], [p[1] for p in pairs]
    if outside:
        ax.legend(h, lab, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                  frameon=False, **kw)
    else:
        ax.legend(h, lab, loc="best", framealpha=0.85, **kw)


def _sol_list(solutions) -> list:
    if hasattr(solutions, "rt"):
        return [solutions]
    return list(solutions)


def _model_order(sols) -> list:
    """Large-bending first (drawn on top is decided by zorder, not by this order)."""
    return sorted(sols, key=lambda s: (s.model.name != "large-bending", s.model.name))


def _model_style(model: str, i: int) -> dict:
    if model in _MODEL_STYLE:
        return dict(_MODEL_STYLE[model])
    return dict(color=f"C{(i + 2) % 10}", ls="-.")


def _model_name(model: str) -> str:
    return _MODEL_NAME.get(model, f"{model} model")


def _surfaces(sol):
    """Midline and the two surfaces midline +- (h0/2) n at the nodes of ``sol``, with
    h0 = t / (f0s f0phi) the leading-order deformed thickness and
    n = (-sin psit, cos psit) the normal of the deformed midline.  Returns
    ``(mid, upper, lower, h0)``, each point array of shape (N, 2) in (r, z)."""
    g = sol.scene.evaluate(sol.s, sol.params)
    h0 = deformed_thickness(sol.params["t"], g["f0s"], g["f0phi"])
    mid = np.column_stack([np.asarray(sol.rt, float), np.asarray(sol.zt, float)])
    psit = np.asarray(sol.psit, float)
    n = np.column_stack([-np.sin(psit), np.cos(psit)])
    half = 0.5 * h0[:, None]
    return mid, mid + half * n, mid - half * n, h0


def _mirror(p: np.ndarray) -> np.ndarray:
    return p * np.array([-1.0, 1.0])


def _full_section(p: np.ndarray) -> np.ndarray:
    """The meridian (r >= 0, s from 0 to L) joined to its mirror image r -> -r: the
    closed meridional cross-section (for a scene with poles at both ends)."""
    return np.vstack([_mirror(p)[::-1], p])


def _regions(sol) -> list[tuple[str, float, float]]:
    """The scene's named regions for the solution's parameters (shaded in the plots)."""
    return sol.scene.region_list(sol.params)


def _point_label(sol) -> str:
    """The scene's label of the solution's parameters (those that differ from the
    defaults, unless the scene says otherwise)."""
    return sol.scene.label_of(sol.params)


def coefficient_figure(eta=None):
    """Paper Fig. 3: the coefficient functions of the large-bending energy density
    (eq:edensk; eq:coeffs, eq:coeffs2) against ``eta``, each divided by ``abar_ss`` to
    absorb their divergence as |eta| -> 1.  (a) stretching coefficients abar_ss,
    abar_sphi = abar_phis, a_phiphi, with an inset of the unscaled abar_ss (log scale);
    (b) coupling coefficients bbar_ss, bbar_sphi, b_phis, b_phiphi; (c) bending
    coefficients g_ss, g_sphi = g_phis, g_phiphi.  ``eta``: the abscissae (default 2001
    points in [-0.999, 0.999]).  Returns the Figure."""
    import matplotlib.pyplot as plt

    eta = np.linspace(-0.999, 0.999, 2001) if eta is None else np.asarray(eta, float)
    c = coefficients(eta)
    a = c["abar_ss"]
    panels = [
        ("(a) stretching", [("abar_ss", r"$\bar\alpha_{ss}$"),
                            ("abar_sphi", r"$\bar\alpha_{s\phi} = \bar\alpha_{\phi s}$"),
                            ("a_phiphi", r"$\alpha_{\phi\phi}$")]),
        ("(b) coupling", [("bbar_ss", r"$\bar\beta_{ss}$"),
                          ("bbar_sphi", r"$\bar\beta_{s\phi}$"),
                          ("b_phis", r"$\beta_{\phi s}$"),
                          ("b_phiphi", r"$\beta_{\phi\phi}$")]),
        ("(c) bending", [("g_ss", r"$\gamma_{ss}$"),
                         ("g_sphi", r"$\gamma_{s\phi} = \gamma_{\phi s}$"),
                         ("g_phiphi", r"$\gamma_{\phi\phi}$")]),
    ]
    styles = ["-", "--", "-.", ":"]
    colours = ["#1f4e99", "#c0392b", "#2a9d5c", "#8e44ad"]
    fig, axes = plt.subplots(1, 3, figsize=(13.0, 4.4), sharex=True)
    for ax, (title, keys) in zip(axes, panels):
        for j, (key, lab) in enumerate(keys):
            ax.plot(eta, c[key] / a, ls=styles[j], color=colours[j], lw=1.8, label=lab,
                    gid=f"coefficient:{key}")
        ax.set_title(title, loc="left", fontsize="medium")
        ax.set_xlabel(r"$\eta$")
        ax.set_xlim(-1.0, 1.0)
        ax.set_xticks(np.linspace(-1.0, 1.0, 5))
        ax.axvline(0.0, color="0.85", lw=0.6, zorder=0)
        ax.grid(True, color="0.93", lw=0.6, zorder=0)
        ax.set_axisbelow(True)
    axes[0].set_ylabel(r"coefficient / $\bar\alpha_{ss}$")
    axes[1].axhline(0.0, color="0.6", lw=0.6, zorder=0.5)
    # room below the curves of (a) for the inset, and a legend that covers no curve
    axes[0].set_ylim(-1.0, 1.12)
    ins = axes[0].inset_axes([0.25, 0.14, 0.5, 0.3])
    ins.semilogy(eta, a, color="black", lw=1.3)
    ins.set_xlim(-1.0, 1.0)
    ins.set_xticks([-1.0, 0.0, 1.0])
    ins.set_title(r"inset: unscaled $\bar\alpha_{ss}$ against $\eta$", fontsize="x-small",
                  pad=2)
    ins.tick_params(labelsize="x-small", pad=1)
    axes[1].set_ylim(-0.3, 0.3)
    axes[2].set_ylim(0.0, 0.095)
    for ax in axes:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2,
                  fontsize="small", frameon=False, handlelength=2.6)
    fig.suptitle(r"Coefficients of the large-bending energy density, scaled by "
                 r"$\bar\alpha_{ss}$ (which diverges as $|\eta| \to 1$)", fontsize="medium")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.text(0.5, 0.012, "A bar marks the coefficients that eq:coeffs2 redefines for the "
             "curvature strains K (the paper's notation, eq:edensk); the others are those of "
             "eq:coeffs.", ha="center", fontsize="small", color="0.3")
    return fig


def shape_figure(solutions, ax=None, title=None, *, legend: bool = True):
    """Paper Fig. 5a/5d: deformed shapes of one or more equilibria (typically the same
    parameters, both energy models) in one panel, as the full meridional cross-section
    (the meridian and its mirror image r -> -r).

    For each Solution: the deformed midline (thick; large-bending solid, classical
    dashed), the two surfaces midline +- (h0/2) n (thin lines) with the transverse extent
    between them shaded, where h0 = t / (f0s f0phi) is the deformed thickness at the
    nodes and n the normal of the deformed midline.  The undeformed midline (the unit
    circle for Volvox) is dotted.  Equal aspect ratio, lengths in units of R.
    ``legend=False`` leaves the legend out (``figure5`` draws one for the whole figure).
    Returns the Figure."""
    fig, ax, own = _axes(ax, figsize=(5.6, 5.6))
    handles = _draw_shape(ax, _sol_list(solutions))
    if title is not None:
        ax.set_title(title, loc="left", fontsize="medium")
    if legend:
        _pair_legend(ax, handles, outside=own)
    return fig


def _draw_shape(ax, sols) -> list:
    """Draw the shapes of ``shape_figure`` into ``ax``; return the legend handles."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon

    sols = _model_order(sols)
    handles = []
    drawn_ref = set()
    for i, sol in enumerate(sols):
        st = _model_style(sol.model.name, i)
        mid, up, lo, _ = _surfaces(sol)
        z, lw = _layer(sol.model.name, 2.4)
        if sol.scene.name not in drawn_ref:  # undeformed midline, once per scene
            drawn_ref.add(sol.scene.name)
            sc = sol.scene
            s_ref = np.linspace(0.0, sc.length, 721)
            g = sc.evaluate(s_ref, sol.params)
            ref = _full_section(np.column_stack([g["r"], g["z"]]))
            ax.plot(ref[:, 0], ref[:, 1], ls=":", color="0.35", lw=1.1, zorder=1)
        for side, f in (("right", lambda p: p), ("left", _mirror)):
            ax.add_patch(Polygon(np.vstack([f(up), f(lo)[::-1]]), closed=True,
                                 facecolor=st["color"], edgecolor="none",
                                 alpha=_THICKNESS_ALPHA, zorder=z - 1.5,
                                 gid=f"thickness:{sol.model.name}:{side}"))
        for surf in (up, lo):
            p = _full_section(surf)
            ax.plot(p[:, 0], p[:, 1], ls=st["ls"], color=st["color"], lw=0.7, alpha=0.9,
                    zorder=z)
        p = _full_section(mid)
        ax.plot(p[:, 0], p[:, 1], ls=st["ls"], color=st["color"], lw=lw, zorder=z + 0.5,
                gid=f"midline:{sol.model.name}", dash_capstyle="butt")
        band = Patch(facecolor=st["color"], alpha=_THICKNESS_ALPHA, edgecolor="none")
        line = Line2D([], [], ls=st["ls"], color=st["color"], lw=lw)
        handles.append(((band, line), _model_name(sol.model.name)))
    if sols:  # in the first model's colour, so that it is not taken for the bend region
        c0 = _model_style(sols[0].model.name, 0)["color"]
        handles.append((Patch(facecolor=c0, alpha=_THICKNESS_ALPHA + 0.08, edgecolor=c0,
                              lw=0.7), r"shaded: shell thickness $h_0 = t/(f^0_s f^0_\phi)$"))
    handles.append((Line2D([], [], ls=":", color="0.35", lw=1.1), "undeformed midline"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel(r"$r/R$")
    ax.set_ylabel(r"$z/R$")
    return handles


def profile_figure(solutions, quantity: str = "es", ax=None, *, legend: bool = True,
                   title=None):
    """Paper Fig. 5b/5c/5e/5f: a midpoint quantity of one or more equilibria against
    the undeformed arclength ``s`` (at ``sol.sm``): ``quantity="es"`` the meridional shell
    strain ``e_s`` (= eps E_s of the paper), ``"Ks"`` the meridional curvature strain
    (also ``"ephi"``, ``"Kphi"``, ``"eta"``, ``"fs"``).  Large-bending solid, classical
    dashed; the scene's regions (the Volvox bend region) are shaded grey.  Returns the Figure."""
    if quantity not in _PROFILE_LABEL:
        raise ValueError(f"quantity must be one of {', '.join(_PROFILE_LABEL)}, "
                         f"not {quantity!r}")
    fig, ax, own = _axes(ax, figsize=(6.4, 4.2))
    handles = _draw_profile(ax, _sol_list(solutions), quantity)
    if title is not None:
        ax.set_title(title, loc="left", fontsize="medium")
    if legend:
        _pair_legend(ax, handles, outside=own)
    return fig


def _draw_profile(ax, sols, quantity: str) -> list:
    """Draw the profiles of ``profile_figure`` into ``ax``; return the legend handles."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    sols = _model_order(sols)
    handles = []
    spans = set()
    for i, sol in enumerate(sols):
        st = _model_style(sol.model.name, i)
        for name, a, b in _regions(sol):
            if (name, a, b) not in spans:
                spans.add((name, a, b))
                ax.axvspan(a, b, color=_BEND_COLOUR, lw=0, zorder=0, gid=f"region:{name}")
        z, lw = _layer(sol.model.name, 2.0)
        ax.plot(sol.sm, getattr(sol, quantity), ls=st["ls"], color=st["color"], lw=lw,
                zorder=z, gid=f"{quantity}:{sol.model.name}", dash_capstyle="butt")
        handles.append((Line2D([], [], ls=st["ls"], color=st["color"], lw=lw),
                        _model_name(sol.model.name)))
    for name in sorted({sp[0] for sp in spans}):
        handles.append((Patch(facecolor=_BEND_COLOUR, edgecolor="0.7", lw=0.5), name))
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=1)
    length = max((float(sol.s[-1]) for sol in sols), default=np.pi)
    ax.set_xlim(0.0, length)
    ax.set_xlabel(r"undeformed arclength $s$ (posterior pole $s = 0$)")
    ax.set_ylabel(_PROFILE_LABEL[quantity])
    ax.grid(True, color="0.93", lw=0.6, zorder=0)
    ax.set_axisbelow(True)
    return handles


def figure5(points):
    """Paper Fig. 5a-f: one row per parameter point, three columns: the shapes
    (``shape_figure``), the meridional strain ``e_s`` and the meridional curvature strain
    ``K_s`` (``profile_figure``).  ``points``: a list of ``(label, solutions)``, the
    solutions of one parameter point (typically both models); a ``label`` of None is
    made from the parameters ("kappa_b = -2, w = 0.2").  Panels are lettered row by row,
    (a), (b), (c), (d), ...  One legend for the whole figure, above the panels.
    Returns the Figure."""
    import matplotlib.pyplot as plt

    points = [(lab, _sol_list(sols)) for lab, sols in points]
    if not points:
        raise ValueError("figure5 needs at least one (label, solutions) row")
    rows = len(points)
    fig, axes = plt.subplots(rows, 3, figsize=(14.0, 4.3 * rows + 0.6), squeeze=False,
                             gridspec_kw=dict(width_ratios=[1.0, 1.2, 1.2]))
    letters = "abcdefghijklmnopqrstuvwxyz"
    handles, seen = [], set()
    for r, (label, sols) in enumerate(points):
        if label is None:
            label = _point_label(sols[0]) if sols else ""
        a, b, c = (letters[(3 * r + j) % 26] for j in range(3))
        new = _draw_shape(axes[r, 0], sols)
        new += _draw_profile(axes[r, 1], sols, "es")
        new += _draw_profile(axes[r, 2], sols, "Ks")
        axes[r, 0].set_title(f"({a}) {label}", loc="left", fontsize="medium")
        axes[r, 1].set_title(f"({b}) meridional strain {_PROFILE_SHORT['es']}, {label}",
                             loc="left", fontsize="medium")
        axes[r, 2].set_title(f"({c}) meridional curvature strain {_PROFILE_SHORT['Ks']}, "
                             f"{label}", loc="left", fontsize="medium")
        for h, lab in new:
            if lab not in seen:
                seen.add(lab)
                handles.append((h, lab))
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / fig.get_figheight()))
    fig.legend([h for h, _ in handles], [lab for _, lab in handles], loc="upper center",
               ncol=min(len(handles), 5), fontsize="small", frameon=False,
               handlelength=2.8, bbox_to_anchor=(0.5, 1.0))
    return fig
