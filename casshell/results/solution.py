"""One equilibrium, :class:`Solution` (and the :class:`Result` fields it shares).

A :class:`Solution` (one equilibrium) and a :class:`casshell.continuation.branch.BranchPoint`
(one point of a traced branch) share :class:`Result`: the headline ``energy`` and ``d``
are casshell's best estimates (the three-level extrapolation from nested meshes where it
exists), with their error bars in ``error`` (an :class:`ErrorEstimate`); the plain
second-order values on the mesh are ``energy_mesh`` and ``d_mesh``, next to the mesh
arrays they belong to.  The solver outcome is a :class:`Status` (solver and reason).

A result keeps the :class:`~casshell.problem.scene.Scene` and energy model it was
computed for (objects, so that custom scenes can be analysed further) and its options.
Files are JSON with ``format`` and ``version`` keys, no NaN or infinity tokens (written
as null), and loading ignores keys it does not know; a file that is not a casshell file,
claims a newer version or whose arrays do not fit its mesh is refused with an
:class:`~casshell.errors.InputError` naming the file and the problem.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..discrete.mesh import MeshSpec
from ..display import params_text, pm
from ..errors import InputError
from .jsonio import FORMAT_VERSION, _clean, _flag, _int, _num, _params, loading
from .base import ResultBase, _source_key, model_of, scene_of
from .records import ErrorEstimate, Reason, Result, Solver, Status

_NODAL = ("s", "rt", "zt", "psit")
_MIDPOINT = ("sm", "fs", "es", "ephi", "Ks", "Kphi", "eta")


#: the nodal arrays of ``Solution.contact``, by the names they are saved under
_CONTACT_NODAL = {"pressure": "contact_pressure", "nodal_pressure": "contact_nodal_pressure"}


def _nodal_or_none(data: dict, key: str, n: int, source: str):
    """An optional nodal array of a saved solution (n + 1 values), or None."""
    if data.get(key) is None:
        return None
    out = np.asarray([_num(v) for v in data[key]], dtype=float)
    if out.shape != (n + 1,):
        raise InputError(f"{source}: {key} has {out.size} values, the mesh n = {n} needs {n + 1}")
    return out


@dataclass(kw_only=True, repr=False, eq=False)
class Solution(Result, ResultBase):
    """An equilibrium of a scene under an energy model (see :class:`Result`).

    Nodal arrays (``s``, the undeformed arclength of the nodes): ``rt, zt, psit``.
    Midpoint arrays (``sm``): ``fs`` and the strains ``es, ephi, Ks, Kphi`` and ``eta``
    (eq:EsEphi, eq:KsKphi, eq:eta).  ``d`` is the displacement of the ``s = 0`` end
    with the ``s = L`` end held (docs/model.md).  ``scene`` and ``model`` are the
    objects solved; ``status`` the solver's outcome; ``message`` what a user should
    know (warnings, why there is no error bar, several equilibria).
    ``other_equilibria``: equilibria the nested coarse solves found other than this one
    (``{"n", "energy", "d", "lower_energy"}``, mesh values on their meshes); where
    there are several, :func:`casshell.trace` finds them all."""

    kind: ClassVar[str] = "solution"
    version: ClassVar[int] = FORMAT_VERSION

    scene: Any
    model: Any
    params: dict
    n: int
    s: np.ndarray
    rt: np.ndarray
    zt: np.ndarray
    psit: np.ndarray
    sm: np.ndarray
    fs: np.ndarray
    es: np.ndarray
    ephi: np.ndarray
    Ks: np.ndarray
    Kphi: np.ndarray
    eta: np.ndarray
    status: Status = Status(Solver.NEWTON, Reason.CONVERGED)
    mesh: Any = None  # the MeshSpec
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    message: str = ""
    other_equilibria: tuple = ()
    #: with contact: the deformed thickness h0 at the nodes, and ``contact``: the spec,
    #: the contact pressure at the nodes (force per unit area of the deformed
    #: midsurface; ``pressure`` smoothed in s over ``pressure_width``, which converges
    #: with the mesh, ``nodal_pressure`` each node's ring forces over its area, which
    #: does not), the gaps in contact with their ring forces, the total force
    thickness: np.ndarray | None = None
    contact: dict | None = None

    @property
    def scene_name(self) -> str:
        return self.scene.name

    @property
    def solve_seconds(self) -> float:
        return self.seconds

    def summary(self) -> dict:
        """The scalar results as a JSON-ready dict (headline values first)."""
        return _clean({
            "energy": self.energy, "d": self.d, "error": self.error.to_dict(),
            "energy_mesh": self.energy_mesh, "d_mesh": self.d_mesh,
            "energy_split_mesh": dict(self.energy_split_mesh),
            "scene": self.scene.name, **_source_key(self.scene, self.model),
            "model": self.model.name, "params": dict(self.params),
            "n": self.n, "mesh": _mesh_dict(self.mesh),
            "converged": self.converged, "status": self.status.to_dict(),
            "iterations": self.iterations, "seconds": self.seconds,
            "max_abs_eta": float(np.max(np.abs(self.eta))) if len(self.eta) else 0.0,
            "stationarity": self.stationarity, "n_negative": self.n_negative,
            "stable": self.stable, "other_equilibria": [dict(o) for o in self.other_equilibria],
            "self_intersects": self.self_intersects, "interpenetrates": self.interpenetrates,
            "min_gap": self.min_gap, "message": self.message, "options": dict(self.options),
            "versions": dict(self.versions),
            **({} if self.contact is None else {"contact": {
                k: v for k, v in self.contact.items() if k not in _CONTACT_NODAL}}),
        })

    def to_dict(self) -> dict:
        out = self.summary()
        out = {"format": "casshell.solution", "version": FORMAT_VERSION, **out}
        for k in _NODAL + _MIDPOINT:
            out[k] = _clean(np.asarray(getattr(self, k)))
        if self.thickness is not None:
            out["thickness"] = _clean(np.asarray(self.thickness))
        if self.contact is not None:
            for key, name in _CONTACT_NODAL.items():
                if self.contact.get(key) is not None:
                    out[name] = _clean(np.asarray(self.contact[key]))
        return out

    @classmethod
    def from_dict(cls, data: dict, scene=None, model=None, source: str = "data") -> "Solution":
        with loading(source, "solution"):
            if not isinstance(data, dict):
                raise TypeError(f"a solution is an object, not {type(data).__name__}")
            n = _int(data["n"], "n", 1)
            arrays = {k: np.asarray([_num(v) for v in data[k]], dtype=float)
                      for k in _NODAL + _MIDPOINT}
            for k in _NODAL:
                if arrays[k].shape != (n + 1,):
                    raise InputError(f"{source}: {k} has {arrays[k].size} values, the mesh "
                                     f"n = {n} needs {n + 1}")
            for k in _MIDPOINT:
                if arrays[k].shape != (n,):
                    raise InputError(f"{source}: {k} has {arrays[k].size} values, the mesh "
                                     f"n = {n} needs {n}")
            mesh = data.get("mesh")
            sc = scene_of(data["scene"], scene, data.get("scene_source"))
            return cls(
                scene=sc, model=model_of(data["model"], model, data.get("model_source")),
                params=_params(data["params"], sc), n=n, **arrays,
                energy=_num(data["energy"]), d=_num(data["d"]),
                error=ErrorEstimate.from_dict(data.get("error")),
                energy_mesh=_num(data.get("energy_mesh")), d_mesh=_num(data.get("d_mesh")),
                energy_split_mesh={k: _num(v) for k, v in data.get("energy_split_mesh", {}).items()},
                converged=_flag(data["converged"], "converged"),
                status=Status.from_dict(data["status"]),
                iterations=_int(data.get("iterations", 0), "iterations"),
                seconds=_num(data.get("seconds", 0.0)),
                stationarity=_num(data.get("stationarity")),
                self_intersects=bool(data.get("self_intersects", False)),
                interpenetrates=bool(data.get("interpenetrates", False)),
                min_gap=_num(data.get("min_gap")),
                n_negative=_int(data.get("n_negative", -1), "n_negative", -1),
                other_equilibria=tuple(_other(o) for o in data.get("other_equilibria", ())),
                mesh=MeshSpec(**mesh) if isinstance(mesh, dict) else MeshSpec(),
                options=dict(data.get("options", {})), versions=dict(data.get("versions", {})),
                message=str(data.get("message", "")),
                thickness=_nodal_or_none(data, "thickness", n, source),
                contact=None if data.get("contact") is None else {
                    **dict(data["contact"]),
                    **{key: _nodal_or_none(data, name, n, source)
                       for key, name in _CONTACT_NODAL.items()}})

    def __repr__(self) -> str:
        e = self.error
        return (f"Solution({self.scene.name}, {self.model.name}, n={self.n}, "
                f"E={self.energy:.10g} ± {e.energy:.1e}, d={self.d:.10g} ± {e.d:.1e}, "
                f"{self.status}, {self.seconds * 1e3:.1f} ms)")

    def _display_rows(self) -> list[tuple[str, str]]:
        e = self.error
        stab = {0: "stable"}.get(self.n_negative, "not computed" if self.n_negative < 0
                                 else f"unstable ({self.n_negative} negative eigenvalues)")
        rows = [("scene, model", f"{self.scene.name}, {self.model.name}"),
                ("parameters", params_text(self.scene, self.params)),
                ("energy E", pm(self.energy, e.energy, 10)), ("d", pm(self.d, e.d, 10)),
                ("stability", stab), ("mesh", f"n = {self.n} (error bars: {e.method})"),
                ("status", str(self.status))]
        if self.contact is not None:
            rows.append(("contact", f"{self.contact.get('in_contact', 0)} node(s), force "
                                    f"{self.contact.get('force', 0.0):.4g}"))
        return rows


def _other(o: dict) -> dict:
    """One entry of ``other_equilibria`` read back."""
    return {"n": int(o["n"]), "energy": _num(o["energy"]), "d": _num(o["d"]),
            "lower_energy": bool(o.get("lower_energy", False))}


def _mesh_dict(mesh) -> dict | None:
    return None if mesh is None else dict(vars(mesh))
