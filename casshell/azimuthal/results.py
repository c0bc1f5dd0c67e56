"""The results of the non-axisymmetric stability analyses (:mod:`casshell.azimuthal.api`):
:class:`Stability` (the modes of one equilibrium) and :class:`BranchStability` (the
modes along a branch), each a :class:`~casshell.results.ResultBase` (saved and loaded
as ``casshell.stability`` and ``casshell.branchstability`` files).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..display import params_text, pm
from ..results import ErrorEstimate, ResultBase
from ..results.fields import Codec, integer, records
from .spectrum import ModeSpectrum
from .system import ModeSystem

__all__ = ["Stability", "BranchStability"]


@dataclass(kw_only=True, eq=False)
class Stability(ResultBase):
    """The spectra of the modes m of an axisymmetric equilibrium (``modes``: one
    :class:`ModeSpectrum` per m), with its scene, model, parameters and mesh:
    ``stable`` if no mode has a negative eigenvalue; ``critical_m`` the mode with the
    smallest eigenvalue among those that have a negative one (None if stable);
    ``energy`` the energy of the equilibrium solved again on the modes' discretisation
    (``energy_solution``: the solution's own, on its mesh), its error bar in ``error``
    (method ``"against-best"``: the difference from the equilibrium's best estimate,
    extrapolated from nested meshes, plus that estimate's error bar; ``"none"`` where the
    equilibrium has none, or the modes' discretisation moved the parameter; the
    eigenvalues are those of one mesh, with no error bar); ``options``:
    the call's (modes, eigenvalues, n); ``system`` the :class:`ModeSystem` examined (not
    saved: None for a loaded result)."""

    kind = "stability"
    version = 1
    codecs = {"modes": records(ModeSpectrum), "n_negative_axisymmetric": integer(-1)}
    derived = ("stable", "critical_m")

    scene: object
    model: object
    params: dict
    n: int
    modes: list
    energy: float
    energy_solution: float
    n_negative_axisymmetric: int
    error: ErrorEstimate = field(default_factory=ErrorEstimate)
    seconds: float = 0.0
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    system: ModeSystem | None = field(default=None, repr=False, compare=False)

    @property
    def stable(self) -> bool:
        return all(sp.n_negative == 0 for sp in self.modes)

    @property
    def critical_m(self) -> int | None:
        bad = [sp for sp in self.modes if sp.n_negative > 0]
        return min(bad, key=lambda sp: sp.eigenvalues[0]).m if bad else None

    def _verdict(self) -> str:
        if self.stable:
            return "stable"
        bad = [sp.m for sp in self.modes if sp.n_negative > 0]
        return f"unstable in m = {', '.join(map(str, bad))} (critical m = {self.critical_m})"

    def __repr__(self) -> str:
        ms = [sp.m for sp in self.modes]
        low = ", ".join(f"m={sp.m}: {sp.smallest_elastic:.3g}" for sp in self.modes[:6])
        return (f"Stability({self.scene.name}, {self.model.name}, "
                f"{params_text(self.scene, self.params, '=')}, n={self.n}, "
                f"E={pm(self.energy, self.error.energy, 10)}, {self._verdict()}, "
                f"modes {min(ms, default=0)}..{max(ms, default=0)}, smallest eigenvalues "
                f"{low}{', ...' if len(self.modes) > 6 else ''})")

    def _display_rows(self) -> list[tuple[str, str]]:
        rows = [("scene, model", f"{self.scene.name}, {self.model.name}"),
                ("parameters", params_text(self.scene, self.params)),
                ("energy E", pm(self.energy, self.error.energy, 10)),
                ("verdict", self._verdict()),
                ("axisymmetric", {0: "stable", -1: "not computed"}.get(
                    self.n_negative_axisymmetric,
                    f"{self.n_negative_axisymmetric} negative eigenvalue(s)"))]
        rows += [(f"mode m = {sp.m}", f"smallest eigenvalue {sp.smallest_elastic:.4g}, "
                                      f"{sp.n_negative} negative") for sp in self.modes]
        return rows


def _keyed(d):
    """A dict keyed by m read back (JSON's keys are strings), or None."""
    return None if d is None else {int(m): v for m, v in d.items()}


def _read_rows(v, kw, name) -> list:
    if not isinstance(v, list) or not all(isinstance(r, dict) for r in v):
        raise TypeError(f"{name} must be a list of objects")
    return [{**r, **{k: _keyed(r[k]) for k in ("lowest", "negative", "rigid") if k in r}}
            for r in v]


def _write_crossing(c):
    return None if c is None else {k: (v.to_dict() if isinstance(v, ErrorEstimate) else v)
                                   for k, v in c.items()}


def _read_crossing(c, kw, name):
    if c is None:
        return None
    if not isinstance(c, dict):
        raise TypeError(f"{name} must be an object or null")
    return {**c, **({"error": ErrorEstimate.from_dict(c["error"])} if "error" in c else {})}


_CROSSING = Codec(lambda c, r: _write_crossing(c), _read_crossing)


@dataclass(kw_only=True, eq=False)
class BranchStability(ResultBase):
    """The modes of every point of a branch (:func:`stability_along`): per point
    (``points``) its parameter value, d, axisymmetric inertia, and per m the smallest
    elastic eigenvalue (the rigid motions left out; ``lowest``), the number of negative
    eigenvalues (``negative``) and the largest rigid-motion Rayleigh quotient
    (``rigid``); ``first``: the first point where a mode m >= 1 has a negative
    eigenvalue, with m and the k (``value``) and d where that mode's smallest
    eigenvalue crosses zero (linear interpolation from the point before; its
    ``error``, an :class:`~casshell.results.ErrorEstimate` of method ``"bracket"``:
    the bracket's width in the parameter, ``value``, and in d), or None;
    ``first_on_stable`` the same among the axisymmetrically stable points;
    ``m0_matches``: mode 0's inertia is the axisymmetric one wherever it is examined,
    except beside a fold (within MOVE_LIMIT of its parameter value; None if mode 0 was
    not examined), ``m0_mismatches`` the points where it is not.  A point where the
    modes' discretisation has no equilibrium nearby (:func:`system_of`) is not
    examined: its ``lowest`` and ``negative`` are None and ``why`` says why;
    ``unexamined`` counts them.  ``branch``: the branch examined (not saved: None for a
    loaded result; its scene, model, params, n and param are kept)."""

    kind = "branchstability"
    version = 1
    codecs = {"points": Codec(lambda v, r: list(v), _read_rows), "first": _CROSSING,
              "first_on_stable": _CROSSING, "unexamined": integer(0)}

    scene: object
    model: object
    params: dict
    n: int
    param: str
    modes: list
    points: list
    first: dict | None
    first_on_stable: dict | None
    m0_matches: bool | None
    m0_mismatches: list
    unexamined: int
    seconds: float = 0.0
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    branch: object = field(default=None, repr=False, compare=False)
