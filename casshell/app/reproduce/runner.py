"""Running the stages of ``casshell reproduce``: two lanes, an overall progress line.

The paper's stages (Fig. 3, Fig. 5a-f, Fig. 5g, the phase diagram, Fig. 5g with contact,
the statements) depend on one another and run in order in this process; the stages that
extend the paper (the energy landscape, the non-axisymmetric modes, the 3D check) need
nothing from them and run, in order, in a second process beside them when the machine
has two cores or more (``jobs=1``: all in this process).  Each stage start and end is
printed as one line with the stage count, the elapsed time and an estimate of the time
left (the stages' measured costs, :data:`~casshell.app.reproduce.settings.EXPECTED`,
scaled by how fast this run has been so far).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import sys
import threading
import time
import traceback

from tqdm import tqdm

__all__ = ["Lanes"]


class _Reporter:
    """The overall progress line: ``[casshell reproduce] 3/10 ... (elapsed 12 s, about
    40 s left)``, printed through tqdm so that a stage's own bar is not broken."""
    def __init__(self, names: list[str], expected: dict, enabled: bool):
        self.names, self.expected, self.enabled = list(names), dict(expected), enabled
        self.t0 = time.perf_counter()
        self.done: dict[str, float] = {}
        self.running: dict[str, float] = {}
        self.lock = threading.Lock()

    def _left(self) -> str:
        spent = sum(self.expected.get(n, 0.0) for n in self.done)
        real = sum(self.done.values())
        scale = real / spent if spent > 0 and real > 0 else 1.0
        left = sum(self.expected.get(n, 0.0) for n in self.names if n not in self.done)
        left -= sum(min(time.perf_counter() - t, self.expected.get(n, 0.0) * scale) / scale
                    for n, t in self.running.items())
        return f"about {max(left * scale, 0.0):.0f} s left"

    def _say(self, text: str) -> None:
        if self.enabled:
            tqdm.write(f"[casshell reproduce] {text}", file=sys.stderr)
            sys.stderr.flush()

    def start(self, name: str, lane: str = "") -> None:
        with self.lock:
            self.running[name] = time.perf_counter()
            i = self.names.index(name) + 1
            self._say(f"stage {i} of {len(self.names)}: {name}{lane} ... (elapsed "
                      f"{time.perf_counter() - self.t0:.0f} s, {self._left()})")

    def end(self, name: str, seconds: float) -> None:
        with self.lock:
            self.running.pop(name, None)
            self.done[name] = seconds
            self._say(f"{name}: {seconds:.1f} s ({len(self.done)} of {len(self.names)} "
                      f"stages done, elapsed {time.perf_counter() - self.t0:.0f} s, "
                      f"{self._left()})")


def _side_lane(stages, args, queue) -> None:
    """The second process: run ``stages`` ((name, function) pairs) with ``args``, and
    report each start, end, result and failure on ``queue``."""
    for name, fn in stages:
        queue.put(("start", name, None))
        t0 = time.perf_counter()
        try:
            result = fn(*args)
        except BaseException as exc:  # (sent to the main process, which raises it)
            try:
                queue.put(("error", name, exc))
            except Exception:  # an exception that cannot be pickled
                queue.put(("error", name, RuntimeError(traceback.format_exc())))
            return
        queue.put(("end", name, (time.perf_counter() - t0, result)))


class Lanes:
    """The two lanes of stages.  ``side``: (name, function) pairs whose functions take
    ``side_args`` and return picklable results; ``jobs``: processes to use (None: 2 if
    the machine has two cores or more)."""
    def __init__(self, names: list[str], expected: dict, side, side_args, progress: bool,
                 jobs: int | None = None):
        self.reporter = _Reporter(names, expected, progress)
        self.timing: dict[str, float] = {}
        self.results: dict[str, object] = {}
        self.side, self.side_args = list(side), side_args
        self.parallel = (jobs if jobs is not None else min(os.cpu_count() or 1, 2)) >= 2
        self._proc = self._thread = None
        self._error = None

    def stage(self, name: str):
        """``with lanes.stage(name): ...`` for a stage of this process."""
        lanes = self

        class _Stage:
            def __enter__(self):
                lanes.reporter.start(name)
                self.t0 = time.perf_counter()
                return self

            def __exit__(self, exc_type, *exc):
                if exc_type is None:
                    dt = time.perf_counter() - self.t0
                    lanes.timing[name] = dt
                    lanes.reporter.end(name, dt)
                return False

        return _Stage()

    def start_side(self) -> None:
        """Start the side lane (in a second process, or nothing yet if one process)."""
        if not self.parallel or not self.side:
            return
        ctx = mp.get_context("spawn")  # (no fork of a process holding CasADi and BLAS threads)
        queue = ctx.Queue()
        self._proc = ctx.Process(target=_side_lane, args=(self.side, self.side_args, queue),
                                 daemon=True)
        self._proc.start()
        self._thread = threading.Thread(target=self._listen, args=(queue,), daemon=True)
        self._thread.start()

    def _listen(self, queue) -> None:
        left = len(self.side)
        while left:
            try:
                kind, name, payload = queue.get(timeout=1.0)
            except Exception:  # (queue.Empty: check that the process still runs)
                if self._proc is not None and not self._proc.is_alive() and queue.empty():
                    self._error = RuntimeError(
                        f"the second process of casshell reproduce ended (exit status "
                        f"{self._proc.exitcode}) before its stages did")
                    return
                continue
            if kind == "start":
                self.reporter.start(name, " (second process)")
            elif kind == "end":
                seconds, result = payload
                self.timing[name] = seconds
                self.results[name] = result
                self.reporter.end(name, seconds)
                left -= 1
            else:
                self._error = payload
                return

    def finish_side(self) -> dict:
        """The side lane's results by stage name (run here if one process)."""
        if self._thread is None:
            for name, fn in self.side:
                with self.stage(name):
                    self.results[name] = fn(*self.side_args)
            return self.results
        self._thread.join()
        self._proc.join(timeout=10)
        if self._error is not None:
            raise self._error
        return self.results

    def close(self) -> None:
        """End the second process if it still runs (after an error or Ctrl-C here)."""
        if self._proc is not None and self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5)
