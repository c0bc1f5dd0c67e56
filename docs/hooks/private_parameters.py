"""Griffe extension for the API reference: a function's private parameters (a leading
underscore, such as the higher layers' parts that ``casshell/api.py`` binds in the public
entry points) are left out of its signature on the site, as ``casshell.solve`` and
``casshell.trace`` leave them out of theirs."""
from __future__ import annotations

import griffe


class PrivateParameters(griffe.Extension):
    """Remove the parameters whose names start with ``_`` from every function."""

    def on_function_instance(self, *, node, func, agent, **kwargs) -> None:
        for name in [p.name for p in func.parameters if p.name.startswith("_")]:
            del func.parameters[name]
