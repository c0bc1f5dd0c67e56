"""Rich display of results (Jupyter): a short HTML table and a small PNG figure.

The results are defined in layers below the figures (:mod:`casshell.viz`), which they
may not import, so their figures reach them through a registry, as the package's other
calls upwards do (:mod:`casshell.api`): :data:`RENDERERS` maps a result's ``kind``
(``"solution"``, ``"branch"``, ``"equilibria"``, ``"stability"``) to a function
``result -> PNG bytes``, which :mod:`casshell.viz.display` registers when
:mod:`casshell.viz` is imported.  ``import casshell`` imports neither: the package
root adds a loader (:func:`add_loader`) that imports :mod:`casshell.viz` on the first
figure asked for, and matplotlib is imported only when a figure is drawn.
:func:`png` is None where no renderer is registered, or matplotlib is not installed
(the notebook then shows the HTML table, or the text).

Standard library only, and little of it: this module is imported with the package.
"""
from __future__ import annotations

import math

__all__ = ["RENDERERS", "register", "add_loader", "png", "table", "pm", "params_text"]

#: kind -> renderer (result -> PNG bytes)
RENDERERS: dict = {}
_LOADERS: list = []


def register(kind: str, render) -> None:
    """Register the PNG renderer of results of ``kind``."""
    RENDERERS[kind] = render


def add_loader(load) -> None:
    """Add a function called once, on the first figure asked for, to register the
    renderers (the package root's: import :mod:`casshell.viz`)."""
    _LOADERS.append(load)


def png(result) -> bytes | None:
    """The PNG figure of ``result`` (by its ``kind``), or None: no renderer registered,
    or matplotlib is not installed."""
    kind = getattr(type(result), "kind", None)
    try:
        while kind not in RENDERERS and _LOADERS:
            _LOADERS.pop(0)()
        render = RENDERERS.get(kind)
        return None if render is None else render(result)
    except ImportError:  # (matplotlib is optional)
        return None


def pm(value, error=None, digits: int = 6) -> str:
    """``value ± error`` (``digits`` significant digits; the error bar with two, or
    none where it is NaN or missing)."""
    if value is None:
        return "n/a"
    text = f"{value:.{digits}g}"
    if error is not None and math.isfinite(error):
        text += f" ± {error:.1e}"
    return text


def params_text(scene, params, sep: str = " = ") -> str:
    """The parameters that differ from the scene's defaults ("k = 6, w = 0.8"), or
    "defaults"."""
    try:
        d = scene.defaults()
    except Exception:  # (a scene without defaults: every parameter)
        d = {}
    text = ", ".join(f"{k}{sep}{v:g}" for k, v in params.items() if d.get(k) != v)
    return text or "defaults"


def table(title: str, rows: list[tuple[str, str]]) -> str:
    """A short HTML table: a caption and (name, value) rows, escaped."""
    import html  # (not at import: html loads its entities, and only a notebook needs it)

    body = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
                   f"<td style='text-align:left'>{html.escape(str(v))}</td></tr>"
                   for k, v in rows)
    return (f"<table><caption style='text-align:left'><b>{html.escape(title)}</b></caption>"
            f"{body}</table>")
