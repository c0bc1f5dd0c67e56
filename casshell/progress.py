"""Progress of long work (traces, studies, reproduce) in a terminal or a notebook.

Every layer reports progress through one protocol, :class:`Progress`, whose
``update(value, note)`` is called as the work advances (the continued parameter's
value, and a note such as the points and folds so far); the ``progress`` argument of
the API decides where the reports go:

* ``True`` / ``False`` / ``None``: a bar drawn by tqdm (``tqdm.auto``: a text bar on a
  terminal, a widget in a Jupyter notebook), shown or not (``None``: when stderr is a
  terminal or the process is a notebook kernel).  The bar shows how far the continued
  parameter has got between start and stop; at a fold the parameter goes back, and the
  bar with it, while the note counts points and folds.  tqdm is loaded only when a bar
  is shown.
* a callable ``progress(value, note)``: called at every update instead of a bar (a
  caller's own display or log; no tqdm).

The computing layers know only this protocol; how progress is shown (the bar, a
callback of the command line or a notebook) is the caller's choice.
"""
from __future__ import annotations

import contextlib
import contextvars
import sys
import time

__all__ = ["Progress", "REFRESH", "context"]

_CONTEXT: contextvars.ContextVar[str] = contextvars.ContextVar("casshell_progress", default="")


@contextlib.contextmanager
def context(text: str):
    """``with context("classical, w = 0.8"): ...``: the bars started inside say what they
    work on (their label gets the text in brackets); contexts nest."""
    outer = _CONTEXT.get()
    token = _CONTEXT.set(f"{outer}; {text}" if outer and text else (text or outer))
    try:
        yield
    finally:
        _CONTEXT.reset(token)

_STEPS = 1000  # resolution of the bar
REFRESH = 0.1  # seconds between redraws (the first update is drawn at once)


def _interactive() -> bool:
    return bool(getattr(sys.stderr, "isatty", lambda: False)()) or "ipykernel" in sys.modules


class Progress:
    """``with Progress("trace k", 0, 12, progress) as bar: bar.update(value, note)``; a
    bar ends saying how its work ended ("done", "interrupted" by Ctrl-C, or "stopped" by
    an error).  ``enabled``: the API's ``progress`` argument (module docstring): a bool,
    None, or a callable ``(value, note)`` that receives every update instead of a bar."""

    def __init__(self, label: str, start: float, stop: float, enabled=None, stream=None):
        where = _CONTEXT.get()
        self.label = f"{label} ({where})" if where else label
        self.start, self.stop = float(start), float(stop)
        self.callback = enabled if callable(enabled) else None
        self.enabled = (False if self.callback is not None else
                        _interactive() if enabled is None else bool(enabled))
        self.stream = stream
        self.note = ""
        self._bar = None
        self._t0 = time.perf_counter()
        self._drawn = -1.0  # perf_counter() of the last redraw (tqdm's clock is another)

    def __enter__(self):
        if self.enabled:
            from tqdm.auto import tqdm

            # (the bar is redrawn by update(): no monitor thread, which tqdm leaves
            # running at the interpreter's exit)
            bar = type("CasshellBar", (tqdm,), {"monitor_interval": 0})
            self._bar = bar(total=_STEPS, desc=self.label, file=self.stream or sys.stderr,
                             bar_format="{desc} {bar} {postfix} [{elapsed}]", leave=True,
                             mininterval=0.1)
        return self

    def update(self, value: float, note: str = "") -> None:
        if self.callback is not None:
            self.note = note
            self.callback(value, note)
            return
        if self._bar is None:
            return
        span = self.stop - self.start
        frac = 0.0 if span == 0 else min(max((value - self.start) / span, 0.0), 1.0)
        self.note = note
        self._bar.n = int(round(_STEPS * frac))
        self._bar.set_postfix_str(f"{value:.6g} of {self.stop:.6g}; {note}", refresh=False)
        now = time.perf_counter()
        if now - self._drawn >= REFRESH:
            self._drawn = now
            self._bar.refresh()

    def __exit__(self, exc_type, *exc):
        if self._bar is not None:
            elapsed = f"{time.perf_counter() - self._t0:.1f} s"
            if exc_type is None:
                self._bar.set_postfix_str(f"done in {elapsed}; {self.note}" if self.note
                                          else f"done in {elapsed}", refresh=False)
            else:
                how = ("interrupted after" if issubclass(exc_type, KeyboardInterrupt)
                       else f"stopped ({exc_type.__name__}) after")
                self._bar.set_postfix_str(f"{how} {elapsed}", refresh=False)
            self._bar.close()
        return False
