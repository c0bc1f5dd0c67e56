"""A small progress line on stderr for long work (traces, studies, reproduce)."""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``with Progress("trace k", 0, 12) as bar: bar.update(value, note)``.

    Shown when ``enabled`` (default: stderr is a terminal); redraws at most ten times a
    second and ends with a newline, the elapsed time and how it ended ("done",
    "interrupted" by Ctrl-C, or "stopped" by an error).
    """

    def __init__(self, label: str, start: float, stop: float, enabled: bool | None = None,
                 stream=None):
        self.label, self.start, self.stop = label, float(start), float(stop)
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._t0 = time.perf_counter()
        self._last = 0.0
        self.note = ""

    def __enter__(self):
        return self

    def update(self, value: float, note: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.1:
            return
        self._last = now
        span = self.stop - self.start
        frac = 0.0 if span == 0 else min(max((value - self.start) / span, 0.0), 1.0)
        bar = "#" * int(30 * frac)
        self.note = note
        self.stream.write(f"\r{self.label} [{bar:<30}] {value:.4g}/{self.stop:.4g} {note}   ")
        self.stream.flush()

    def __exit__(self, exc_type, *exc):
        if self.enabled:
            how = ("done in" if exc_type is None else "interrupted after"
                   if issubclass(exc_type, KeyboardInterrupt) else "stopped after")
            self.stream.write(f"\r{self.label} {how} {time.perf_counter() - self._t0:.1f} s "
                              f"{self.note}" + " " * 30 + "\n")
            self.stream.flush()
        return False
