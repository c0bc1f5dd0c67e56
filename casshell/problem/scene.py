"""Scenes: the undeformed midline, the intrinsic geometry and the named parameters.

A scene is a problem set-up (docs/model.md): an undeformed axisymmetric
midline ``(r, z, psi)(s)`` on ``[0, L]``, the intrinsic stretches and curvatures
``f0s, f0phi, k0s, k0phi`` as functions of ``s`` and of named numeric parameters
(one of them the thickness ``t``), and what happens at each end (a closed ``"pole"``
where ``r = 0``, or a ``"free"`` edge).

The midline and intrinsic functions are written with CasADi operations
(``casadi.tanh``, ``casadi.sin`` ...), which accept both floats and CasADi symbols,
so that one definition serves the NLP (where parameters are symbols and changing
them never rebuilds anything) and the numeric post-processing.

A scene's parameters (:class:`Param`) and the parameter vector along a trace
(:class:`ParameterPath`) are in :mod:`casshell.problem.params` (re-exported here).
"""
from __future__ import annotations

import difflib
import functools
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Mapping

import casadi as ca
import numpy as np

from ..errors import ConstrictionError, InputError
from ..kernels import HotMap
from ..numerics import parse_decimal, unique_sorted
from .params import Param, ParameterPath, _same, _short


__all__ = ["Param", "Scene", "ParameterPath", "POLE", "FREE", "T_MIN", "casadi_name"]

POLE = "pole"
FREE = "free"
#: the thinnest shell casshell solves: below it the bending energy (of order t^3) lies
#: within a few thousand rounding units of the stretching energy (of order t), so
#: nothing fixes the tangent angles and the "equilibria" are rounding noise (thinner
#: still, t = 1e-300, the bending energy underflows to zero)
T_MIN = 1e-6


def casadi_name(name: str) -> str:
    """A valid CasADi function name made from a scene or model name."""
    out = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")
    return out if out and out[0].isalpha() else "s_" + out


Midline = Callable[[object], tuple]
Intrinsic = Callable[[object, Mapping[str, object]], tuple]


@dataclass(frozen=True, eq=False)
class Scene:
    """An axisymmetric morphoelastic shell problem (see module docstring).

    Parameters
    ----------
    name
        Short identifier (``"volvox"``); the NLP cache is keyed on it.
    length
        Arclength ``L`` of the undeformed midline (lengths scaled by R).
    midline
        ``s -> (r, z, psi)`` of the undeformed midline, CasADi-compatible.
    intrinsic
        ``(s, p) -> (f0s, f0phi, k0s, k0phi)``; ``p`` maps parameter names to values.
    params
        The scene's parameters; ``t`` (thickness) is required.
    ends
        ``("pole" | "free", "pole" | "free")`` at ``s = 0`` and ``s = L``.
    aliases
        Other accepted names: ``alias -> (name, factor)`` meaning ``name = factor * alias``.
    derive
        Fills in parameters whose default is ``None`` from the others.
    check
        Extra consistency checks on the resolved parameters (raise :class:`InputError`).
    features
        ``p -> [(position, width), ...]`` of sharp intrinsic features (smoothed steps),
        used to concentrate mesh nodes and to check that a mesh resolves them.
    regions
        ``p -> [(name, start, end), ...]``: named ranges of s shown in plots (the
        Volvox bend region).
    label
        ``p -> str``: a short (LaTeX) label of a parameter point for plots; default:
        the parameters that differ from their defaults.
    """

    name: str
    length: float
    midline: Midline
    intrinsic: Intrinsic
    params: tuple[Param, ...]
    ends: tuple[str, str] = (POLE, POLE)
    aliases: Mapping[str, tuple[str, float]] = field(default_factory=dict)
    derive: Callable[[dict], dict] | None = None
    check: Callable[[dict], None] | None = None
    features: Callable[[Mapping[str, float]], list[tuple[float, float]]] | None = None
    description: str = ""
    regions: Callable[[Mapping[str, float]], list[tuple[str, float, float]]] | None = None
    label: Callable[[Mapping[str, float]], str] | None = None

    def __post_init__(self):
        names = [p.name for p in self.params]
        if "t" not in names:
            raise InputError(f"scene {self.name!r} has no thickness parameter 't'")
        if len(set(names)) != len(names):
            raise InputError(f"scene {self.name!r} has repeated parameter names")
        for end in self.ends:
            if end not in (POLE, FREE):
                raise InputError(f"scene end must be 'pole' or 'free', not {end!r}")
        if not (math.isfinite(self.length) and self.length > 0):
            raise InputError(f"scene length must be positive and finite, not {self.length!r}")
        try:
            self._numeric
        except Exception as exc:  # a user's function that CasADi cannot trace
            raise InputError(
                f"scene {self.name!r}: midline(s) must return (r, z, psi) and intrinsic(s, p) "
                f"(f0s, f0phi, k0s, k0phi), written with CasADi operations "
                f"(casadi.sin, casadi.tanh, ...): {exc}") from None
        for i, end in enumerate(self.ends):
            if end == POLE:
                r_end = float(self.midline(float(i * self.length))[0])
                if abs(r_end) > 1e-12:
                    raise InputError(
                        f"scene {self.name!r}: end {i} is a pole but r = {r_end:g} there, not 0")
        self._check_midline()

    def _check_midline(self) -> None:
        """The undeformed midline must be parametrised by arclength with tangent angle
        psi (r' = cos psi, z' = sin psi, eq:drz for the undeformed shape) and have r > 0
        away from its poles."""
        s = np.linspace(0.0, self.length, 2001)
        r, z, psi = self._mapped(s.size)(s[None, :], np.zeros(len(self.params)))[:3]
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(z)) and np.all(np.isfinite(psi))):
            raise InputError(f"scene {self.name!r}: the midline is not finite on [0, L]")
        h = s[1] - s[0]
        sm = 0.5 * (s[1:] + s[:-1])
        dr, dz = np.diff(r) / h, np.diff(z) / h
        pm = np.interp(sm, s, psi)
        err = max(np.max(np.abs(dr - np.cos(pm))), np.max(np.abs(dz - np.sin(pm))))
        if err > 1e-4:
            raise InputError(
                f"scene {self.name!r}: the midline is not parametrised by arclength with "
                f"tangent angle psi (|r' - cos psi|, |z' - sin psi| up to {err:.2g})")
        inner = r[1:-1] if self.ends == (POLE, POLE) else (r[1:] if self.ends[0] == POLE else
                                                          (r[:-1] if self.ends[1] == POLE else r))
        if np.any(inner <= 0):
            i = int(np.argmax(inner <= 0))
            raise InputError(f"scene {self.name!r}: the midline reaches the axis (r <= 0) "
                             f"inside [0, L], near s = {s[i + (1 if self.ends[0] == POLE else 0)]:.4g}")

    @property
    def closed(self) -> bool:
        """A closed shell: poles at both ends (the shells contact is on by default for)."""
        return all(end == POLE for end in self.ends)

    # ------------------------------------------------------------------ parameters
    @functools.cached_property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def defaults(self) -> dict[str, float | None]:
        return {p.name: p.default for p in self.params}

    def resolve(self, values: Mapping[str, object] | None = None, **kw) -> dict[str, float]:
        """Full, validated parameter dict from defaults and the given values.

        Unknown names, non-numbers, non-finite or out-of-range values and
        inconsistent combinations raise :class:`InputError` naming the parameter.
        """
        if values is not None and not isinstance(values, Mapping):
            raise InputError(f"params must be a mapping of names to values, not {type(values).__name__}")
        given = dict(values or {})
        for key, raw in kw.items():
            if key in given and not _same(given[key], raw):
                raise InputError(f"parameter {key} is given twice: {given[key]!r} in params "
                                 f"and {raw!r} as a keyword")
            given[key] = raw
        out = self.defaults()
        spec = {p.name: p for p in self.params}
        set_by: dict[str, str] = {}
        for key, raw in given.items():
            if key in spec:
                target, factor = key, 1.0
            elif key in self.aliases:
                target, factor = self.aliases[key]
            else:
                raise InputError(self._unknown(key))
            if isinstance(raw, str):  # as typed: 2, -0.5, 1e-3 (not 1_000, inf or nan)
                try:
                    value = parse_decimal(raw)
                except ValueError as exc:
                    raise InputError(f"parameter {key}={_short(raw)}: {exc}") from None
            else:
                try:
                    if isinstance(raw, (bool, np.bool_)):  # float(True) would be 1.0
                        raise TypeError
                    value = float(raw)
                except OverflowError:  # (an integer beyond a double: 10**400)
                    raise InputError(f"parameter {key}={_short(raw)} is too large for a "
                                     f"double") from None
                except (TypeError, ValueError):
                    raise InputError(f"parameter {key}={raw!r} is not a number") from None
            if not math.isfinite(value):
                raise InputError(f"parameter {key}={raw!r} is not finite")
            value = factor * value
            if target in set_by and out[target] != value:
                raise InputError(
                    f"parameters {set_by[target]} and {key} both set {target} and disagree")
            set_by[target] = key
            out[target] = value
        if self.derive is not None:
            out.update({k: v for k, v in self.derive(dict(out)).items() if out.get(k) is None})
        for p in self.params:
            if out[p.name] is None:
                raise InputError(f"parameter {p.name} has no value")
            p.check(out[p.name])
        if not out["t"] > 0:
            raise InputError(f"parameter t={out['t']:g} is out of range: the thickness must be > 0")
        if out["t"] < T_MIN:
            raise InputError(
                f"parameter t={out['t']:g} is below the thinnest shell casshell solves, "
                f"t >= {T_MIN:g}: the bending energy (of order t^3) would be lost in the "
                f"rounding of the stretching energy (of order t)")
        if self.check is not None:
            self.check(out)
        return {k: float(v) for k, v in out.items()}

    def derived(self, given=()) -> tuple[str, ...]:
        """The parameters with a derived default (``default`` None) that the names (or
        aliases) in ``given`` do not set: those the scene's ``derive`` fills in."""
        targets = {self.aliases[k][0] if k in self.aliases else k for k in given}
        return tuple(p.name for p in self.params if p.default is None and p.name not in targets)

    def path(self, p: Mapping[str, float], param: str, derived=()) -> "ParameterPath":
        """The parameter vector as ``param`` varies from the resolved parameters ``p``,
        the parameters ``derived`` following it (:class:`ParameterPath`)."""
        return ParameterPath(self, p, param, tuple(d for d in derived if d != param))

    def _unknown(self, key: str) -> str:
        known = list(self.names) + list(self.aliases)
        close = difflib.get_close_matches(key, known, n=1, cutoff=0.4)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return (f"unknown parameter {key!r} for scene {self.name!r}{hint} "
                f"(known: {', '.join(known)})")

    def vector(self, p: Mapping[str, float]) -> np.ndarray:
        """Parameter values in the scene's order (the NLP's parameter layout)."""
        return np.array([p[n] for n in self.names], dtype=float)

    # ------------------------------------------------------------------ numerics
    @cached_property
    def _numeric(self) -> ca.Function:
        s = ca.SX.sym("s")
        pv = ca.SX.sym("p", len(self.params))
        p = {n: pv[i] for i, n in enumerate(self.names)}
        r, z, psi = self.midline(s)
        f0s, f0phi, k0s, k0phi = self.intrinsic(s, p)
        eta = k0s * p["t"] / (2 * f0s * f0phi)
        return ca.Function("scene_" + casadi_name(self.name), [s, pv],
                           [ca.densify(ca.vertcat(r, z, psi, f0s, f0phi, k0s, k0phi, eta))])

    def _mapped(self, size: int) -> HotMap:
        """The numeric function mapped over ``size`` points, called through buffers
        (cached: building a map costs milliseconds, more than evaluating it).  A size in
        repeated use (the input checks' sample, a solve's mesh) is compiled as one
        mapped C function (:class:`casshell.jit.HotMap`: about 7x faster than the SX
        virtual machine); one evaluated only a few times, like most in a fuzzing
        campaign, is not worth the compiler."""
        cache = self.__dict__.setdefault("_maps", {})
        if size not in cache:
            if len(cache) > 16:
                cache.clear()
            cache[size] = HotMap(self._numeric, size)
        return cache[size]

    def evaluate(self, s, p: Mapping[str, float]) -> dict[str, np.ndarray]:
        """Midline and intrinsic geometry at arclengths ``s`` (numeric arrays)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        pv = self.vector(p)
        key = (s.size, hash(s.tobytes()), pv.tobytes())
        last = self.__dict__.get("_last_evaluation")
        if last is not None and last[0] == key:  # validation evaluates the same sample twice
            return {k: v.copy() for k, v in last[1].items()}
        vals = self._mapped(s.size)(s[None, :], pv)
        keys = ("r", "z", "psi", "f0s", "f0phi", "k0s", "k0phi", "eta")
        out = dict(zip(keys, vals))
        self.__dict__["_last_evaluation"] = (key, out)
        return {k: v.copy() for k, v in out.items()}

    def eta(self, s, p: Mapping[str, float]) -> np.ndarray:
        """The large-bending parameter eta = k0s t / (2 f0s f0phi) (eq:eta)."""
        return self.evaluate(s, p)["eta"]

    def feature_list(self, p: Mapping[str, float]) -> list[tuple[float, float]]:
        if self.features is None:
            return []
        try:
            out = [(float(a), float(b)) for a, b in self.features(p)]
        except (TypeError, ValueError) as exc:
            raise InputError(f"scene {self.name!r}: features(p) must return (position, width) "
                             f"pairs: {exc}") from None
        return out

    def region_list(self, p: Mapping[str, float]) -> list[tuple[str, float, float]]:
        """The scene's named regions (name, start, end) for parameters p."""
        if self.regions is None:
            return []
        return [(str(a), float(b), float(c)) for a, b, c in self.regions(p)]

    def label_of(self, p: Mapping[str, float]) -> str:
        """A short label of the parameter point p (see ``label``)."""
        if self.label is not None:
            return self.label(p)
        d = self.defaults()
        return ", ".join(f"${k} = {v:g}$" for k, v in p.items() if d.get(k) is not None and d[k] != v)

    def sample(self, p: Mapping[str, float], n: int = 4001) -> np.ndarray:
        """A fine sampling of [0, L] that also resolves every sharp feature."""
        key = (n, tuple(self.feature_list(p)))
        memo = self.__dict__.setdefault("_samples", {})
        if key not in memo:
            if len(memo) > 32:
                memo.clear()
            s = [np.linspace(0.0, self.length, n)]
            for pos, width in key[1]:
                s.append(np.clip(pos + width * np.linspace(-12, 12, 241), 0.0, self.length))
            memo[key] = unique_sorted(np.concatenate(s))
            memo[key].setflags(write=False)
        return memo[key]

    CHECK_SAMPLE = 1001  # uniform points of the input checks (plus 241 per feature)

    def check_intrinsic(self, p: Mapping[str, float]) -> None:
        """Refuse intrinsic geometry that no shell can have (non-positive stretches)."""
        s = self.sample(p, self.CHECK_SAMPLE)
        g = self.evaluate(s, p)
        for key in ("f0s", "f0phi"):
            bad = ~(g[key] > 0)
            if bad.any():
                i = int(np.argmax(bad))
                raise InputError(f"intrinsic stretch {key} = {g[key][i]:g} <= 0 at s = {s[i]:.4g}")
        for key in ("f0s", "f0phi", "k0s", "k0phi"):
            if not np.all(np.isfinite(g[key])):
                raise InputError(f"intrinsic {key} is not finite on [0, L]")

    def check_constriction(self, p: Mapping[str, float], level: float = 1.0,
                           model: str = "large-bending") -> None:
        """Refuse |eta| >= level anywhere (cell constriction at level 1, eq:eta), saying
        where and when.

        The message gives the position of the largest |eta| and the parameter values at
        which |eta| = level would be reached: the thickness (eta is linear in t), and for
        each other parameter that differs from its default, the root of max|eta| = level
        between the default and the requested value.
        """
        s = self.sample(p, self.CHECK_SAMPLE)
        eta = self.eta(s, p)
        i = int(np.argmax(np.abs(eta)))
        if abs(eta[i]) < level:
            return
        parts = [f"t = {p['t'] * level / abs(eta[i]):.6g}"]
        defaults = self.defaults()
        for name, value in p.items():
            d = defaults.get(name)
            if name == "t" or d is None or d == value:
                continue
            root = self.parameter_at_eta(name, p, d, value, level, s=s)
            if root is not None:
                parts.append(f"{name} = {root:.6g}")
        raise ConstrictionError(
            f"{model} scene {self.name!r} reaches the constriction limit: "
            f"|eta| = {abs(eta[i]):.6g} >= {level:g} at s = {s[i]:.4g}; |eta| = {level:g} at "
            + ", ".join(parts))

    def parameter_at_eta(self, name: str, p: Mapping[str, float], lo: float, hi: float,
                         level: float = 1.0, s: np.ndarray | None = None,
                         derived=()) -> float | None:
        """Value of parameter ``name`` between ``lo`` and ``hi`` where max|eta| reaches
        ``level``, by bisection (max|eta| is continuous, not always smooth), returned on
        the side below the level; None if max|eta| < level does not hold at ``lo`` or
        max|eta| >= level does not hold at ``hi``.  ``derived``: parameters that follow
        ``name`` (:meth:`path`)."""
        s = self.sample(p) if s is None else s
        path = self.path(p, name, derived)

        def excess(x):
            return float(np.max(np.abs(self.eta(s, path.values(x))))) - level

        if excess(lo) >= 0 or excess(hi) < 0:
            return None
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            lo, hi = (lo, mid) if excess(mid) >= 0 else (mid, hi)
        return lo
