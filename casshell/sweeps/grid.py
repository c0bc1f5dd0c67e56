"""Grids of a sweep and its tasks: what one task computes, and the key it is stored by.

A sweep traces one parameter (``trace="k"``, from ``start`` to ``stop``) at every point
of a grid of other parameters (``over={"w": [...], "t": [...]}``), for one or more
models.  Each (model, grid point) is one :class:`TaskSpec`; its key is a hash of
everything that determines its result (scene, model, parameters, traced range and its
output grid, mesh, trace options) and of the casshell version, so that a rerun finds
the tasks already done and a new version recomputes them.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import asdict, dataclass
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError

__all__ = ["parse_range", "TaskSpec", "grid_tasks", "MODELS_BOTH"]

MODELS_BOTH = ("classical", "large-bending")


def parse_range(text: str, what: str = "range") -> tuple[str, list[float]]:
    """``"w=0.2:0.9:0.025"`` (inclusive of both ends) or ``"w=0.3,0.5,0.8"`` ->
    ``("w", [values])``; InputError naming the problem otherwise."""
    if "=" not in text:
        raise InputError(f"{what} {text!r} must look like name=start:stop:step or "
                         f"name=v1,v2,...")
    name, spec = (part.strip() for part in text.split("=", 1))
    if not name:
        raise InputError(f"{what} {text!r} has no parameter name")
    try:
        if ":" in spec:
            parts = [float(v) for v in spec.split(":")]
            if len(parts) != 3:
                raise ValueError
            a, b, step = parts
            if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(step)) or step <= 0:
                raise InputError(f"{what} {text!r}: start, stop finite and step > 0")
            count = int(math.floor((b - a) / step + 1e-9)) + 1
            if count < 1:
                raise InputError(f"{what} {text!r}: stop is below start")
            if count > 100000:
                raise InputError(f"{what} {text!r}: {count} values (at most 100000)")
            values = [round(a + i * step, 12) for i in range(count)]
        else:
            values = [float(v) for v in spec.split(",") if v.strip()]
    except InputError:
        raise
    except ValueError:
        raise InputError(f"{what} {text!r}: values must be numbers") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise InputError(f"{what} {text!r}: no finite values")
    if len(set(values)) != len(values):
        raise InputError(f"{what} {text!r}: repeated values")
    return name, values


@dataclass(frozen=True)
class TaskSpec:
    """One trace of a sweep: ``model`` at the grid point ``point`` (swept parameter ->
    value), the other parameters ``fixed``, ``param`` from ``start`` to ``stop``, the
    equilibria reported at ``values`` (the output grid of the traced parameter)."""

    scene: str
    model: str
    param: str
    start: float
    stop: float
    values: tuple
    point: tuple  # ((name, value), ...) in the order of the sweep's dimensions
    fixed: tuple = ()  # ((name, value), ...)
    n: int = 400
    trace_options: tuple = ()  # ((name, value), ...) TraceOptions fields
    version: str = ""
    keep_states: bool = False

    @property
    def params(self) -> dict:
        return {**dict(self.fixed), **dict(self.point)}

    def key(self) -> str:
        """The task's identity: a hash of its inputs and the casshell version."""
        data = asdict(self)
        text = json.dumps(data, sort_keys=True, default=float)
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def label(self) -> str:
        pt = ", ".join(f"{k}={v:g}" for k, v in self.point)
        return f"{self.model} {pt}"


def grid_tasks(scene: str, models: Sequence[str], param: str, start: float, stop: float,
               values: Sequence[float], over: Mapping[str, Sequence[float]],
               fixed: Mapping[str, float], n: int, trace_options: Mapping,
               version: str, keep_states: bool = False) -> list[TaskSpec]:
    """Every (model, grid point) of the sweep, models outermost, the last swept
    parameter fastest."""
    names = list(over)
    out = []
    for model in models:
        for combo in itertools.product(*(over[k] for k in names)):
            out.append(TaskSpec(scene=scene, model=model, param=param, start=float(start),
                                stop=float(stop), values=tuple(float(v) for v in values),
                                point=tuple(zip(names, (float(v) for v in combo))),
                                fixed=tuple(sorted((k, float(v)) for k, v in fixed.items())),
                                n=int(n), trace_options=tuple(sorted(trace_options.items())),
                                version=version, keep_states=bool(keep_states)))
    return out


def output_values(start: float, stop: float, step: float | None) -> np.ndarray:
    """The output grid of the traced parameter, start to stop inclusive."""
    step = 0.25 if step is None else float(step)
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"the output step of the traced parameter must be > 0, not {step!r}")
    count = int(math.floor(abs(stop - start) / step + 1e-9)) + 1
    if count > 100000:
        raise InputError(f"the output grid of the traced parameter has {count} values "
                         f"(at most 100000): use a larger step")
    sign = 1.0 if stop >= start else -1.0
    return np.round(start + sign * step * np.arange(count), 12)
