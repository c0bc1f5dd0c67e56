"""The stages of ``casshell reproduce`` that extend the paper: the bistable region as an
energy landscape, the non-axisymmetric modes along the branches, and the shell theories
against the 3D body.  They need nothing from the other stages, so they may run in a
process of their own beside them."""
from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib.pyplot as plt

from ... import viz as plots
from ...api import trace
from ...azimuthal.modes import stability_along
from ...continuation.deflation import equilibria
from ...continuation.profile import energy_profile
from ...errors import CasshellWarning
from ...solid.api import error_row, shell_curves, solve3d, trace3d
from ...viz.azimuthal import modes_diagram
from ...viz.landscape import landscape_figure
from ...viz.solid import shell_errors_figure
from .settings import MODELS, Settings

__all__ = ["landscape", "modes", "solid", "solid_row", "closer"]


def landscape(out: Path, st: Settings, progress=False) -> dict:
    """Fig. 5g's bistable region at w = 0.8, k = 5 as a landscape, both models: every
    equilibrium by deflation (with error bars and stability), the barriers between them,
    and the energy along d through them (contact-free, as the paper)."""
    n = 200 if st.quick else 400
    fig, axes = plt.subplots(1, 2, figsize=(12.4, 4.4))
    res = {}
    for ax, model in zip(axes, ("classical", "large-bending")):
        with warnings.catch_warnings():  # (contact-free by design: the table says which
            warnings.filterwarnings("ignore", "equilibria: .* pass through", CasshellWarning)
            eq = equilibria("volvox", model, n=n,
                            params={"w": 0.8, "k": 5.0})  # pass through themselves)
        pr = energy_profile("volvox", model, n=n, params={"w": 0.8, "k": 5.0}, found=eq)
        landscape_figure(pr, ax=ax)
        res[model] = {"n": n, "levels": eq.levels, "equilibria": [e.to_dict() for e in eq],
                      "barriers": eq.barriers(), "starts": eq.starts, "solves": eq.solves,
                      "iterations": eq.iterations, "seconds": eq.seconds,
                      "profile_seconds": pr.seconds, "profile_stationary": pr.stationary,
                      "profile_max_d_difference": max(
                          (min(abs(q["d"] - e.d_mesh) for q in pr.stationary)
                           for e in pr.equilibria), default=float("nan"))}
    path = out / "landscape.png"
    fig.tight_layout()
    plots.save(fig, path)
    return {"figure": str(path), "w": 0.8, "k": 5.0, "models": res}


def modes(out: Path, st: Settings, progress) -> dict:
    """The Fig. 5g branches' stability against non-axisymmetric modes m = 0 ... M
    (docs/model.md, section 7e): where a branch that is axisymmetrically stable is
    unstable to some m >= 1, and whether that comes before the jumps in d."""
    studies, res = [], {}
    for model in MODELS:
        res[model] = {}
        for w in st.modes_widths:
            br = trace("volvox", model, "k", 0.0, 12.0, n=st.n_modes,
                       params={"w": w}, progress=progress,
                       max_step=st.trace_max_step, contact=False, levels=1)
            sa = stability_along(br, st.modes, every=st.modes_every,
                                 progress=progress)
            studies.append((model, w, sa))
            upper = max((f.value for f in br.folds[:1]), default=None)  # the jump up in d
            f = sa.first_on_stable  # axisymmetrically stable, unstable to some m >= 1
            first_k = None if f is None else f.get("value", f["value_point"])
            crossing = None if f is None else bool(br.points[f["index"]].self_intersects
                                                    or br.points[f["index"]].interpenetrates)
            res[model][f"{w:g}"] = {
                "n": br.n, "points": len(br.points), "modes": sa.modes,
                "m0_matches": sa.m0_matches, "folds": [q.value for q in br.folds],
                "unexamined": sa.unexamined, "m0_mismatches": sa.m0_mismatches,
                "examined_points": len(sa.points),
                "first_unstable_m_ge_1": sa.first, "first_on_stable": f,
                "first_on_stable_crosses": crossing, "jump_k": upper,
                "before_jump": None if f is None or upper is None else bool(
                    first_k < upper and f["index"] < br.folds[0].after),
                "stopped": br.stopped, "seconds": sa.seconds}
    path = plots.save(modes_diagram(studies), out / "fig5g_modes.png")
    return {"figure": str(path), "n": st.n_modes, "modes": st.modes, "every": st.modes_every,
            "branches": res}


def solid_row(k: float, w: float, t: float, st: Settings) -> dict:
    """3D against both shell theories at one point (docs/model.md, section 7f)."""
    ns, nz = st.solid_mesh
    return {"k": k, "w": w, **error_row(solve3d("volvox",
                                                params={"k": k, "w": w, "t": t}, n=ns, nz=nz),
                                        n=st.n_solve, models=MODELS)}


def solid(out: Path, st: Settings, progress) -> dict:
    """The shell theories against the 3D body: against eta at t = 0.15, against t at
    fixed eta, and along k with the 3D body's creasing and instability."""
    eta_rows = [solid_row(k, 0.2, 0.15, st) for k in st.solid_ks]
    t_rows = {"0.2": [solid_row(0.3 / t, 0.2, t, st) for t in st.solid_ts]}
    along = []
    ns, nz = st.solid_mesh
    for w, k0, k1 in st.solid_trace:
        tr = trace3d("volvox", "large-bending", "k", k0, k1, 0.25, n=ns, params={"w": w}, nz=nz, tol=2e-3,
                     progress=progress, max_folds=1, past_fold=0.0)  # (past its fold the
        #                                                       inner face's elements collapse)
        shells = shell_curves("volvox", {"w": w}, k1, n=st.n_trace, models=MODELS,
                              progress=progress, max_step=st.trace_max_step)
        along.append({"w": w, "traces": [{"ns": ns, "nz": nz, **tr.to_dict()}], "shells": shells})
    path = plots.save(shell_errors_figure(eta_rows, t_rows, along), out / "solid3d.png")
    return {"figure": str(path), "mesh": list(st.solid_mesh), "eta": eta_rows,
            "thickness": t_rows, "along_k": along}


def closer(row: dict, key: str) -> str:
    """Which theory is closer to 3D in ``key`` ("d_error" or "energy_error_rel"), or
    "neither" where the difference is within the error bars."""
    a, b = abs(row["large-bending"][key]), abs(row["classical"][key])
    bar = row["large-bending"]["d_bar" if key == "d_error" else "energy_bar_rel"] \
        + row["classical"]["d_bar" if key == "d_error" else "energy_bar_rel"]
    if abs(a - b) <= bar:
        return "neither (within the error bars)"
    return "large-bending" if a < b else "classical"
