"""The inversion as a movie: a traced branch's shapes, frame by frame, beside its (k, d)
diagram with a moving marker (:func:`animate`).

Each frame shows the deformed meridional section (both halves, the shell's thickness
h0 = t / (f0s f0phi) drawn as a band: :func:`casshell.viz.shapes._draw_shape`; on a
branch traced with contact the nodes in contact are marked) and, beside it, the
(k, d) diagram of the branch (:func:`casshell.viz.branches.bifurcation_diagram`: stable
solid, unstable dashed, folds circled) with the path the movie follows drawn faintly
and a marker at the frame's point.

The path (``path_kind``):

``"quasistatic"``
    k increasing along the stable parts of the branch (points with ``n_negative == 0``
    and the folds that end them); at the end of a stable part (a fold) the shell jumps
    to the other stable part at the same k, and goes on from there.
``"lowest"``
    the lowest-energy equilibrium at each k (:func:`casshell.lowest_path`), jumping at
    the Maxwell points (:func:`casshell.maxwell_points`).

Frames are spaced at equal steps of arclength along the continuous parts of the path
in the (k, d) plane, each axis normalised by the branch's range; each jump gets
``jump_frames`` frames of its own, whose shapes interpolate linearly between the
shapes on either side of it (labelled "jump at the fold k = ..." or "jump at the
Maxwell point k = ...": the shell does not pass through these shapes, they show the
jump).  The shape at a frame between two traced points is interpolated linearly (the
nodal rt, zt, psit) between the states of those points, which come from
:func:`casshell.continuation.equilibrium.as_solution` (the branch must be traced with
shapes, the default).  GIF files are written by matplotlib's PillowWriter, MP4 by its
FFMpegWriter where ffmpeg is installed.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import shutil
from pathlib import Path

import numpy as np

from ..continuation.analysis import lowest_path, maxwell_points
from ..continuation.branch import Branch
from ..continuation.equilibrium import as_solution
from ..errors import InputError
from ..files import atomic_path
from ..progress import Progress
from .branches import _param_label, bifurcation_diagram
from .shapes import _draw_shape

__all__ = ["animate", "movie_path", "PATH_KINDS", "MOVIE_FORMATS"]

PATH_KINDS = ("lowest", "quasistatic")
MOVIE_FORMATS = (".gif", ".mp4")
DEFAULT_FRAMES = 48
JUMP_FRAMES = 4


@dataclasses.dataclass
class _Node:
    """A point of the followed path: (value, d) and its shape, the weights of the
    branch's states (point index -> weight, summing to 1)."""

    value: float
    d: float
    shape: dict


def _mix(a: _Node, b: _Node, u: float) -> _Node:
    shape = {i: (1.0 - u) * w for i, w in a.shape.items()}
    for i, w in b.shape.items():
        shape[i] = shape.get(i, 0.0) + u * w
    return _Node((1 - u) * a.value + u * b.value, (1 - u) * a.d + u * b.d,
                 {i: w for i, w in shape.items() if w > 0.0})


def _point(br: Branch, i: int) -> _Node:
    p = br.points[i]
    return _Node(float(p.value), float(p.d), {i: 1.0})


def _fold_node(br: Branch, f) -> _Node:
    """A fold as a node: between the points either side of it, at the fraction of the
    way in d (the parameter turns there, d does not)."""
    a, b = br.points[f.after - 1], br.points[f.after]
    u = 0.5 if b.d == a.d else min(max((f.d - a.d) / (b.d - a.d), 0.0), 1.0)
    return _Node(float(f.value), float(f.d), {f.after - 1: 1.0 - u, f.after: u})


def _at(nodes: list[_Node], value: float) -> _Node | None:
    """The node at ``value`` on a polyline increasing in the parameter (None outside)."""
    for a, b in zip(nodes[:-1], nodes[1:]):
        if a.value <= value <= b.value:
            u = 0.0 if b.value == a.value else (value - a.value) / (b.value - a.value)
            return _mix(a, b, u)
    return None


def _cut(nodes: list[_Node], lo: float, hi: float) -> list[_Node]:
    """The part of an increasing polyline between ``lo`` and ``hi``, its ends interpolated."""
    start, stop = _at(nodes, lo), _at(nodes, hi)
    inner = [q for q in nodes if lo < q.value < hi]
    return [q for q in [start, *inner, stop] if q is not None]


# ------------------------------------------------------------------ the paths
def _stable_runs(br: Branch) -> list[list[_Node]]:
    """The stable parts of a branch as polylines increasing in the parameter: maximal
    runs of stable points with no fold between them, each extended to a fold that ends
    it."""
    folds = {f.after: f for f in br.folds}
    cuts = {b.after for b in br.bifurcations if b.turns}
    runs, cur = [], []
    for i, p in enumerate(br.points):
        if cur and (i in folds or i in cuts or p.n_negative != 0):
            runs.append(cur)
            cur = []
        if p.n_negative == 0:
            if not cur and i in folds:
                cur.append(_fold_node(br, folds[i]))
            cur.append(_point(br, i))
            if i + 1 in folds:
                cur.append(_fold_node(br, folds[i + 1]))
    if cur:
        runs.append(cur)
    out = []
    for run in runs:
        if run[-1].value < run[0].value:
            run = run[::-1]
        if len(run) >= 2 and run[-1].value > run[0].value:
            out.append(run)
    return out


def _quasistatic(br: Branch) -> list:
    """Parts of the quasistatic path: ("run", nodes) and ("jump", from, to, label)."""
    runs = _stable_runs(br)
    if not runs:
        raise InputError("the branch has no stable part (or no stability: trace it with "
                         "its stability, the default) to follow quasistatically")
    fold_values = [f.value for f in br.folds]
    # from the smallest k (of the traced start's run where several begin there)
    cur = min(runs, key=lambda r: (r[0].value, not (0 in r[0].shape or 0 in r[-1].shape)))
    parts, seen = [("run", cur)], {id(cur)}
    span = float(np.ptp(br.values())) or 1.0
    while True:
        end = cur[-1]
        here = [r for r in runs if id(r) not in seen
                and r[0].value <= end.value < r[-1].value - 1e-9 * span]
        if not here:
            return parts
        to = [(_at(r, end.value), r) for r in here]
        node, nxt = min(to, key=lambda q: abs(q[0].d - end.d))
        at_fold = any(abs(v - end.value) <= 1e-9 * span for v in fold_values)
        label = (f"jump at the fold {br.param} = {end.value:.4g}" if at_fold else
                 f"jump where the branch turns unstable, {br.param} = {end.value:.4g}")
        parts.append(("jump", end, node, label))
        rest = _cut(nxt, end.value, nxt[-1].value)
        parts.append(("run", rest))
        seen.add(id(nxt))
        cur = rest


def _lowest(br: Branch) -> list:
    """Parts of the lowest-energy path: the segment of least energy between the Maxwell
    points, with a jump at each."""
    segs = [[_point(br, i) for i in range(a, b + 1)] for a, b in br.segments()]
    segs = [s if s[-1].value >= s[0].value else s[::-1] for s in segs]
    if not segs:
        raise InputError("the branch has fewer than two points: nothing to animate")
    vals = np.unique(br.values())
    path = lowest_path(br, vals)
    groups = []  # [segment, first value, last value]
    for q in path:
        if groups and groups[-1][0] == q["segment"]:
            groups[-1][2] = q["value"]
        else:
            groups.append([q["segment"], q["value"], q["value"]])
    maxwell = maxwell_points(br) if br.folds else []
    bounds, labels = [groups[0][1]], []
    for g, h in zip(groups[:-1], groups[1:]):
        inside = [m.value for m in maxwell if g[2] <= m.value <= h[1]]
        if inside:
            bounds.append(inside[0])
            labels.append(f"jump at the Maxwell point {br.param} = {inside[0]:.4g}")
        else:  # (the lowest switches where one segment ends)
            v = min(g[2], segs[g[0]][-1].value)
            bounds.append(v)
            labels.append(f"jump at the end of a segment, {br.param} = {v:.4g}")
    bounds.append(groups[-1][2])
    parts = []
    for j, g in enumerate(groups):
        run = _cut(segs[g[0]], bounds[j], bounds[j + 1])
        if j > 0:
            start = _at(segs[g[0]], bounds[j]) or run[0]
            parts.append(("jump", parts[-1][1][-1], start, labels[j - 1]))
        parts.append(("run", run))
    return parts


def _frames(parts: list, scale: tuple[float, float], frames: int, jump_frames: int) -> list:
    """(node, label) per frame: equal steps of normalised arclength along the runs,
    ``jump_frames`` interpolated frames per jump."""
    jumps = sum(1 for p in parts if p[0] == "jump")
    n_run = frames - jumps * jump_frames
    if n_run < 2:
        raise InputError(f"frames={frames} is too few for {jumps} jump(s) of {jump_frames} "
                         f"frames each: give at least {jumps * jump_frames + 2}")
    kx, dy = scale

    def length(a, b):
        return math.hypot((b.value - a.value) / kx, (b.d - a.d) / dy)

    runs = [p[1] for p in parts if p[0] == "run"]
    total = sum(length(a, b) for r in runs for a, b in zip(r[:-1], r[1:])) or 1.0
    targets = list(np.linspace(0.0, total, n_run))
    out, walked = [], 0.0
    for p in parts:
        if p[0] == "jump":
            _, a, b, label = p
            out += [(_mix(a, b, (j + 1) / (jump_frames + 1)), label) for j in range(jump_frames)]
            continue
        r = p[1]
        if len(r) == 1:
            while targets and targets[0] <= walked + 1e-12 * total:
                targets.pop(0)
                out.append((r[0], ""))
        for a, b in zip(r[:-1], r[1:]):
            seg = length(a, b)
            while targets and targets[0] <= walked + seg + 1e-12 * total:
                t = targets.pop(0)
                out.append((_mix(a, b, 0.0 if seg == 0 else min((t - walked) / seg, 1.0)), ""))
            walked += seg
    while targets:  # (rounding at the very end)
        targets.pop(0)
        out.append((runs[-1][-1], ""))
    return out


# ------------------------------------------------------------------ drawing
class _Shapes:
    """The Solutions of the branch's points (made on first use) and their mixtures."""

    def __init__(self, br: Branch):
        self.br, self.cache = br, {}
        self.path = br.scene.path(br.params, br.param, br.derived)

    def solution(self, i: int):
        if i not in self.cache:
            self.cache[i] = as_solution(self.br, i)
        return self.cache[i]

    def at(self, node: _Node):
        sols = {i: self.solution(i) for i in node.shape}
        main = max(node.shape, key=node.shape.get)
        mixed = {k: sum(w * np.asarray(getattr(sols[i], k), float) for i, w in node.shape.items())
                 for k in ("rt", "zt", "psit")}
        params = dict(self.path.values(node.value))
        return dataclasses.replace(sols[main], params=params, **mixed), sols[main]


def _check_path(path) -> Path:
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MOVIE_FORMATS:
        raise InputError(f"cannot write a movie to {path}: the name must end in .gif or .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise InputError(f"cannot write {path}: an .mp4 needs ffmpeg, which is not installed "
                         f"(not on PATH); a .gif works without it")
    return path


def movie_path(path) -> Path:
    """``path`` checked before anything is computed: a .gif, or a .mp4 where ffmpeg is
    installed (InputError otherwise)."""
    return _check_path(path)


def _limits(shapes: _Shapes, nodes) -> tuple[float, float, float, float]:
    """Fixed axes of the shape panel: every frame's section (both halves) with a margin."""
    lo = np.array([np.inf, np.inf])
    hi = -lo
    for node in nodes:
        sol, _ = shapes.at(node)
        r = np.abs(np.asarray(sol.rt))
        pts = np.column_stack([np.concatenate([r, -r]), np.concatenate([sol.zt, sol.zt])])
        lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
    pad = 0.08 * float(max(hi - lo)) + 0.05
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def animate(branch: Branch, path, *, path_kind: str = "lowest", frames: int | None = None,
            fps: float = 12, jump_frames: int = JUMP_FRAMES, dpi: int = 100,
            figsize: tuple[float, float] = (10.0, 4.6), progress=None) -> Path:
    """Write the movie of ``branch`` (module docstring) to ``path`` (.gif, or .mp4 with
    ffmpeg installed) and return the path.

    Parameters
    ----------
    branch : Branch
        A traced branch with its states (:func:`casshell.trace` keeps them by default),
        with or without contact.
    path : str or Path
        The movie file: ``.gif`` (Pillow) or ``.mp4`` (ffmpeg; InputError without it).
    path_kind : {"lowest", "quasistatic"}
        The path followed (module docstring).
    frames : int, optional
        Frames in all (default 48), ``jump_frames`` of them per jump.
    fps : float
        Frames per second.
    jump_frames : int
        Frames per jump (interpolated shapes, labelled).
    dpi, figsize
        Size of the frames: ``figsize * dpi`` pixels.
    progress : bool, None or callable
        :class:`casshell.progress.Progress` (False: silent).
    """
    out = _check_path(path)
    if path_kind not in PATH_KINDS:
        raise InputError(f"path_kind must be one of {', '.join(PATH_KINDS)}, not {path_kind!r}")
    if not isinstance(branch, Branch):
        raise InputError(f"animate takes a traced Branch, not {type(branch).__name__}")
    if not branch.states:
        raise InputError("the branch has no states: trace it with shapes=True (the default), "
                         "or save it with states=True")
    frames = DEFAULT_FRAMES if frames is None else frames
    for name, value, least in (("frames", frames, 2), ("jump_frames", jump_frames, 0)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
            raise InputError(f"{name} must be a whole number >= {least}, not {value!r}")
    if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not (
            math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, not {fps!r}")
    frames, jump_frames = int(frames), int(jump_frames)
    parts = _quasistatic(branch) if path_kind == "quasistatic" else _lowest(branch)
    vals, ds = branch.values(), branch.column("d")
    scale = (float(np.ptp(vals)) or 1.0, float(np.ptp(ds)) or 1.0)
    plan = _frames(parts, scale, frames, jump_frames)
    shapes = _Shapes(branch)
    limits = _limits(shapes, [node for node, _ in plan])
    maxwell = maxwell_points(branch) if branch.folds and path_kind == "lowest" else []
    route = [node for p in parts for node in (p[1] if p[0] == "run" else (p[1], p[2]))]
    _render(branch, out, plan, shapes, limits, maxwell, route, fps=fps, dpi=dpi,
            figsize=figsize, progress=progress, path_kind=path_kind)
    return out


def _render(br, out: Path, plan, shapes, limits, maxwell, route, *, fps, dpi, figsize,
            progress, path_kind) -> None:
    import matplotlib.pyplot as plt
    from matplotlib import animation

    fig, (ax_s, ax_d) = plt.subplots(1, 2, figsize=figsize,
                                     gridspec_kw={"width_ratios": [1.0, 1.3]})
    try:
        bifurcation_diagram([br], ax=ax_d, maxwell=maxwell)
        ax_d.plot([q.value for q in route], [q.d for q in route], color="crimson", lw=5,
                  alpha=0.18, zorder=0.8, solid_capstyle="round")
        marker, = ax_d.plot([], [], ls="none", marker="o", ms=9, color="crimson", mec="white",
                            mew=1.2, zorder=10)
        ax_d.set_title(f"followed: {'lowest energy' if path_kind == 'lowest' else 'quasistatic'}"
                       f" (red band)", fontsize="small")
        fig.tight_layout()
        if out.suffix.lower() == ".gif":
            writer = animation.PillowWriter(fps=fps)
        else:
            writer = animation.FFMpegWriter(fps=fps)
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as tmp, \
                Progress("animate", 0, len(plan), progress) as bar:
            with writer.saving(fig, str(tmp), dpi):
                for j, (node, label) in enumerate(plan):
                    _draw_frame(br, ax_s, shapes, node, label, limits)
                    marker.set_data([node.value], [node.d])
                    writer.grab_frame()
                    bar.update(j + 1, f"frame {j + 1} of {len(plan)}")
    except OSError as exc:
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)


def _draw_frame(br, ax, shapes: _Shapes, node: _Node, label: str, limits) -> None:
    ax.cla()
    sol, near = shapes.at(node)
    _draw_shape(ax, [sol])
    contact = getattr(near, "contact", None)
    nodal = None if contact is None else contact.get("nodal_pressure", contact.get("pressure"))
    if nodal is not None:
        on = np.asarray(nodal, float) > 0
        if np.any(on):
            r, z = np.asarray(sol.rt)[on], np.asarray(sol.zt)[on]
            ax.scatter(np.concatenate([r, -r]), np.concatenate([z, z]), s=22, color="crimson",
                       edgecolor="white", lw=0.4, zorder=8, label="in contact")
    ax.set_xlim(limits[0], limits[1])
    ax.set_ylim(limits[2], limits[3])
    ax.set_aspect("equal", adjustable="box")
    name = _param_label(br.param).split(" (")[0] if br.param == "k" else br.param
    ax.set_title(f"{br.model.name}: {name} = {node.value:.3f}, d = {node.d:.3f}"
                 + (f"\n{label}" if label else ""), fontsize="small", loc="left",
                 color="crimson" if label else "black")
