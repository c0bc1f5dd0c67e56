"""The arguments every public analysis takes alike.

The shape is ``f(scene, model, <what is varied>, *, n=, params=, options=, ...)``:
``scene`` a built-in scene's name or a :class:`~casshell.problem.scene.Scene`,
``model`` an energy model's name or object (default :data:`DEFAULT_MODEL` everywhere),
``n`` the mesh, ``params`` the scene parameters (a mapping), ``options`` how the
analysis runs (its option object, or a mapping of its option keywords).  This module
holds the checks they share: scene parameters given as keywords (deprecated), options
given both ways, unknown keywords and the azimuthal modes, each refused with an
:class:`~casshell.errors.InputError` that names the offending key.
"""
from __future__ import annotations

import difflib
import numbers
import warnings
from typing import Iterable, Mapping

from ..errors import InputError

__all__ = ["DEFAULT_MODEL", "split_keywords", "with_params", "merged_options", "modes_list",
           "largest_mode"]

#: The energy model of every analysis that is not told one (casshell.solve, trace,
#: equilibria, fold_curve, maxwell_curve, cusp_curve, sweep, stability, solve3d).
DEFAULT_MODEL = "large-bending"


def _names(sc) -> list[str]:
    return [*sc.names, *sorted(getattr(sc, "aliases", {}))]


def split_keywords(what: str, sc, kw: Mapping, allowed: Iterable[str] = (),
                   stacklevel: int = 3) -> tuple[dict, dict]:
    """``kw`` split into (scene parameters, keywords of ``allowed``).  Scene parameters
    given as keywords still work, with a DeprecationWarning (``params=`` takes them);
    any other key raises InputError naming it and what is accepted."""
    allowed = set(allowed)
    scene_kw, other = {}, {}
    names = set(_names(sc))
    for key, value in kw.items():
        if key in allowed:
            other[key] = value
        elif key in names:
            scene_kw[key] = value
        else:
            known = [*allowed, *names]
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.4)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            opts = f"options: {', '.join(sorted(allowed))}; " if allowed else ""
            raise InputError(f"{what}: unknown keyword {key!r}{hint} (not an option nor a "
                             f"parameter of scene {sc.name!r}; {opts}scene parameters, given "
                             f"in params={{...}}: {', '.join(_names(sc))})")
    if scene_kw:
        shown = ", ".join(f"{k!r}: {v!r}" for k, v in scene_kw.items())
        warnings.warn(f"{what}: scene parameters as keywords are deprecated; pass "
                      f"params={{{shown}}}", DeprecationWarning, stacklevel=stacklevel)
    return scene_kw, other


def with_params(what: str, params, scene_kw: Mapping) -> dict | None:
    """``params`` (a mapping or None) with the scene parameters given as keywords; a
    parameter given both ways is refused."""
    if params is not None and not isinstance(params, Mapping):
        raise InputError(f"{what}: params must be a mapping of scene parameters (such as "
                         f"{{'k': 5.0, 'w': 0.8}}), not {type(params).__name__}")
    if not scene_kw:
        return None if params is None else dict(params)
    both = sorted(k for k in set(params or {}) & set(scene_kw)
                  if not _same(params[k], scene_kw[k]))
    if both:
        raise InputError(f"{what}: {', '.join(map(repr, both))} given twice, in params and "
                         f"as a keyword, with different values")
    return {**(params or {}), **scene_kw}


def merged_options(what: str, options, named: Mapping, defaults: Mapping) -> dict:
    """The option keywords ``named`` (their values as called) with those of ``options``
    (a mapping of the same keywords, or None).  An unknown key of ``options`` is refused,
    as is one also given as a keyword with another value (neither at its default)."""
    out = dict(named)
    if options is None:
        return out
    if not isinstance(options, Mapping):
        raise InputError(f"{what}: options must be a mapping of its option keywords "
                         f"({', '.join(sorted(defaults))}), not {type(options).__name__}")
    for key, value in options.items():
        if key not in defaults:
            raise InputError(f"{what}: unknown option {key!r} (options: "
                             f"{', '.join(sorted(defaults))})")
        given = named[key]
        if not _same(given, defaults[key]) and not _same(given, value):
            raise InputError(f"{what}: option {key!r} given twice, {given!r} as a keyword "
                             f"and {value!r} in options")
        out[key] = value
    return out


def _same(a, b) -> bool:
    try:
        return bool(a is b or a == b)
    except Exception:  # (arrays and the like: not the same)
        return False


def modes_list(modes, what: str = "modes") -> list[int] | range:
    """The azimuthal wavenumbers of ``modes``.  The documented form is an int M: the
    modes m = 0 ... M.  A range or a sequence of distinct non-negative integers is
    converted (to its sorted m); anything else raises InputError."""
    if isinstance(modes, bool) or modes is None:
        raise InputError(f"{what} must be the largest m (an int M: m = 0 ... M), not {modes!r}")
    if isinstance(modes, numbers.Integral):
        if int(modes) < 0:
            raise InputError(f"{what}={modes!r} must be a non-negative integer (the largest m)")
        return range(0, int(modes) + 1)
    if isinstance(modes, range):
        if not modes or min(modes[0], modes[-1]) < 0:  # (len() overflows on huge ones)
            raise InputError(f"{what}={modes!r}: an empty range or one with negative m; "
                             f"give the largest m (an int M: m = 0 ... M)")
        return modes  # (a huge one is judged by its ends where it is used)
    if isinstance(modes, (list, tuple)):
        return list(modes)  # (each m checked where it is used)
    raise InputError(f"{what} must be the largest m (an int M: m = 0 ... M) or a sequence "
                     f"of non-negative integers, not {modes!r}")


def largest_mode(modes, what: str = "modes") -> int | None:
    """``modes`` of a trace (m = 0 ... M all examined) as M; None stays None.  A range
    or sequence is accepted if it is 0, 1, ..., M; others raise InputError."""
    if modes is None:
        return None
    ms = modes_list(modes, what)
    if isinstance(ms, range) and ms.step == 1 and ms.start == 0:
        return ms[-1]
    items = list(ms)
    if not all(isinstance(m, int) and not isinstance(m, bool) for m in items) \
            or items != list(range(len(items))) or not items:
        raise InputError(f"{what}={modes!r}: a trace examines every m from 0 up to the "
                         f"largest; give that m (an int)")
    return items[-1]
