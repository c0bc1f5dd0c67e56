"""How a trace runs: :class:`TraceOptions` (checked on construction), shared by the
traces (:mod:`casshell.continuation.trace`) and the branches that record them."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Mapping

from ..discrete.mesh import MeshSpec
from ..errors import InputError
from ..problem.arguments import largest_mode

__all__ = ["TraceOptions", "METHODS", "trace_options"]

METHODS = ("arclength", "natural")


@dataclass(frozen=True)
class TraceOptions:
    """How a trace runs (checked on construction).

    Attributes
    ----------
    method : {"arclength", "natural"}
        Pseudo-arclength continuation of the KKT equations (default), or
        natural-parameter continuation by the same core (Newton at fixed parameter
        values, one mesh; stops at a fold).
    step, max_step : float or None
        First and largest step: normalised arclength for ``"arclength"`` (parameter
        change over |stop - start| combined with the RMS change of the shape; defaults
        0.01 and 0.04), the parameter for ``"natural"`` (defaults 2 % and 10 % of the
        span).
    min_step : float
        The step below which a trace gives up.
    max_points : int
        Most points of a trace.
    max_angle : float
        Largest turn of the tangent per step, degrees (guards against branch jumping).
    eigenvalues : bool
        Compute every point's smallest eigenvalue of the reduced Hessian in the L2
        metric of the surface (``min_eig``; it converges with the mesh and goes to zero
        at folds).  By default it is computed only at the folds and the points beside
        them; stability (``n_negative``, from the inertia) is computed everywhere.
    shapes : bool
        Keep each point's unknowns (needed to analyse the branch).
    progress : bool, None or callable
        Show a progress line (None: when stderr is a terminal), or call
        ``progress(value, note)`` at every point instead (:mod:`casshell.progress`).
    constriction_margin : float
        Large-bending traces stop where max|eta| reaches ``1 - constriction_margin``.
    mesh : MeshSpec
        Where the nodes go.
    modes : int or None
        Also examine every point's stability against non-axisymmetric modes
        m = 0 ... ``modes`` (an int, the largest m; ``range(0, M + 1)`` is converted to
        M) (:func:`casshell.stability_along`; contact-free branches of
        closed shells): ``branch.azimuthal`` holds the result.  None (default): not.
    levels : int or None
        Nested meshes n, n/2, n/4 (3, the default of ``"arclength"``): every point and
        fold is re-solved on the coarser meshes and extrapolated, with error bars, as
        :func:`casshell.solve` does (:mod:`casshell.continuation.levels`); 1: the plain
        one-mesh trace (the only choice, and the default, for ``"natural"``).
    """

    method: str = "arclength"
    step: float | None = None
    min_step: float = 1e-7
    max_step: float | None = None
    max_points: int = 5000
    max_angle: float = 20.0
    eigenvalues: bool = False
    shapes: bool = True
    progress: bool | None = None
    constriction_margin: float = 1e-3
    mesh: MeshSpec = MeshSpec()
    levels: int | None = None
    modes: int | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError(f"method must be one of {', '.join(METHODS)}, not {self.method!r}")
        for name in ("step", "max_step", "min_step"):
            v = getattr(self, name)
            if v is None and name != "min_step":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise InputError(f"trace option {name}={v!r} must be a positive finite number")
        if self.step is not None and self.step < self.min_step:
            raise InputError(f"step={self.step:g} is below min_step={self.min_step:g}")
        if self.step is not None and self.max_step is not None and self.step > self.max_step:
            raise InputError(f"step={self.step:g} exceeds max_step={self.max_step:g}")
        if isinstance(self.max_points, bool) or not isinstance(self.max_points, int) or self.max_points < 2:
            raise InputError(f"max_points={self.max_points!r} must be an integer >= 2")
        if not (isinstance(self.max_angle, (int, float)) and 0 < self.max_angle < 90):
            raise InputError(f"max_angle={self.max_angle!r} must lie in (0, 90) degrees")
        if not (isinstance(self.constriction_margin, (int, float))
                and 0 < self.constriction_margin < 0.5):
            raise InputError("constriction_margin must lie in (0, 0.5)")
        if not isinstance(self.mesh, MeshSpec):
            raise InputError("mesh must be a casshell.MeshSpec")
        if self.levels is not None and (isinstance(self.levels, bool) or self.levels not in (1, 2, 3)):
            raise InputError(f"levels={self.levels!r} must be 1 (one mesh), 2 or 3 (nested meshes)")
        if self.modes is not None:  # (0, 1, ..., M as a range or list: converted to M)
            object.__setattr__(self, "modes", largest_mode(self.modes))
        if self.nested_levels > 1 and self.method != "arclength":
            raise InputError("nested levels need method='arclength' (use levels=1 with 'natural')")

    @property
    def nested_levels(self) -> int:
        """The number of nested meshes (``levels`` resolved)."""
        if self.levels is None:
            return 3 if self.method == "arclength" else 1
        return self.levels

    def to_dict(self) -> dict:
        out = asdict(self)
        out["mesh"] = dict(vars(self.mesh))
        return out

    @classmethod
    def from_dict(cls, data: Mapping) -> "TraceOptions":
        known = {f.name for f in fields(cls)}
        kw = {k: v for k, v in data.items() if k in known}
        if isinstance(kw.get("mesh"), Mapping):
            kw["mesh"] = MeshSpec(**kw["mesh"])
        return cls(**kw)


_OPTION_NAMES = {f.name for f in fields(TraceOptions)}


def trace_options(options, kw: dict) -> TraceOptions:
    """The options of a trace: ``options`` (a :class:`TraceOptions`, a mapping of its
    fields, or None) with the TraceOptions fields of ``kw`` (taken out of it) overriding;
    an unknown field is refused with an InputError naming it."""
    if options is None:
        options = TraceOptions()
    elif isinstance(options, Mapping):
        unknown = sorted(set(options) - _OPTION_NAMES)
        if unknown:
            raise InputError(f"options: unknown trace option(s) {', '.join(map(repr, unknown))} "
                             f"(TraceOptions fields: {', '.join(sorted(_OPTION_NAMES))})")
        options = TraceOptions(**options)
    elif not isinstance(options, TraceOptions):
        raise InputError(f"options must be a casshell.TraceOptions or a mapping of its "
                         f"fields, not {type(options).__name__}")
    given = {k: kw.pop(k) for k in list(kw) if k in _OPTION_NAMES}
    return replace(options, **given) if given else options
