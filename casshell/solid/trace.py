"""The 3D body along a parameter: :func:`trace3d`, pseudo-arclength continuation on one
mesh by the package's continuation core (:class:`casshell.continuation.core.Continuer`
on :class:`casshell.solid.continuation.SolidPath`), with the states at the requested
parameter values, their inertia, the onset of instability, the creasing stretch, and
the folds (docs/model.md, section 7f)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..continuation.core import Continuer
from ..errors import InputError, SolverError
from ..progress import Progress
from ..results import ErrorEstimate, ResultBase, versions
from ..results.fields import integer, parameter
from ..problem.arguments import DEFAULT_MODEL
from .arguments import guess_models, trace3d_input
from .continuation import SolidPath
from .setup import (DEFAULT_NS, DEFAULT_NZ, MAX_TRACE_POINTS, _check_mesh, _check_options,
                    _scene_and_params, _shell_guess, _start, _system)
from .solve import equilibrium, face_stretches, most_negative_mode

__all__ = ["trace3d", "Trace3D", "CREASE_STRETCH", "BIOT_STRETCH"]


@dataclass(kw_only=True, eq=False)
class Trace3D(ResultBase):
    """3D equilibria along a parameter on one mesh (:func:`trace3d`): ``points`` at the
    requested values (value, d, energy, n_negative, smallest stretch at a Gauss point,
    smallest stretch along a face with where it is; a value met on several parts of a
    folded curve has a point on each), ``onset`` where the reduced Hessian first has a
    negative eigenvalue along the curve (bisected to ``tol``, or the fold where that
    happens at a fold, ``at_fold``; None if it stays stable) with the eigenvector's peak
    there, ``crease`` where the smallest face stretch reaches the creasing threshold
    :data:`CREASE_STRETCH`, ``folds`` the folds passed (value, d, energy, smallest
    stretch; ``after``: the number of points before it), ``path`` every continuation
    state (value, d, energy, smallest stretch, the tangent's parameter component
    ``dvalue``), ``stopped`` why it ended; ``error``: the onset's error bar (an
    :class:`~casshell.results.ErrorEstimate`, ``value``: half its final bracket, method
    ``"bisection"``; ``"none"`` without an onset or at a fold).  Its provenance: ``n`` is
    ``ns`` and ``model`` None (no shell model); ``options``: the call's (start, stop,
    step, tol, stop_at_onset, max_angle, max_folds)."""

    kind = "trace3d"
    version = 1
    codecs = {"ns": integer(1), "nz": integer(1), "param": parameter()}
    model = None  # (the provenance's model: none)

    scene: object
    params: dict
    param: str
    ns: int
    nz: int
    faces: str
    pressure: str
    points: list
    onset: dict | None
    crease: dict | None
    stopped: str
    seconds: float
    error: ErrorEstimate = field(default_factory=ErrorEstimate)
    folds: list = field(default_factory=list)
    path: list = field(default_factory=list)
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.ns


def _onset_error(onset: dict | None) -> ErrorEstimate:
    """The error bar of an onset's value: half its bracket where it was bisected."""
    if onset is None or onset.get("at_fold"):
        return ErrorEstimate()
    a, b = onset["bracket"]
    return ErrorEstimate(method="bisection", value=0.5 * (b - a))


def trace3d(scene="volvox", model=DEFAULT_MODEL, param: str = "k", start: float = 0.0,
            stop: float = 1.0, step: float = 0.25, *, n: int | None = None,
            params: dict | None = None, options=None, nz: int | None = None,
            faces: str = "intrinsic", pressure: str = "P1disc", tol: float = 1e-3,
            stop_at_onset: bool = False, progress: bool | None = False,
            max_angle: float = 20.0, max_folds: int | None = None,
            past_fold: float | None = None, **kw) -> Trace3D:
    """3D equilibria from ``param`` = start towards stop on one mesh of ``n`` x ``nz``
    elements (default DEFAULT_NS x DEFAULT_NZ) by pseudo-arclength continuation (steps
    of at most ``step`` in the parameter; round folds), at the scene parameters
    ``params``, with a point at each of start, start + step, ... up to stop where the
    curve passes it (the scene's checks at each: the curve ends before the first value
    outside the scene's range), the inertia at each point, and the first change from
    stable to unstable located by bisection to ``tol`` (or at the fold where it
    happens).  Ends at ``stop``, at the onset if ``stop_at_onset``, or where the
    continuation fails (``stopped``), or, with ``max_folds``, ``past_fold`` in the
    parameter (default one ``step``; 0: at the fold) past the last fold allowed (a
    branch turning back is otherwise followed until it leaves the interval).  At most
    MAX_TRACE_POINTS values.  ``model``: the shell model (default ``"large-bending"``,
    as every analysis) whose equilibrium starts the trace; the 3D body is the same
    whatever it is.  ``faces``: the faces' convention and ``pressure``: the pressure
    space, as for :func:`casshell.solve3d`; ``max_angle``: the largest turn (degrees)
    of the tangent in one step.  ``options``: the option keywords from ``nz`` on (but
    ``progress``) as one mapping.  (The parameters as the second argument or as
    keywords, and ``ns=`` for ``n``: deprecated.)"""
    md, ns, params, o = trace3d_input(scene, model, n, params, options, dict(
        nz=nz, faces=faces, pressure=pressure, tol=tol, stop_at_onset=stop_at_onset,
        max_angle=max_angle, max_folds=max_folds, past_fold=past_fold), kw)
    nz, faces, pressure, tol = o["nz"], o["faces"], o["pressure"], o["tol"]
    stop_at_onset, max_angle, max_folds, past_fold = (o["stop_at_onset"], o["max_angle"],
                                                      o["max_folds"], o["past_fold"])
    kw = {}
    t0 = time.perf_counter()
    ns = DEFAULT_NS if ns is None else ns
    nz = DEFAULT_NZ if nz is None else nz
    _check_mesh(ns, nz, False)
    _check_options(faces, pressure)
    for name, v in (("start", start), ("stop", stop), ("step", step), ("tol", tol),
                    ("max_angle", max_angle)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not math.isfinite(v):
            raise InputError(f"{name} must be a finite number, not {v!r}")
    if not (step > 0 and tol > 0) or not (stop > start):
        raise InputError("trace3d needs stop > start, a positive step and a positive tol")
    if max_folds is not None and (isinstance(max_folds, bool) or not isinstance(max_folds, int)
                                  or max_folds < 1):
        raise InputError(f"max_folds must be a positive integer or None, not {max_folds!r}")
    if past_fold is not None and (isinstance(past_fold, bool) or not isinstance(
            past_fold, (int, float, np.floating, np.integer)) or not past_fold >= 0
            or not math.isfinite(past_fold)):
        raise InputError(f"past_fold must be a finite number >= 0 or None, not {past_fold!r}")
    if not 0 < max_angle < 90:
        raise InputError(f"max_angle={max_angle!r} must lie in (0, 90) degrees")
    if (stop - start) / step > MAX_TRACE_POINTS:
        raise InputError(f"(stop - start) / step = {(stop - start) / step:.3g}: trace3d takes at "
                         f"most {MAX_TRACE_POINTS} steps (each a 3D solve of the mesh's size)")
    given = [*(params or {})] + [*kw]
    sc, p = _scene_and_params(scene, params, {**kw, param: start})
    if param not in sc.names:
        raise InputError(f"{param!r} is not a parameter of the scene {sc.name!r}")
    path = sc.path(p, param, sc.derived([*given, param]))
    n = int(math.floor((stop - start) / step + 1e-9))
    values = [start + step * i for i in range(n + 1)]
    if stop - values[-1] > 1e-9 * max(1.0, abs(stop)):
        values.append(stop)
    stopped = "stop value"
    for i, v in enumerate(values[1:], 1):  # the scene's checks at every value
        pv = path.values(v)
        try:
            sc.check(pv) if sc.check is not None else None
            sc.check_intrinsic(pv)
            sc.check_constriction(pv, model="3D")
        except InputError as exc:
            stopped = f"{param} = {v:.6g} is outside the scene's range: {exc}"
            values = values[:i]
            break
    sy = _system(sc, p, ns, nz, faces, pressure)
    st0 = equilibrium(sy, _start(sy, _shell_guess(sc, p, guess_models(md))))
    system = SolidPath(sy, path, st0.xfix)
    end = values[-1]
    span = max(end - start, step)
    cont = Continuer(system, mu_scale=span)
    first = system.state(np.append(st0.w, start), iterations=st0.iterations,
                         seconds=st0.seconds)
    first.negative = st0.n_negative
    rec = _Recorder(system, cont, path, param, values, tol, stop_at_onset, max_folds,
                    past_fold)
    with Progress(f"3D {sc.name} {param}", start, end, progress or None) as bar:
        rec.bar = bar
        rec.add(first, None, 0)
        fol = None
        if end > start and not rec.done:
            ds = step / span
            fol = cont.follow(first, 1.0, start, end, step=ds, max_step=ds,
                              min_step=MIN_STEP, max_points=4 * len(values) + 200,
                              max_angle=max_angle, on_point=rec.on_point)
            if fol.reason == "reached" and len(fol.states) >= 2:
                rec.segment(fol.states[-2], fol.states[-1], len(fol.folds))
                rec.path_state(fol.states[-1], fol.tangents[-1])
    if rec.reason:
        stopped = rec.reason
    elif fol is not None and fol.reason != "reached":
        stopped = f"continuation ended: {fol.reason}"
    folds = []
    for f in (fol.folds if fol is not None else []):
        s3 = system.state3d(f.state)
        folds.append({"value": float(f.state.w[-1]), "d": s3.d, "energy": s3.energy,
                      "smallest_stretch": s3.stretch, "after": rec.points_before(f.after)})
    return Trace3D(scene=sc, params=p, param=param, ns=ns, nz=nz, faces=faces,
                   pressure=pressure, points=rec.points, onset=rec.onset,
                   crease=_crease(rec.points), stopped=stopped, error=_onset_error(rec.onset),
                   seconds=time.perf_counter() - t0, folds=folds, path=rec.path,
                   options={"start": start, "stop": stop, "step": step, "tol": tol,
                            "stop_at_onset": stop_at_onset, "max_angle": max_angle,
                            "max_folds": max_folds}, versions=versions())


MIN_STEP = 1e-9  # the smallest arclength step: the folds of the 3D body are sharp in the
#                 continuation's metric (a local change of the face, d nearly constant),
#                 rounded at steps of 1e-6 to 1e-8 (Volvox, w = 0.7)


class _Recorder:
    """What :func:`trace3d` keeps of the followed curve: the points at the requested
    values crossed by each step (solved at the value from the step's ends), the
    continuation states, the onset."""

    def __init__(self, system, cont, spath, param, values, tol, stop_at_onset, max_folds,
                 past_fold=None):
        self.system, self.cont, self.spath, self.values = system, cont, spath, values
        self.param, self.max_folds = param, max_folds
        self.step = values[1] - values[0] if len(values) > 1 else math.inf
        self.past = self.step if past_fold is None else float(past_fold)
        self.fold_states, self.fold_values = [], []  # the folds passed so far
        self.tol, self.stop_at_onset = tol, stop_at_onset
        self.points, self.path, self.onset, self.reason = [], [], None, ""
        self.done = False
        self.last = None  # (value, State3D, number of folds before it) of the last point
        self.bar = None
        self._state_index = []  # the continuation state index at each point
        self._n_states = 0

    def points_before(self, state_index: int) -> int:
        return sum(1 for i in self._state_index if i < state_index)

    def path_state(self, st, tau) -> None:
        s3 = self.system.state3d(st)
        self.path.append({"value": float(st.w[-1]), "d": s3.d, "energy": s3.energy,
                          "smallest_stretch": s3.stretch,
                          "dvalue": None if tau is None else float(tau[-1])})
        self._n_states += 1

    def on_point(self, new, tau, out):
        self.fold_states = [f.state for f in out.folds]
        self.fold_values = [float(f.w[-1]) for f in self.fold_states]
        self.segment(out.states[-2], new, len(out.folds))
        self.path_state(new, tau)
        if (self.max_folds is not None and len(out.folds) >= self.max_folds
                and abs(float(new.w[-1]) - self.fold_values[self.max_folds - 1]) >= self.past
                and not self.reason):
            self.reason = f"{len(out.folds)} fold(s) passed (max_folds)"
        return self.reason or None

    def segment(self, a, b, folds: int) -> None:
        """The points at the requested values between states a and b (b's end included)."""
        if not self.path:
            self.path_state(a, None)
        ma, mb = float(a.w[-1]), float(b.w[-1])
        lo, hi = min(ma, mb), max(ma, mb)
        crossed = [v for v in self.values if lo <= v <= hi and v != ma]
        for v in sorted(crossed, reverse=mb < ma):
            if self.done:
                return
            if v == mb:
                st = b
            else:
                u = (v - ma) / (mb - ma)
                guess = a.w + u * (b.w - a.w)
                guess[-1] = v
                st = self.cont.solve_at(guess)
                if st is None:  # from the nearer end's state instead
                    near = a if abs(v - ma) <= abs(v - mb) else b
                    st = self.cont.fixed(near, v, derivative=False)
                if st is None:
                    self.reason = f"Newton did not converge at {self.param} = {v:.6g}"
                    self.done = True
                    return
                if st.kkt.J is None or st.kkt.Fmu is None:
                    st.kkt = self.system.evaluate(st.w, False)
            self.add(st, v, folds)

    def add(self, st, v, folds: int) -> None:
        v = float(st.w[-1]) if v is None else v
        if st.negative is None:
            st.negative = self.system.negative(st)
        s3 = self.system.state3d(st, st.negative)
        face = _face_minimum(s3)
        self.points.append({"value": float(v), "d": s3.d, "energy": s3.energy,
                            "n_negative": s3.n_negative, "smallest_stretch": s3.stretch, **face})
        self._state_index.append(self._n_states)
        if self.bar is not None:
            self.bar.update(v, f"{len(self.points)} points"
                            + ("" if self.onset is None else ", unstable"))
        last, self.last = self.last, (v, s3, folds)
        if (self.onset is None and s3.n_negative > 0 and last is not None
                and last[1].n_negative == 0):
            if last[2] == folds:  # one monotone piece: bisection in the parameter
                self.onset = _bisect(self.system.sy, self.spath, (last[0], last[1]), (v, s3),
                                     self.tol)
                self.system.forget()
            else:
                fold = self.fold_states[-1] if len(self.fold_states) > last[2] else None
                fd = None if fold is None else self.system.state3d(fold).d
                self.onset = {"value": 0.5 * (last[0] + v) if fold is None else float(fold.w[-1]),
                              "at_fold": True, "located": fold is not None,
                              "bracket": [float(last[0]), float(v)],
                              "d": 0.5 * (last[1].d + s3.d) if fd is None else fd,
                              "smallest_stretch": s3.stretch,
                              "mode": {"eigenvalue": None, "s": None, "xi": None}}
            if self.stop_at_onset:
                self.reason, self.done = "onset", True


def _mode_peak(st) -> dict:
    """Where the most negative eigenvector of the reduced Hessian at ``st`` peaks."""
    found = most_negative_mode(st)
    if found is None:
        return {"eigenvalue": None, "s": None, "xi": None,
                "why": "no negative eigenvalue, or the inertia undetermined"}
    lam, V = found
    sy = st.system
    amp = np.hypot(V[0::2, 0], V[1::2, 0]).reshape(sy.nJ, sy.nI).T
    i, j = np.unravel_index(int(np.argmax(amp)), amp.shape)
    return {"eigenvalue": float(lam[0]), "s": float(sy.s[i]), "xi": float(sy.xi[j])}


CREASE_STRETCH = 0.646  # the neo-Hookean creasing threshold in plane strain: the surface's
#                         compressive stretch at which a crease of any size lowers the
#                         energy (Hohlfeld & Mahadevan, Phys. Rev. Lett. 106, 105702, 2011)
BIOT_STRETCH = 0.544  # Biot's linear surface instability in plane strain (for comparison)


def _face_minimum(st) -> dict:
    """The smallest stretch along either face (:func:`casshell.solid.solve.face_stretches`),
    where it is, and the hoop stretch there (near 1: plane strain)."""
    fs = face_stretches(st)
    best = None
    for name in ("inner", "outer"):
        a = fs[name]["along"]
        i = int(np.nanargmin(a))
        if best is None or a[i] < best["face_stretch"]:
            best = {"face_stretch": float(a[i]), "face": name, "face_s": float(fs["s"][i]),
                    "face_hoop": float(fs[name]["hoop"][i])}
    return best


def _crease(points: list) -> dict | None:
    """Where the smallest face stretch first falls below :data:`CREASE_STRETCH`
    (interpolated linearly in the parameter between the points either side;
    ``at_start`` if it is below at the first point)."""
    if points and points[0]["face_stretch"] < CREASE_STRETCH:
        p = points[0]
        return {"value": p["value"], "d": p["d"], "face": p["face"], "face_s": p["face_s"],
                "threshold": CREASE_STRETCH, "at_start": True}
    for a, b in zip(points, points[1:]):
        if a["face_stretch"] >= CREASE_STRETCH > b["face_stretch"]:
            u = (a["face_stretch"] - CREASE_STRETCH) / (a["face_stretch"] - b["face_stretch"])
            return {"value": a["value"] + u * (b["value"] - a["value"]),
                    "d": a["d"] + u * (b["d"] - a["d"]), "face": b["face"], "face_s": b["face_s"],
                    "threshold": CREASE_STRETCH}
    return None


def _bisect(sy, path, lo, hi, tol) -> dict:
    """Bisection on the parameter between a stable (lo) and an unstable (hi) state;
    ``located`` is False where a solve failed or an inertia was undetermined before the
    bracket reached ``tol``."""
    (a, sa), (b, sb) = lo, hi
    located = True
    while b - a > tol:
        m = 0.5 * (a + b)
        if not a < m < b:
            break
        sy.set_params(path.values(m))
        wm = sa.w + (sb.w - sa.w) * (m - a) / (b - a)
        try:
            st = equilibrium(sy, sy.positions(wm, sa.xfix), wm[sy.n_free:])
        except SolverError:
            located = False
            break
        if st.n_negative < 0:
            located = False
            break
        if st.n_negative > 0:
            b, sb = m, st
        else:
            a, sa = m, st
    sy.set_params(path.values(b))
    try:
        peak = _mode_peak(sb)
    except Exception as exc:  # (ARPACK may not converge at a tiny eigenvalue)
        peak = {"eigenvalue": None, "s": None, "xi": None, "why": str(exc)[:200]}
    return {"value": float(0.5 * (a + b)), "bracket": [float(a), float(b)],
            "d": 0.5 * (sa.d + sb.d), "smallest_stretch": sb.stretch, "located": located,
            "mode": peak}
