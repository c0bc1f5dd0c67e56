"""``casshell scenes``: list the built-in scenes and their parameters."""
from __future__ import annotations

from ...problem.scenes import SCENES


def arguments(p) -> None:
    """No options."""


def run(args) -> int:
    for sc in SCENES.values():
        print(f"{sc.name}: {sc.description}  (ends: {sc.ends[0]}, {sc.ends[1]}; L = {sc.length:.6g})")
        for p in sc.params:
            default = "derived" if p.default is None else f"{p.default:g}"
            print(f"    {p.name:<6} = {default:<8} {p.doc}")
        for alias, (target, factor) in sc.aliases.items():
            print(f"    {alias:<6}   alias: {target} = {factor:g} * {alias}")
    return 0
