"""The shell theories against a 3D result (:func:`casshell.solid.compare_shells`): a
:class:`ShellComparison`, on the result base (saved and loaded as
``casshell.shellcomparison`` files), with one :class:`ShellRow` per shell model."""
from __future__ import annotations

from dataclasses import dataclass, field, fields

from ..results import ErrorEstimate, ResultBase, _flag, _num
from ..results.fields import Codec

__all__ = ["ShellComparison", "ShellRow"]


@dataclass(kw_only=True)
class ShellRow:
    """One shell theory against the 3D body: its best ``d`` and ``energy`` with their
    error bars (``error``: the shell solution's own), their differences from the 3D
    values (``d_minus_3d``, ``energy_minus_3d``) with those differences' error bars
    (``difference``: method ``"sum"``, the shell's and the 3D's added), the largest
    distance between the midlines (the shell's against the image of zeta = 0) and
    whether the shell solve converged.  Read as the dict it replaces too: ``row["d"]``,
    and ``d_error``, ``energy_error``, ``d_bar``, ``energy_bar``."""

    model: str
    d: float
    energy: float
    error: ErrorEstimate
    d_minus_3d: float
    energy_minus_3d: float
    difference: ErrorEstimate
    midline_distance: float
    converged: bool

    _OLDER = {"d_error": ("error", "d"), "energy_error": ("error", "energy"),
              "d_bar": ("difference", "d"), "energy_bar": ("difference", "energy")}

    def __getitem__(self, key: str):
        if key in self._OLDER:
            where, what = self._OLDER[key]
            return getattr(getattr(self, where), what)
        if key in {f.name for f in fields(self)}:
            return getattr(self, key)
        raise KeyError(key)

    def to_dict(self) -> dict:
        return {f.name: (getattr(self, f.name).to_dict() if f.type == "ErrorEstimate"
                         else getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> "ShellRow":
        return cls(model=str(data["model"]), d=_num(data["d"]), energy=_num(data["energy"]),
                   error=ErrorEstimate.from_dict(data["error"]),
                   d_minus_3d=_num(data["d_minus_3d"]),
                   energy_minus_3d=_num(data["energy_minus_3d"]),
                   difference=ErrorEstimate.from_dict(data["difference"]),
                   midline_distance=_num(data["midline_distance"]),
                   converged=_flag(data["converged"], "converged"))


def _read_rows(v, kw, name) -> dict:
    if not isinstance(v, dict) or not all(isinstance(r, dict) for r in v.values()):
        raise TypeError(f"{name} must be an object of objects")
    return {str(k): ShellRow.from_dict(r) for k, r in v.items()}


@dataclass(kw_only=True, eq=False)
class ShellComparison(ResultBase):
    """The shell theories against a 3D result at its parameters: the 3D ``d3`` and
    ``energy3`` with their error bars ``error3`` (the 3D result's), its mesh
    (``mesh3``: ns, nz, faces, pressure) and per shell model a :class:`ShellRow`
    (``shells``).  Read as the dict it replaces too: ``c["classical"]``, ``c["d3"]``,
    ``c["d3_error"]``, ``c["energy3_error"]``.  Its provenance: ``n`` is the shell
    solves' mesh, ``model`` None (several; ``options``: the models compared)."""

    kind = "shellcomparison"
    version = 1
    codecs = {"shells": Codec(lambda v, r: {k: row.to_dict() for k, row in v.items()},
                              _read_rows)}
    model = None  # (the provenance's model: none; the rows name theirs)

    scene: object
    params: dict
    n: int
    d3: float
    energy3: float
    error3: ErrorEstimate
    mesh3: dict
    shells: dict
    seconds: float = 0.0
    options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)

    def __getitem__(self, key: str):
        if key in self.shells:
            return self.shells[key]
        older = {"d3": self.d3, "energy3": self.energy3, "d3_error": self.error3.d,
                 "energy3_error": self.error3.energy}
        if key in older:
            return older[key]
        raise KeyError(key)
