"""The named parameters of a scene (:mod:`casshell.problem.scene`): :class:`Param` (a
parameter's default, documentation and allowed range), :class:`ParameterPath` (the
parameter vector as one parameter varies, the derived ones following it, and its exact
direction), and the helpers of :meth:`Scene.resolve <casshell.problem.scene.Scene.resolve>`'s
messages and checks."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from ..errors import InputError

__all__ = ["Param", "ParameterPath"]


def _short(x, width: int = 40) -> str:
    """A value for a message, its middle cut when long (a 400-digit integer)."""
    t = str(x)
    return t if len(t) <= width else f"{t[:16]}...{t[-8:]} ({len(t)} characters)"


def _same(a, b) -> bool:
    """Whether two given values of one parameter agree (as numbers where they are)."""
    try:
        return a is b or float(a) == float(b)
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class Param:
    """A named numeric parameter of a scene, with its default and allowed range.

    ``lower``/``upper`` are exclusive bounds unless ``*_closed`` is set; ``None``
    means unbounded.  A ``default`` of ``None`` means "derived from the other
    parameters" (the scene's ``derive`` function fills it in).
    """

    name: str
    default: float | None
    doc: str
    lower: float | None = None
    upper: float | None = None
    lower_closed: bool = False
    upper_closed: bool = False

    def allowed(self) -> str:
        lo = "" if self.lower is None else f"{self.lower:g} {'<=' if self.lower_closed else '<'} "
        hi = "" if self.upper is None else f" {'<=' if self.upper_closed else '<'} {self.upper:g}"
        return f"{lo}{self.name}{hi}" if (lo or hi) else "any finite value"

    def check(self, value: float) -> None:
        ok = True
        if self.lower is not None:
            ok &= value >= self.lower if self.lower_closed else value > self.lower
        if self.upper is not None:
            ok &= value <= self.upper if self.upper_closed else value < self.upper
        if not ok:
            raise InputError(f"parameter {self.name}={value:g} is out of range: need {self.allowed()}")


class ParameterPath:
    """The parameters of a scene as one of them, ``param``, varies with the others held,
    except the ``derived`` ones, which the scene's ``derive`` recomputes at every value
    (Volvox: ``sf = s0`` unless ``sf`` was given, so a trace in ``s0`` moves the
    contraction with the bend).  ``vector(mu)`` is the parameter vector at ``param =
    mu`` and ``direction(mu)`` its derivative with respect to mu: the unit vector of
    ``param`` plus the derivatives of the derived parameters, exact (CasADi
    differentiates ``derive``; a ``derive`` that CasADi cannot trace is differentiated by
    central differences).  ``scene``: a :class:`~casshell.problem.scene.Scene`."""

    def __init__(self, scene, p: Mapping[str, float], param: str, derived=()):
        if param not in scene.names:
            raise InputError(f"{param!r} is not a parameter of scene {scene.name!r}")
        self.scene, self.param, self.derived = scene, param, tuple(derived)
        self.p = {k: float(v) for k, v in p.items()}
        self.index = scene.names.index(param)
        self._base = scene.vector(self.p)
        self._unit = np.zeros(len(scene.names))
        self._unit[self.index] = 1.0
        self._slopes = None  # mu -> d(derived)/dmu, built on first use

    def values(self, mu: float) -> dict[str, float]:
        """The parameters at ``param = mu`` (not validated: a trace may step past a bound)."""
        out = {**self.p, self.param: float(mu)}
        if self.derived:
            new = self.scene.derive(dict(out))
            out.update({k: float(new[k]) for k in self.derived})
        return out

    def vector(self, mu: float) -> np.ndarray:
        if not self.derived:
            v = self._base.copy()
            v[self.index] = mu
            return v
        return self.scene.vector(self.values(mu))

    def direction(self, mu: float) -> np.ndarray:
        if not self.derived:
            return self._unit
        out = self._unit.copy()
        out[[self.scene.names.index(k) for k in self.derived]] = self._slope(float(mu))
        return out

    def _slope(self, mu: float) -> np.ndarray:
        if self._slopes is None:
            try:
                x = ca.SX.sym("mu")
                new = self.scene.derive({**self.p, self.param: x})
                expr = ca.vertcat(*[ca.SX(new[k]) for k in self.derived])
                jac = ca.densify(ca.jacobian(expr, x))
                f = ca.Function("derived_slope", [x], [jac])
                if ca.depends_on(jac, x):
                    self._slopes = lambda m: np.asarray(f(m), dtype=float).ravel()
                else:  # derived parameters linear in mu (or not depending on it)
                    const = np.asarray(f(0.0), dtype=float).ravel()
                    self._slopes = lambda m: const
            except Exception:  # a derive written for numbers only: central differences
                def fd(m):
                    h = 1e-6 * max(1.0, abs(m))
                    hi, lo = self.values(m + h), self.values(m - h)
                    return np.array([(hi[k] - lo[k]) / (2 * h) for k in self.derived])
                self._slopes = fd
        return self._slopes(mu)
