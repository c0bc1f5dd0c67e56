"""Parameter sweeps on Dask: one trace per (model, grid point), resumable, labelled.

:func:`sweep` runs every task of the grid (:mod:`casshell.sweeps.grid`) on a Dask
cluster: a local one on this machine's cores by default (``workers`` processes, one
thread each), or an existing one given by its scheduler's address (``scheduler=
"tcp://host:8786"``): the same code either way.  Results come back to the caller as the
tasks finish and each is written at once to the checkpoint store
(:mod:`casshell.sweeps.store`), so a killed run loses only the tasks in flight and a
rerun of the same sweep skips what is stored.  At the end the records become one
xarray Dataset (:mod:`casshell.sweeps.dataset`), written as netCDF if ``out`` is given.
"""
from __future__ import annotations

import json
import logging
import math
import os
import threading
import time
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .._version import __version__
from ..continuation.branch import Branch
from ..continuation.options import TraceOptions, trace_options
from ..errors import CasshellWarning, InputError
from ..files import check_writable
from ..problem.arguments import DEFAULT_MODEL
from ..problem.models import get_model
from ..problem.scenes import get_scene
from ..progress import Progress
from ..results import versions
from ..solvers.cascade import check_n
from .dataset import build_dataset, open_sweep, write_netcdf
from .grid import MODELS_BOTH, grid_tasks, output_values
from .store import CheckpointStore
from .task import run_task

__all__ = ["sweep", "load_sweep", "Sweep"]


@dataclass
class Sweep:
    """A sweep's Dataset (``dataset``), its checkpoint store, and what the run did
    (``summary``: tasks done in this run, resumed from the store, failed; seconds)."""

    dataset: object
    store: CheckpointStore | None
    summary: dict = field(default_factory=dict)

    def record(self, model: str | None = None, **point) -> dict:
        """The stored record of one grid point (``model`` may be omitted if there is one)."""
        ds = self.dataset
        models = list(ds["model"].values)
        if model is None:
            if len(models) != 1:
                raise InputError(f"say which model: this sweep has {models}")
            model = models[0]
        if model not in models:
            raise InputError(f"model {model!r} is not in this sweep ({models})")
        swept = _swept(ds)
        if set(point) != set(swept):
            raise InputError(f"give a value for each swept parameter {swept}, not {sorted(point)}")
        sel = {"model": model}
        for k, v in point.items():
            grid = np.asarray(ds[k].values, dtype=float)
            i = int(np.argmin(np.abs(grid - float(v))))
            if not math.isclose(grid[i], float(v), rel_tol=1e-9, abs_tol=1e-12):
                raise InputError(f"{k}={v!r} is not on the sweep's grid ({grid.tolist()})")
            sel[k] = grid[i]
        key = str(ds["task_key"].sel(sel).values)
        if self.store is None:
            raise InputError("this sweep has no checkpoint store to read branches from")
        rec = self.store.get(key)
        if rec is None:
            raise InputError(f"the record of {sel} is not in the store {self.store.path}")
        return rec

    def branch(self, model: str | None = None, **point):
        """The traced :class:`~casshell.continuation.branch.Branch` of one grid point."""
        rec = self.record(model, **point)
        if rec.get("status") != "done":
            raise InputError(f"that task failed: {rec.get('reason')}")
        return Branch.from_data(rec["branch"], source=str(self.store.file(rec["key"])))


def _swept(ds) -> list[str]:
    return list(json.loads(ds.attrs["swept"]))


def _models(model) -> tuple[str, ...]:
    if isinstance(model, str):
        names = MODELS_BOTH if model == "both" else (model,)
    else:
        names = tuple(model)
    if not names:
        raise InputError("no model to sweep")
    for m in names:
        if not isinstance(m, str):
            raise InputError("a sweep takes models by name ('classical', 'large-bending', 'both')")
        get_model(m)  # InputError for an unknown one
    if len(set(names)) != len(names):
        raise InputError(f"repeated models {names}")
    return tuple(names)


CONNECT_SECONDS = 20.0  # to reach a scheduler and hear it answer
MAX_WORKERS_PER_CORE = 4  # local worker processes at most per core


def _connect(Client, scheduler: str):
    """A client of the scheduler at ``scheduler``, or an InputError within about
    CONNECT_SECONDS: nothing listening, or a server that accepts the connection and never
    answers as a Dask scheduler does (Dask's own timeout covers only the former)."""
    box: dict = {}

    def connect():
        try:
            box["client"] = Client(scheduler, timeout=f"{CONNECT_SECONDS:g}s")
        except BaseException as exc:  # (handed to the caller's thread)
            box["error"] = exc

    th = threading.Thread(target=connect, name="casshell-dask-connect", daemon=True)
    th.start()
    th.join(CONNECT_SECONDS + 5.0)
    if th.is_alive():
        raise InputError(f"the server at {scheduler!r} accepted the connection but did not "
                         f"answer as a Dask scheduler in {CONNECT_SECONDS + 5:g} s")
    exc = box.get("error")
    if isinstance(exc, (OSError, TimeoutError, ValueError)):
        raise InputError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
    if exc is not None:
        raise exc
    return box["client"]


def _client(scheduler: str | None, workers: int | None):
    """(client, cluster or None): a client of the given scheduler, or of a new local
    cluster of ``workers`` processes (default: the machine's cores) with one thread each."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("sweeps run on Dask: pip install 'casshell[sweep]' "
                         "(dask[distributed] and xarray)") from None
    if scheduler:
        return _connect(Client, scheduler), None
    n = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(n, bool) or not (isinstance(n, int) and n >= 1):
        raise InputError(f"workers must be a positive integer, not {workers!r}")
    cores = os.cpu_count() or 1
    if n > MAX_WORKERS_PER_CORE * cores:
        raise InputError(f"workers={n} on a machine of {cores} cores: at most "
                         f"{MAX_WORKERS_PER_CORE * cores} local worker processes (each trace "
                         f"uses one core; more only compete for them)")
    if n > cores:
        warnings.warn(f"{n} local workers on {cores} cores: they compete for the cores "
                      f"(each trace uses one)", CasshellWarning, stacklevel=3)
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    except RuntimeError as exc:
        raise InputError(f"the local Dask cluster did not start ({exc}); a script that "
                         f"calls casshell.sweep must do so under "
                         f"'if __name__ == \"__main__\":'") from None
    try:
        return Client(cluster), cluster
    except Exception:
        cluster.close()
        raise


def sweep(scene: str = "volvox", model=DEFAULT_MODEL, param: str = "k", start: float = 0.0,
          stop: float = 12.0, *, n: int = 400, params: Mapping[str, float] | None = None,
          options: TraceOptions | Mapping | None = None,
          over: Mapping[str, Sequence[float]] | None = None, step: float | None = None,
          contact: bool = False, out: str | Path | None = None,
          store: str | Path | None = None, scheduler: str | None = None,
          workers: int | None = None, progress: bool | None = None,
          retry_failed: bool = False, keep_states: bool = False, **deprecated) -> Sweep:
    """Trace ``param`` from ``start`` to ``stop`` at every point of the grid ``over``
    (parameter -> values), for ``model`` (a name, a list of names, or ``"both"``), on Dask.

    Parameters
    ----------
    scene : str
        A built-in scene's name (the tasks run in other processes).
    model : str or sequence of str
        ``"large-bending"`` (the default of every analysis), ``"classical"``, a list of
        names, or ``"both"``.
    param : str
        The traced scene parameter (``trace=`` before: still accepted, deprecated).
    n : int
        Mesh intervals of each trace (three nested meshes: extrapolated values).
    params : mapping, optional
        The other scene parameters, fixed.
    options : TraceOptions or mapping, optional
        :class:`~casshell.continuation.trace.TraceOptions` fields for every trace
        (``trace_options=`` before: still accepted, deprecated).
    over : mapping
        The swept scene parameters and their values (the grid is their product).
    step : float, optional
        Output grid of the traced parameter (default 0.25): the equilibria at each of
        start, start + step, ..., stop are the Dataset's values along it.
    contact : False
        A sweep's traces are contact-free (``contact=False``, unlike
        :func:`casshell.trace`, whose default ``None`` re-traces a closed shell with
        contact where it passes through itself): the Dataset's equilibria, folds and
        Maxwell points are those of the contact-free branches.  Other values are
        refused.
    out : path, optional
        The netCDF file written at the end.
    store : path, optional
        The checkpoint store (default ``<out>.tasks``, or ``casshell-sweep.tasks``).
    scheduler : str, optional
        Address of an existing Dask scheduler; default: a local cluster of ``workers``
        processes (default: the machine's cores).
    progress : bool, optional
        A bar of the finished tasks (None: in a terminal or notebook; False: none).
    retry_failed : bool
        Run again the tasks stored as failed (default: keep their reasons).
    keep_states : bool
        Store each branch's unknowns too (large; needed to re-solve its equilibria).

    Returns
    -------
    Sweep
        The Dataset (dimensions: model, the swept parameters, the traced one,
        equilibrium, fold, maxwell), the store, and the run's summary.
    """
    param, opts = _renamed(param, options, deprecated)
    if contact is not False:
        raise InputError(f"contact={contact!r}: a sweep's traces are contact-free "
                         f"(contact=False); trace a grid point with casshell.trace for contact")
    if not isinstance(scene, str):
        raise InputError("a sweep takes a built-in scene by name (its tasks run on other "
                         "processes)")
    sc = get_scene(scene)
    models = _models(model)
    if param not in sc.names:
        raise InputError(f"scene {sc.name!r} has no parameter {param!r} to trace "
                         f"({', '.join(sc.names)})")
    if not isinstance(over, Mapping) or not over:  # (None: not given)
        raise InputError("over must map at least one scene parameter to its values")
    try:
        over = {str(k): [float(v) for v in vs] for k, vs in over.items()}
        fixed = {str(k): float(v) for k, v in (params or {}).items()}
    except (TypeError, ValueError):
        raise InputError("over maps parameters to lists of numbers, params to numbers") from None

    n = check_n(n)
    canonical = {k: sc.aliases.get(k, (k,))[0] for k in fixed}
    for k, vs in over.items():
        if k not in sc.names:
            raise InputError(f"scene {sc.name!r} has no parameter {k!r} to sweep")
        if k == param or k in fixed:
            raise InputError(f"parameter {k!r} is both swept and traced or fixed")
        if not vs or len(set(vs)) != len(vs) or not all(map(math.isfinite, vs)):
            raise InputError(f"the values of {k!r} must be distinct finite numbers")
    if param in canonical.values():
        raise InputError(f"parameter {param!r} is traced; do not fix it")
    if set(over) & set(canonical.values()):
        raise InputError(f"parameters {sorted(set(over) & set(canonical.values()))} are "
                         f"both swept and fixed")
    for k in fixed:
        if k not in sc.names and k not in sc.aliases:
            raise InputError(f"scene {sc.name!r} has no parameter {k!r}")
    if not (math.isfinite(start) and math.isfinite(stop)) or start == stop:
        raise InputError("the traced range needs finite start != stop")
    for name in ("progress", "shapes"):
        if name in opts:
            raise InputError(f"options: {name!r} is the sweep's to set")
    topts = trace_options(opts, {})  # (InputError naming an unknown field)
    values = output_values(start, stop, step)
    specs = grid_tasks(sc.name, models, param, start, stop, values, over, fixed, n, opts,
                       __version__, keep_states)
    if out is not None:  # (before the store is made beside it)
        check_writable(out)
    if store is None:
        store = Path(f"{out}.tasks") if out is not None else Path("casshell-sweep.tasks")
    st = CheckpointStore(store)

    t0 = time.perf_counter()
    records, todo = {}, []
    for spec in specs:
        rec = st.get(spec.key())
        if rec is not None and (rec.get("status") == "done" or not retry_failed):
            records[spec.key()] = rec
        else:
            todo.append(spec)
    resumed = len(records)
    done = failed = 0
    lost: list[str] = []
    if todo:
        client, cluster = _client(scheduler, workers)
        try:
            from distributed import as_completed

            futures = {client.submit(run_task, spec, key=f"casshell-task-{spec.key()}",
                                     pure=False): spec for spec in todo}
            with Progress(f"sweep ({len(specs)} traces)", 0, len(specs), progress) as bar:
                bar.update(resumed, f"{resumed} resumed")
                for fut in as_completed(futures):
                    spec = futures[fut]
                    try:
                        rec = fut.result()
                    except Exception as exc:  # the worker died, the connection dropped,
                        lost.append(f"{spec.label()}: {type(exc).__name__}: {exc}")  # ...:
                        continue  # not stored, so that a rerun runs it again
                    st.put(rec)
                    records[spec.key()] = rec
                    if rec["status"] == "done":
                        done += 1
                    else:
                        failed += 1
                    bar.update(resumed + done + failed,
                               f"{done} done, {resumed} resumed, {failed} failed; "
                               f"last {rec['label']}")
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    attrs = {"scene": sc.name, "trace_start": float(start), "trace_stop": float(stop),
             "n": int(n), "mesh": dict(vars(topts.mesh)),
             "fixed_params": fixed, "trace_options": _json_ready(opts),
             "versions": versions(), "store": str(Path(store).resolve()),
             "casshell_version": __version__}
    ds = build_dataset(specs, records, models, over, attrs)
    shape = [len(models)] + [len(over[k]) for k in over]
    keys = np.empty(shape, dtype=object)
    for spec in specs:
        at = (models.index(spec.model),) + tuple(over[k].index(v) for k, v in spec.point)
        keys[at] = spec.key()
    ds["task_key"] = (["model"] + list(over), keys.astype(str))
    stored_failed = sum(1 for r in records.values() if r.get("status") != "done")
    summary = {"tasks": len(specs), "done": done, "resumed": resumed, "failed": failed,
               "failed_total": stored_failed, "lost": len(lost), "lost_reasons": lost[:20],
               "seconds": time.perf_counter() - t0,
               "store": str(st.path), "out": None if out is None else str(out)}
    ds.attrs["last_run"] = json.dumps(summary)
    if out is not None:
        write_netcdf(ds, out)
    return Sweep(ds, st, summary)


def _renamed(param, options, deprecated: dict) -> tuple[str, dict]:
    """(the traced parameter, the trace options as a dict of the fields given) from the
    arguments of :func:`sweep` and its deprecated keywords ``trace`` and ``trace_options``."""
    unknown = sorted(set(deprecated) - {"trace", "trace_options"})
    if unknown:
        raise InputError(f"sweep: unknown keyword(s) {', '.join(map(repr, unknown))}")
    if "trace" in deprecated:
        warnings.warn("sweep(trace=...) is deprecated: the traced parameter is param=",
                      DeprecationWarning, stacklevel=3)
        if param != "k" and param != deprecated["trace"]:
            raise InputError(f"sweep: param={param!r} and trace={deprecated['trace']!r}")
        param = deprecated["trace"]
    if "trace_options" in deprecated:
        warnings.warn("sweep(trace_options=...) is deprecated: use options=",
                      DeprecationWarning, stacklevel=3)
        if options is not None:
            raise InputError("sweep: options and trace_options given; options= alone")
        options = deprecated["trace_options"]
    if isinstance(options, TraceOptions):  # the fields not at their defaults, as a mapping
        default = TraceOptions()
        return param, {f.name: getattr(options, f.name) for f in fields(TraceOptions)
                       if getattr(options, f.name) != getattr(default, f.name)}
    if options is not None and not isinstance(options, Mapping):
        raise InputError(f"sweep: options must be a TraceOptions or a mapping of its "
                         f"fields, not {type(options).__name__}")
    return param, dict(options or {})


def _json_ready(opts: dict) -> dict:
    """Trace options as JSON-ready values (a MeshSpec as its fields)."""
    return {k: (dict(vars(v)) if hasattr(v, "__dataclass_fields__") else v)
            for k, v in opts.items()}


def load_sweep(path: str | Path, store: str | Path | None = None) -> Sweep:
    """A sweep written by :func:`sweep` (its netCDF file), with its checkpoint store
    (``store``, else the one it names, else ``<path>.tasks`` beside it) for
    :meth:`Sweep.branch`."""
    ds = open_sweep(path)
    where = None
    for cand in (store, ds.attrs.get("store"), f"{path}.tasks"):
        if cand and Path(cand).is_dir():
            where = cand
            break
    st = CheckpointStore(where) if where else None
    return Sweep(ds, st, json.loads(ds.attrs.get("last_run", "{}")))
