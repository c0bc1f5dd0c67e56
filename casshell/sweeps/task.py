"""One task of a sweep, as a worker runs it: trace, then the equilibria on the output
grid, the folds and the Maxwell points; the record the checkpoint store keeps.

:func:`run_task` never raises for a failed trace: the record says ``"failed"`` with the
reason, so that one bad grid point does not stop the others.  Its compiled kernels come
from the disk cache (:mod:`casshell.jit`), like any casshell call on that machine.
"""
from __future__ import annotations

import math
import os
import socket
import time
import traceback

import numpy as np

from .._version import __version__
from ..continuation.analysis import equilibria_on_grid, maxwell_points
from ..continuation.trace import trace
from ..errors import CasshellError

__all__ = ["run_task", "RECORD_FORMAT", "RECORD_VERSION", "record_problem"]

RECORD_FORMAT = "casshell.sweep-task"
RECORD_VERSION = 1


def _number(x) -> bool:
    return x is None or (isinstance(x, (int, float)) and not isinstance(x, bool))


def record_problem(r: dict) -> str:
    """What makes a task record unusable by this casshell ("" if nothing): its version,
    its status, or a field of the wrong type."""
    if r.get("version") != RECORD_VERSION or isinstance(r.get("version"), bool):
        return f"record version {r.get('version')!r}, this casshell writes {RECORD_VERSION}"
    if r.get("status") not in ("done", "failed"):
        return f"status {r.get('status')!r}"
    if not _number(r.get("seconds")) or not isinstance(r.get("reason", ""), str):
        return "seconds or reason of the wrong type"
    if r["status"] == "failed":
        return ""
    if not isinstance(r.get("branch"), dict) or not isinstance(r["branch"].get("folds", []), list):
        return "no branch"
    eqs = r.get("equilibria")
    if not isinstance(eqs, list) or not all(
            q is None or (isinstance(q, list) and all(isinstance(e, dict) for e in q)) for q in eqs):
        return "equilibria of the wrong type"
    if not isinstance(r.get("maxwell", []), list) or not all(
            isinstance(m, dict) and all(_number(m.get(k)) for k in ("value", "energy"))
            for m in r.get("maxwell", [])):
        return "Maxwell points of the wrong type"
    if not all(isinstance(f, dict) for f in r["branch"].get("folds", [])):
        return "folds of the wrong type"
    return ""


def _eq_record(e) -> dict:
    split = e.energy_split_mesh or {}
    return {"d": e.d, "d_error": e.error.d, "energy": e.energy, "energy_error": e.error.energy,
            "d_mesh": e.d_mesh, "energy_mesh": e.energy_mesh,
            "energy_stretch": split.get("stretch", math.nan),
            "energy_couple": split.get("couple", math.nan),
            "energy_bend": split.get("bend", math.nan),
            "n_negative": e.n_negative, "lowest": e.lowest,
            "self_intersects": e.self_intersects, "interpenetrates": e.interpenetrates,
            "min_gap": e.min_gap, "method": e.error.method}


def run_task(spec) -> dict:
    """The record of one task (module docstring); ``spec`` a
    :class:`~casshell.sweeps.grid.TaskSpec`."""
    if spec.version and spec.version != __version__:  # not stored: the sweep says why
        raise RuntimeError(f"this worker runs casshell {__version__}, the sweep "
                           f"{spec.version}: install the same version on every worker")
    t0 = time.perf_counter()
    record = {"format": RECORD_FORMAT, "version": RECORD_VERSION, "key": spec.key(),
              "label": spec.label(), "version_casshell": spec.version,
              "worker": f"{socket.gethostname()}:{os.getpid()}", "status": "failed",
              "reason": "", "seconds": 0.0}
    try:
        br = trace(spec.scene, spec.model, spec.param, spec.start, spec.stop, n=spec.n,
                   params=spec.params, contact=False,
                   **{**dict(spec.trace_options), "progress": False, "shapes": True})
        grid = equilibria_on_grid(br, spec.values)
        vals = br.values()
        lo, hi = (float(vals.min()), float(vals.max())) if len(vals) else (math.inf, -math.inf)
        mx = maxwell_points(br)
        record.update(
            status="done", stopped=br.stopped, complete=br.complete,
            branch=br.to_data(states=spec.keep_states),
            # None where the branch did not reach the value (not "no equilibrium")
            equilibria=[sorted((_eq_record(e) for e in eqs), key=lambda r: r["d"])
                        if lo - 1e-12 <= v <= hi + 1e-12 else None
                        for v, eqs in zip(spec.values, grid)],
            reached=[lo, hi],
            maxwell=[{"value": m.value, "value_error": m.error.value, "energy": m.energy,
                      "energy_error": m.error.energy, "d_from": m.d_from, "d_to": m.d_to}
                     for m in mx])
    except (CasshellError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        record["reason"] = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a bug: recorded with its traceback, the sweep goes on
        record["reason"] = f"{type(exc).__name__}: {exc}"
        record["traceback"] = traceback.format_exc(limit=8)
    record["seconds"] = time.perf_counter() - t0
    record["finished"] = time.time()
    return record
