"""The progress protocol and bar of every layer, :class:`casshell.progress.Progress`
(kept here under its earlier name for the modules that still import it from the app)."""
from ..progress import Progress

__all__ = ["Progress"]
