"""A sweep's records as one labelled xarray Dataset, written as netCDF.

Dimensions: ``model``, every swept parameter (in the order given), the traced parameter
on its output grid (its own name, e.g. ``k``), ``equilibrium`` (the coexisting
equilibria at that value, ordered by increasing d; NaN where fewer exist), ``fold`` and
``maxwell`` (the folds and Maxwell points of each traced branch, NaN-padded).

Variables over (model, swept..., traced, equilibrium): ``d``, ``energy`` (best
estimates: three-level extrapolations) and their error bars ``d_error``,
``energy_error``; the energy split on the finest mesh (``energy_stretch``,
``energy_couple``, ``energy_bend``); ``n_negative`` (negative eigenvalues of the reduced
Hessian), ``stable``, ``lowest`` (least energy of those coexisting),
``self_intersects``, ``interpenetrates``, ``min_gap``.  Over (model, swept..., traced):
``n_equilibria`` (NaN beyond where the branch reached, e.g. past the constriction
limit).  Per branch (model, swept...): ``converged`` (the task ran and its
branch reached its stop value or the constriction limit), ``seconds``, ``status``
(``done`` or the reason it failed), ``stopped``.  Folds: ``fold_<param>``, ``fold_d``,
``fold_energy`` with ``*_error``; Maxwell points: ``maxwell_<param>``,
``maxwell_energy`` with errors, ``maxwell_d_from``, ``maxwell_d_to``.  Attributes: the
scene, the traced parameter and range, the mesh, the fixed parameters, the trace
options, the versions (JSON text where structured), the checkpoint store.

The file is netCDF-3 (64-bit offsets), written with scipy: plain ``xarray.open_dataset``
reads it, as does any netCDF library; flags are stored as 0/1 (NaN where missing).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..files import atomic_path

__all__ = ["build_dataset", "write_netcdf", "open_sweep", "POINT_FIELDS"]

POINT_FIELDS = ("d", "d_error", "energy", "energy_error", "energy_stretch", "energy_couple",
                "energy_bend", "n_negative", "lowest", "self_intersects", "interpenetrates",
                "min_gap")


def _num(v) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def build_dataset(specs: Sequence, records: dict, models: Sequence[str],
                  over: dict[str, list], attrs: dict):
    """The Dataset of a sweep (module docstring) from its task specs and their records
    (key -> record; a task without a record is NaN, status ``missing``)."""
    import xarray as xr

    spec0 = specs[0]
    param = spec0.param
    values = np.asarray(spec0.values, dtype=float)
    names = list(over)
    shape = [len(models)] + [len(over[k]) for k in names]
    index = {m: i for i, m in enumerate(models)}
    pos = {k: {float(v): i for i, v in enumerate(over[k])} for k in names}

    def where(spec):
        return (index[spec.model],) + tuple(pos[k][float(v)] for k, v in spec.point)

    recs = {spec: records.get(spec.key()) for spec in specs}
    n_eq = max([1] + [max((len(e) for e in r.get("equilibria", []) if e is not None),
                          default=0)
                      for r in recs.values() if r and r.get("status") == "done"])
    for spec, r in list(recs.items()):  # a "done" record without its data: not usable
        if r and r.get("status") == "done" and not ("branch" in r and "equilibria" in r):
            recs[spec] = None
    n_fold = max([1] + [len(r["branch"].get("folds", [])) for r in recs.values()
                        if r and r.get("status") == "done"])
    n_mx = max([1] + [len(r.get("maxwell", [])) for r in recs.values()
                      if r and r.get("status") == "done"])
    nan = np.nan
    point = {f: np.full(shape + [len(values), n_eq], nan) for f in POINT_FIELDS}
    count = np.full(shape + [len(values)], nan)
    per = {f: np.full(shape, nan) for f in ("converged", "seconds", "n_folds")}
    status = np.full(shape, "missing", dtype=object)
    stopped = np.full(shape, "", dtype=object)
    fold = {f: np.full(shape + [n_fold], nan) for f in
            (f"fold_{param}", f"fold_{param}_error", "fold_d", "fold_d_error", "fold_energy",
             "fold_energy_error")}
    mx = {f: np.full(shape + [n_mx], nan) for f in
          (f"maxwell_{param}", f"maxwell_{param}_error", "maxwell_energy",
           "maxwell_energy_error", "maxwell_d_from", "maxwell_d_to")}
    for spec, r in recs.items():
        at = where(spec)
        if r is None:
            continue
        per["seconds"][at] = _num(r.get("seconds"))
        if r.get("status") != "done":
            status[at] = f"failed: {r.get('reason', '')}"
            per["converged"][at] = 0.0
            continue
        status[at], stopped[at] = "done", r.get("stopped", "")
        per["converged"][at] = float(bool(r.get("complete", False)))
        folds = r["branch"].get("folds", [])
        per["n_folds"][at] = len(folds)
        for j, eqs in enumerate(r["equilibria"]):
            if eqs is None:  # beyond where the branch reached: NaN, not 0
                continue
            count[at + (j,)] = len(eqs)
            for q, e in enumerate(eqs):
                for f in POINT_FIELDS:
                    point[f][at + (j, q)] = _num(e.get(f))
        for q, f in enumerate(folds):
            err = f.get("error") or {}
            fold[f"fold_{param}"][at + (q,)] = _num(f.get(param))
            fold[f"fold_{param}_error"][at + (q,)] = _num(err.get("value"))
            fold["fold_d"][at + (q,)] = _num(f.get("d"))
            fold["fold_d_error"][at + (q,)] = _num(err.get("d"))
            fold["fold_energy"][at + (q,)] = _num(f.get("energy"))
            fold["fold_energy_error"][at + (q,)] = _num(err.get("energy"))
        for q, m in enumerate(r.get("maxwell", [])):
            mx[f"maxwell_{param}"][at + (q,)] = _num(m["value"])
            mx[f"maxwell_{param}_error"][at + (q,)] = _num(m["value_error"])
            mx["maxwell_energy"][at + (q,)] = _num(m["energy"])
            mx["maxwell_energy_error"][at + (q,)] = _num(m["energy_error"])
            mx["maxwell_d_from"][at + (q,)] = _num(m["d_from"])
            mx["maxwell_d_to"][at + (q,)] = _num(m["d_to"])
    base = ["model"] + names
    stable = np.where(np.isnan(point["n_negative"]), nan, (point["n_negative"] == 0) * 1.0)
    data = {f: (base + [param, "equilibrium"], a) for f, a in point.items()}
    data["stable"] = (base + [param, "equilibrium"], stable)
    data["n_equilibria"] = (base + [param], count)
    data.update({f: (base, a) for f, a in per.items()})
    data["status"] = (base, status.astype(str))
    data["stopped"] = (base, stopped.astype(str))
    data.update({f: (base + ["fold"], a) for f, a in fold.items()})
    data.update({f: (base + ["maxwell"], a) for f, a in mx.items()})
    coords = {"model": list(models), **{k: np.asarray(over[k], dtype=float) for k in names},
              param: values, "equilibrium": np.arange(n_eq), "fold": np.arange(n_fold),
              "maxwell": np.arange(n_mx)}
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update({k: (json.dumps(v) if isinstance(v, (dict, list, tuple)) else v)
                     for k, v in attrs.items()})
    ds.attrs["swept"] = json.dumps(names)
    ds.attrs["traced"] = param
    ds.attrs["created"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return ds


def write_netcdf(ds, path: str | Path) -> Path:
    """Write the Dataset as netCDF-3 atomically (a temporary file, then renamed)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="scipy", format="NETCDF3_64BIT")
    return path


def open_sweep(path: str | Path):
    """The Dataset of a sweep file, read into memory (the file is closed)."""
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise InputError(f"no sweep file {path}")
    try:
        with xr.open_dataset(path, engine="scipy") as ds:
            out = ds.load()
    except (OSError, ValueError, TypeError) as exc:
        first = " ".join(str(exc).split("\n")[0].split()).removeprefix("Error: ")
        hint = (" (a casshell JSON file: casshell phase reads the .nc file that casshell "
                "sweep writes)" if path.read_bytes()[:1] in (b"{", b"[") else "")
        raise InputError(f"{path} is not a netCDF file casshell can read ({first}){hint}") from None
    if "traced" not in out.attrs or "swept" not in out.attrs:
        raise InputError(f"{path} is not a casshell sweep (no 'traced'/'swept' attributes)")
    return out
