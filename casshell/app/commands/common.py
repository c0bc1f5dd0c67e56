"""What several commands share: ``--set`` parsing, number formatting, the options of
the shell solves (scene, model, parameters, mesh) and of contact."""
from __future__ import annotations

import math
import sys

from ...errors import InputError
from ...numerics import parse_decimal
from ...problem.models import MODELS
from ...solvers.cascade import DEFAULT_N

__all__ = ["parse_set", "number", "decimal", "numbers", "fmt", "shell_options", "contact_options"]


def parse_set(items: list[str]) -> dict[str, str]:
    """``--set NAME=VALUE`` items as a dict (InputError on a malformed or repeated one)."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise InputError(f"--set expects NAME=VALUE, not {item!r}")
        key = key.strip()
        if key in out:
            raise InputError(f"--set {key} is given twice ({out[key]} and {value.strip()})")
        out[key] = value.strip()
    return out


def number(text: str, what: str) -> float:
    """:func:`casshell.numerics.parse_decimal`, with an InputError naming ``what``."""
    try:
        return parse_decimal(text)
    except ValueError as exc:
        raise InputError(f"{what}={text if len(text) <= 40 else text[:16] + '...'}: {exc}") from None


def decimal(text: str) -> float:
    """An argparse ``type`` for numbers: :func:`number` (argparse reports a bad value as
    "invalid decimal value" and exits with status 2)."""
    try:
        return number(text, "value")
    except InputError as exc:
        raise ValueError(str(exc)) from None


def numbers(items: dict[str, str]) -> dict[str, float]:
    """The values of :func:`parse_set` as numbers (InputError if one is not)."""
    return {k: number(v, f"--set {k}") for k, v in items.items()}


def _plus_minus() -> str:
    """The sign for error bars: "±" where the output's encoding has it, else "+/-"."""
    try:
        "±".encode(getattr(sys.stdout, "encoding", None) or "ascii")
        return "±"
    except (LookupError, UnicodeEncodeError):
        return "+/-"


def fmt(x: float | None, err: float | None = None) -> str:
    """A value with its error bar (10 significant digits)."""
    if x is None:
        return "n/a"
    if err is None or not math.isfinite(err):
        return f"{x:.10g}"
    return f"{x:.10g}  ({_plus_minus()} {err:.1e})"


def shell_options(p, scene_help="scene name (see 'casshell scenes')") -> None:
    """scene, --model, --set, --n: the options of every shell solve."""
    p.add_argument("scene", help=scene_help)
    p.add_argument("--model", default="large-bending", choices=tuple(MODELS),
                   help="energy model")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a scene parameter (repeatable; 'casshell scenes' lists them)")
    p.add_argument("--n", type=int, default=DEFAULT_N, help="mesh intervals (even, >= 16)")


def contact_options(p, help_on: str) -> None:
    """--contact / --no-contact; neither: the default of closed shells (contact only where
    the contact-free result passes through itself or the axis)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--contact", dest="contact", action="store_const", const=True, default=None,
                   help=help_on + " (default for closed shells: only where the contact-free "
                                  "result passes through itself or the axis)")
    g.add_argument("--no-contact", dest="contact", action="store_const", const=False,
                   help="no contact conditions, even where the sheet passes through itself")
