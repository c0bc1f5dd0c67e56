"""Figures of traced branches: the (k, d) bifurcation diagram and the energy diagram.

The (k, d) diagram is the paper's Fig. 5g (``fig5``): posterior displacement ``d`` (in
units of the undeformed radius R) against ``k = -kappa_b``, one line per bend-region
width ``w``.  Stable parts are drawn solid, unstable parts dashed (stability from the
reduced Hessian, ``BranchPoint.n_negative``), folds as open circles, Maxwell points
(where the lowest-energy equilibrium switches) as vertical dotted segments.  When both
energy models are shown, large-bending lines are in full colour and classical lines in
the same hue, lighter and thinner.

Single equilibria (shapes, strain profiles, the paper's Figs. 3 and 5a-f) are in
:mod:`casshell.viz.shapes`.

matplotlib is imported inside the functions only, so ``import casshell.viz`` is cheap
and works without a display.  Every function uses the object-oriented API, draws into
``ax`` when given one, and returns the Figure.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from ..errors import InputError
from ..files import atomic_path

__all__ = ["bifurcation_diagram", "energy_diagram", "save"]

#: line style per stability class (0 unstable, 1 stable, -1 undetermined)
_STYLE = {1: "-", 0: "--", -1: "-."}
_STYLE_LABEL = {1: "stable", 0: "unstable", -1: "stability not computed"}
_PARAM_LABEL = {"k": r"$k = -\kappa_\mathrm{b}$ (bend-region curvature)"}
_D_LABEL = r"posterior displacement $d$ (units of $R$)"
_CLASSICAL_ALPHA = 0.5


# ------------------------------------------------------------------ geometry helpers
def _cls(p) -> int:
    """Stability class of a point: 1 stable, 0 unstable, -1 undetermined."""
    n = p.n_negative
    if n is None or n < 0:
        return -1
    return 1 if n == 0 else 0


def _vertices(branch, y: str) -> list[tuple[float, float, int | None]]:
    """The branch as a polyline (value, y, class) with each fold inserted as a vertex of
    class ``None`` (it belongs to both sides), so that the pieces meet at the fold."""
    fold_at = {}
    for f in branch.folds:
        fold_at.setdefault(f.after, []).append(f)
    out = []
    for i, p in enumerate(branch.points):
        for f in fold_at.get(i, ()):
            if 0 < i:
                out.append((f.value, getattr(f, y), None))
        out.append((p.value, getattr(p, y), _cls(p)))
    return out


def _styled_runs(verts) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Split a polyline into runs of one stability class: (class, x, y).  Where the class
    changes between two points (not at a fold vertex) the edge is split at its midpoint,
    so consecutive runs share an end point and the line has no gap."""
    runs: list[list] = []  # [cls, xs, ys]

    def add(c, x0, y0, x1, y1):
        if runs and runs[-1][0] == c and runs[-1][1][-1] == x0 and runs[-1][2][-1] == y0:
            runs[-1][1].append(x1)
            runs[-1][2].append(y1)
        else:
            runs.append([c, [x0, x1], [y0, y1]])

    for (x0, y0, c0), (x1, y1, c1) in zip(verts[:-1], verts[1:]):
        if c0 is None or c1 is None or c0 == c1:
            c = c0 if c0 is not None else c1
            if c is None:  # two folds in a row: carry on in the current style
                c = runs[-1][0] if runs else -1
            add(c, x0, y0, x1, y1)
        else:
            xm, ym = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            add(c0, x0, y0, xm, ym)
            add(c1, xm, ym, x1, y1)
    if len(verts) == 1:
        x, y, c = verts[0]
        runs.append([-1 if c is None else c, [x], [y]])
    return [(c, np.asarray(xs, float), np.asarray(ys, float)) for c, xs, ys in runs]


def _monotone_pieces(verts) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pieces (x increasing, y) of the polyline that are monotone in the parameter: the
    ranges of ``Branch.segments()``, cut exactly at the fold vertices (and, should a fold
    have gone undetected, wherever the parameter turns back)."""
    x = np.array([v[0] for v in verts], float)
    y = np.array([v[1] for v in verts], float)
    if len(x) < 2:
        return []
    cuts = [0]
    dx = np.sign(np.diff(x))
    for i in range(1, len(x) - 1):
        if verts[i][2] is None or (dx[i - 1] != 0 and dx[i] != 0 and dx[i - 1] != dx[i]):
            cuts.append(i)
    cuts.append(len(x) - 1)
    pieces = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        xs, ys = x[a:b + 1], y[a:b + 1]
        order = np.argsort(xs, kind="stable")
        xs, ys = xs[order], ys[order]
        if xs[-1] > xs[0]:
            pieces.append((xs, ys))
    return pieces


def _lowest(pieces, x: np.ndarray) -> np.ndarray:
    """Lowest value among ``pieces`` at each ``x`` (linear interpolation within each
    piece's range, no extrapolation; NaN where no piece covers ``x``)."""
    low = np.full(np.shape(x), np.inf)
    for xs, ys in pieces:
        inside = (x >= xs[0]) & (x <= xs[-1])
        low = np.where(inside, np.minimum(low, np.interp(x, xs, ys)), low)
    return np.where(np.isfinite(low), low, np.nan)


# ------------------------------------------------------------------ style helpers
def _w(branch):
    return branch.params.get("w") if getattr(branch, "params", None) else None


W_RANGE = (0.2, 1.0)  # the widths w that the colour scale spans, in every figure


def width_colour(w: float, cmap: str = "viridis"):
    """The colour of width w: the same in every figure (a fixed scale over W_RANGE, away
    from viridis' pale yellow end, which is hard to see on white)."""
    import matplotlib

    lo, hi = W_RANGE
    return matplotlib.colormaps[cmap](0.85 * min(max((float(w) - lo) / (hi - lo), 0.0), 1.0))


def _colours(branches, cmap="viridis") -> list:
    """One colour per width w (:func:`width_colour`, the same in every figure), or per
    branch where w is absent (spread over the colormap)."""
    import matplotlib

    others = [i for i, b in enumerate(branches) if _w(b) is None]
    cm = matplotlib.colormaps[cmap]
    pos = {i: (0.0 if len(others) == 1 else 0.85 * j / (len(others) - 1))
           for j, i in enumerate(others)}
    return [cm(pos[i]) if i in pos else width_colour(_w(b), cmap) for i, b in enumerate(branches)]


def _is_highlighted(branch, highlight) -> bool:
    if highlight is None:
        return False
    if callable(highlight):
        return bool(highlight(branch))
    w = _w(branch)
    return w is not None and math.isclose(float(w), float(highlight), rel_tol=0, abs_tol=1e-9)


def _default_label(branch) -> str:
    w = _w(branch)
    return f"w = {w:g}" if w is not None else f"{branch.scene.name} ({branch.model.name})"


def _param_label(param: str) -> str:
    return _PARAM_LABEL.get(param, param)


def _axes(ax, figsize=(7.0, 4.6)):
    """(figure, axes, created): a new figure unless ``ax`` is given."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
        return fig, ax, True
    return ax.figure, ax, False


def _refine(verts, grid: np.ndarray):
    """Insert the ``grid`` values that fall inside each edge as extra vertices (y linear
    along the edge, class of the nearer end), so that a shift evaluated on the grid is
    applied at the same parameter values on every branch."""
    out = []
    for (x0, y0, c0), (x1, y1, c1) in zip(verts[:-1], verts[1:]):
        out.append((x0, y0, c0))
        if x1 == x0:
            continue
        lo, hi = min(x0, x1), max(x0, x1)
        g = grid[(grid > lo) & (grid < hi)]
        g = g if x1 > x0 else g[::-1]
        for x in g:
            t = (x - x0) / (x1 - x0)
            near, far = (c0, c1) if t < 0.5 else (c1, c0)
            out.append((x, y0 + t * (y1 - y0), near if near is not None else far))
    out.extend(verts[-1:])
    return out


def _draw_branch(ax, branch, y, colour, lw, alpha, zorder, yshift=None, grid=None):
    """Draw one branch (stable solid, unstable dashed) and its folds; return the set of
    stability classes that occur.  ``yshift(x)`` is subtracted from y when given, after
    inserting the parameter values ``grid`` as vertices."""
    verts = _vertices(branch, y)
    if grid is not None:
        verts = _refine(verts, np.asarray(grid, float))
    if yshift is not None:
        xs = np.array([v[0] for v in verts], float)
        ys = np.array([v[1] for v in verts], float) - yshift(xs)
        verts = [(x_, y_, c) for x_, y_, (_, _, c) in zip(xs, ys, verts)]
    classes = set()
    for c, xs, ys in _styled_runs(verts):
        classes.add(c)
        ax.plot(xs, ys, linestyle=_STYLE[c], color=colour, lw=lw, alpha=alpha,
                zorder=zorder, solid_capstyle="round", dash_capstyle="butt")
    fx = [v[0] for v in verts if v[2] is None]
    fy = [v[1] for v in verts if v[2] is None]
    if fx:
        ax.plot(fx, fy, linestyle="none", marker="o", ms=5.5, mfc="white", mec="black",
                mew=1.1, zorder=zorder + 2)
    return classes


def _legend(ax, handles, title=None, outside=True):
    """Legend outside the axes on the right (figures made here), so it never covers the
    data; inside at the least crowded place when drawing into the caller's Axes, whose
    neighbours it would otherwise overlap."""
    if not handles:
        return
    kw = dict(handles=handles, fontsize="small", title=title, title_fontsize="small",
              handlelength=2.6)
    if outside:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                  frameon=False, **kw)
    else:
        ax.legend(loc="best", framealpha=0.85, **kw)


def _key_handles(classes, models, any_folds, any_maxwell, extra=()):
    """Legend entries explaining line styles, models and markers (not added to the axes)."""
    from matplotlib.lines import Line2D

    h = []
    for c in (1, 0, -1):
        if c in classes:
            h.append(Line2D([], [], color="black", ls=_STYLE[c], lw=1.6, label=_STYLE_LABEL[c]))
    if len(models) > 1:
        for m in sorted(models, key=lambda m: m != "large-bending"):
            cl = m == "classical"
            h.append(Line2D([], [], color="black", lw=1.1 if cl else 1.8,
                            alpha=_CLASSICAL_ALPHA if cl else 1.0,
                            label=f"{m} (lighter, thinner)" if cl else f"{m} (full colour)"))
    if any_folds:
        h.append(Line2D([], [], ls="none", marker="o", ms=5.5, mfc="white", mec="black",
                        label="fold"))
    if any_maxwell:
        h.append(Line2D([], [], color="black", ls=":", lw=1.2,
                        label="Maxwell point (jump of the\nlowest-energy state)"))
    h.extend(extra)
    return h


def _branch_handles(branches, colours, labels, highlighted):
    from matplotlib.lines import Line2D

    if labels is None:
        labels = [_default_label(b) for b in branches]
    elif isinstance(labels, str) or len(labels) != len(branches):
        raise ValueError(f"labels must give one string per branch ({len(branches)}), "
                         f"not {labels!r}")
    seen, h = set(), []
    rows = list(zip(branches, colours, labels, highlighted))
    rows.sort(key=lambda r: (_w(r[0]) is None, _w(r[0]) or 0.0))  # w ascending, stable
    for b, col, lab, hi in rows:
        if lab is None or lab in seen:
            continue
        seen.add(lab)
        h.append(Line2D([], [], color=col, lw=3.4 if hi else 2.0,
                        label=lab + (" (thick)" if hi else "")))
    return h


def _line_props(branch, hi: bool, mixed: bool):
    """Line width, alpha and zorder: classical lines lighter and thinner (and below the
    large-bending ones) only when both models are shown; highlighted lines twice as wide."""
    light = mixed and branch.model.name == "classical"
    lw = (1.1 if light else 1.8) * (2.0 if hi else 1.0)
    alpha = _CLASSICAL_ALPHA if light else 1.0
    zorder = (1 if light else 2) + (1 if hi else 0)
    return lw, alpha, zorder


def _as_list(branches) -> list:
    if hasattr(branches, "points"):
        return [branches]
    return list(branches)


# ------------------------------------------------------------------ public
def bifurcation_diagram(branches, ax=None, maxwell: Iterable | None = None,
                        constriction: float | None = None,
                        highlight: float | Callable | None = None,
                        labels: Sequence[str | None] | None = None):
    """The (k, d) bifurcation diagram of ``fig5`` (g): posterior displacement ``d``
    against the continued parameter, one line per branch.

    Stable parts are solid, unstable parts dashed; folds are open circles.  Colour marks
    the width ``w`` (one colour per w); with both energy models present, large-bending
    lines are in full colour and classical ones lighter and thinner.  ``maxwell``: objects
    with ``value``, ``d_from``, ``d_to`` (:class:`casshell.branch.Maxwell`), drawn as
    vertical dotted segments from ``d_from`` to ``d_to``: the jump of the lowest-energy
    state.  ``constriction``: parameter value of the constriction limit |eta| = 1, drawn as
    a labelled vertical line.  ``highlight``: a width w, or a predicate on a branch, whose
    lines are drawn thick (``fig5`` (g): w = 0.6).  ``labels``: legend text per branch
    (default "w = ...").  Returns the Figure.
    """
    from matplotlib.lines import Line2D

    branches = _as_list(branches)
    fig, ax, own = _axes(ax)
    colours = _colours(branches)
    hi = [_is_highlighted(b, highlight) for b in branches]
    classes = set()
    mixed = len({b.model.name for b in branches}) > 1
    for b, col, h in zip(branches, colours, hi):
        lw, alpha, z = _line_props(b, h, mixed)
        classes |= _draw_branch(ax, b, "d", col, lw, alpha, z)
    maxwell = list(maxwell or [])
    for m in maxwell:
        lo, up = sorted((m.d_from, m.d_to))
        ax.plot([m.value, m.value], [lo, up], ls=":", color="black", lw=1.2, marker="_",
                ms=7, zorder=5)
    extra = []
    if constriction is not None:
        ax.axvline(constriction, color="0.35", lw=1.0, ls="-", zorder=0.5)
        ax.annotate(r"$|\eta| = 1$", xy=(constriction, 0.0), xycoords=("data", "axes fraction"),
                    xytext=(-4, 5), textcoords="offset points", ha="right", va="bottom",
                    color="0.25", fontsize="small", zorder=6,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        x0, x1 = ax.get_xlim()
        if constriction > x1 - 0.03 * (x1 - x0):  # keep the line off the frame
            ax.set_xlim(x0, constriction + 0.04 * (constriction - x0))
        extra.append(Line2D([], [], color="0.35", lw=1.0,
                            label=r"constriction limit $|\eta| = 1$"))
    params = {b.param for b in branches}
    ax.set_xlabel(_param_label(params.pop()) if len(params) == 1 else "parameter")
    ax.set_ylabel(_D_LABEL)
    ax.grid(True, color="0.92", lw=0.6, zorder=0)
    ax.set_axisbelow(True)
    handles = _branch_handles(branches, colours, labels, hi)
    handles += _key_handles(classes, {b.model.name for b in branches},
                            any(b.folds for b in branches), bool(maxwell), extra)
    models = {b.model.name for b in branches}
    _legend(ax, handles, title=models.pop() + " model" if len(models) == 1 else None,
            outside=own)
    return fig


def energy_diagram(branches, ax=None, maxwell: Iterable | None = None,
                   relative_to: str | None = None, zoom: bool = True):
    """Energy ``E`` (eq:E2, nondimensional) against the continued parameter, for
    coexisting branches: stable parts solid, unstable dashed, folds as open circles,
    Maxwell points (objects with ``value`` and ``energy``) as black diamonds.

    Coexisting equilibria differ by energies small compared with E, so with
    ``relative_to="lowest"`` the plot shows ``E - E_lowest(k)``, where ``E_lowest`` is the
    lowest energy at each parameter value among all points of the branches of the same
    scene, model and fixed parameters (linear interpolation along each piece of a branch
    that is monotone in the parameter, i.e. between folds; no extrapolation).  Branches of
    different widths or models are compared each with its own lowest energy.  Since
    ``E - E_lowest`` is 0 wherever only one equilibrium exists, ``zoom`` (with
    ``relative_to="lowest"``) limits the x axis to the range where equilibria coexist,
    with a margin, and says so in the title.  Returns the Figure.
    """
    from matplotlib.lines import Line2D

    if relative_to not in (None, "lowest"):
        raise ValueError(f"relative_to must be None or 'lowest', not {relative_to!r}")
    branches = _as_list(branches)
    fig, ax, own = _axes(ax)
    colours = _colours(branches)
    groups: dict = {}
    for b in branches:
        groups.setdefault(_group_key(b), []).append(b)
    lowest, grids, overlap = {}, {}, []
    if relative_to == "lowest":
        for key, bs in groups.items():
            pieces = [p for b in bs for p in _monotone_pieces(_vertices(b, "energy"))]
            lowest[key] = (lambda x, _p=pieces: _lowest(_p, np.asarray(x, float)))
            grids[key] = np.unique(np.concatenate([xs for xs, _ in pieces])) if pieces else None
            overlap += _coexistence(pieces)
    classes = set()
    mixed = len({b.model.name for b in branches}) > 1
    for b, col in zip(branches, colours):
        lw, alpha, z = _line_props(b, False, mixed)
        key = _group_key(b)
        classes |= _draw_branch(ax, b, "energy", col, lw, alpha, z,
                                yshift=lowest.get(key), grid=grids.get(key))
    maxwell = list(maxwell or [])
    if maxwell:
        mx = np.array([m.value for m in maxwell], float)
        my = np.array([m.energy for m in maxwell], float)
        if relative_to == "lowest":
            if len(groups) == 1:
                my = my - next(iter(lowest.values()))(mx)
            else:  # no way to tell which group a Maxwell point belongs to: on the zero line
                my = np.zeros_like(mx)
        ax.plot(mx, my, ls="none", marker="D", ms=5, color="black", zorder=6)
    params = {b.param for b in branches}
    ax.set_xlabel(_param_label(params.pop()) if len(params) == 1 else "parameter")
    if relative_to == "lowest":
        ax.axhline(0.0, color="0.6", lw=0.6, zorder=0.5)
        if zoom and overlap:
            # away from coexistence E - E_lowest is identically 0: show where it is not
            lo, hi = min(a for a, _ in overlap), max(b for _, b in overlap)
            x_all = [p.value for b in branches for p in b.points]
            pad = max(0.1 * (hi - lo), 0.02 * (max(x_all) - min(x_all)))
            ax.set_xlim(max(lo - pad, min(x_all)), min(hi + pad, max(x_all)))
            ax.set_title(f"equilibria coexist for "
                         f"{lo:.4g} < {_param_name(branches)} < {hi:.4g} (zero elsewhere)",
                         fontsize="small", color="0.3")
        ax.set_ylabel(r"$E - E_\mathrm{lowest}$ (energy above the lowest equilibrium)")
    else:
        ax.set_ylabel(r"energy $E$")
    ax.grid(True, color="0.92", lw=0.6, zorder=0)
    ax.set_axisbelow(True)
    handles = _branch_handles(branches, colours, None, [False] * len(branches))
    extra = []
    if maxwell:
        extra.append(Line2D([], [], ls="none", marker="D", ms=5, color="black",
                            label="Maxwell point"))
    handles += _key_handles(classes, {b.model.name for b in branches},
                            any(b.folds for b in branches), False, extra)
    models = {b.model.name for b in branches}
    _legend(ax, handles, title=models.pop() + " model" if len(models) == 1 else None,
            outside=own)
    return fig


def _coexistence(pieces) -> list[tuple[float, float]]:
    """Parameter intervals covered by at least two of the monotone ``pieces``."""
    out = []
    for i, (a, _) in enumerate(pieces):
        for b, _ in pieces[i + 1:]:
            lo, hi = max(a[0], b[0]), min(a[-1], b[-1])
            if hi > lo:
                out.append((lo, hi))
    return out


def _param_name(branches) -> str:
    params = {b.param for b in branches}
    return params.pop() if len(params) == 1 else "parameter"


def _group_key(b):
    fixed = tuple(sorted((k, v) for k, v in (b.params or {}).items() if k != b.param))
    return (b.scene.name, b.model.name, b.param, fixed)


IMAGE_FORMATS = ("png", "pdf", "svg", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def check_image_path(path) -> Path:
    """Refuse (InputError) a figure path whose suffix names no image format matplotlib
    writes, before anything is computed."""
    path = Path(path)
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in IMAGE_FORMATS:
        raise InputError(f"cannot write a figure to {path}: the name must end in one of "
                         + ", ".join("." + f for f in IMAGE_FORMATS))
    return path


def save(fig, path) -> Path:
    """Save ``fig`` (dpi 150, tight bounding box) atomically, creating parent
    directories, then close it so that figures made in a loop do not accumulate.
    Returns the path; InputError if it cannot be written."""
    import matplotlib.pyplot as plt

    path = check_image_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=150, bbox_inches="tight", format=path.suffix.lstrip(".").lower())
    finally:
        plt.close(fig)
    return path


