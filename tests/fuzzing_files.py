"""Damaged and mismatched casshell files for the loaders (the fuzz campaign's loader
cases, benchmarks/fuzz_campaign.py; tests/test_reliability.py): each must load if intact
and otherwise be refused with an InputError naming the file."""
from __future__ import annotations

import json
import traceback
import warnings
from pathlib import Path

import numpy as np

import casshell
from casshell.errors import InputError
from fuzzing import _WARNING, NumpyDraw

# Damaged and mismatched casshell files: Solution.load and Branch.load must load what is
# intact (optional keys dropped, unknown keys added) and refuse the rest with an
# InputError naming the file; never another exception.
SOLUTION_REQUIRED = ("format", "version", "n", "scene", "model", "params", "energy", "d",
                     "converged", "status", "s", "rt", "zt", "psit", "sm", "fs", "es", "ephi",
                     "Ks", "Kphi", "eta")
SOLUTION_OPTIONAL = ("error", "energy_mesh", "d_mesh", "energy_split_mesh", "iterations",
                     "seconds", "stationarity", "self_intersects", "interpenetrates",
                     "min_gap", "mesh", "options", "versions", "message", "n_negative",
                     "stable", "other_equilibria", "max_abs_eta")
BRANCH_REQUIRED = ("format", "version", "scene", "model", "param", "params", "n", "points")
BRANCH_OPTIONAL = ("method", "folds", "stopped", "seconds", "versions", "options", "nodes",
                   "derived", "states", "maxwell", "lowest")
ARRAYS = {"solution": ("s", "rt", "zt", "psit", "sm", "fs", "es", "ephi", "Ks", "Kphi", "eta"),
          "branch": ("nodes",)}
LOADER_KINDS = ("intact", "truncated", "empty", "not_json", "binary", "not_utf8",
                "top_level_array", "wrong_format", "no_format", "future_version",
                "version_zero", "version_string", "version_bool", "drop_required",
                "drop_optional", "extra_key", "null_required", "wrong_type", "short_array",
                "long_array", "string_in_array", "n_float", "n_negative", "unknown_scene",
                "unknown_model", "params_not_object", "params_unknown_name",
                "params_missing_name", "byte_flip", "directory", "missing_file")
SOLUTION_KINDS = ("status_bad", "mesh_bad", "converged_string")
BRANCH_KINDS = ("points_not_list", "point_missing_key", "point_value_string", "states_count",
                "state_size", "nodes_order", "fold_after", "param_unknown", "derived_unknown",
                "options_bad")
LOADER_OUTCOMES = ("loaded", "refused", "refused_without_path", "crash")
LOADER_ANOMALIES = ("crash", "refused_without_path", "corrupt_loaded", "valid_refused")


def _wrong_type(value):
    """A JSON value of another type."""
    if isinstance(value, dict):
        return [1, 2]
    if isinstance(value, list):
        return {"a": 1}
    if isinstance(value, str):
        return 5
    if isinstance(value, bool):
        return "yes"
    return "x"


def mutate_file(draw, kind: str, data: dict, what: str) -> tuple[bytes | None, str, str]:
    """(file bytes, expectation, detail) for one damage of the file ``data`` (a
    ``what`` = "solution" or "branch" file); bytes None: "directory" or "missing_file".
    The expectation is "load", "refuse" or "either" (a flipped byte may leave valid
    JSON, e.g. another digit)."""
    d = json.loads(json.dumps(data))
    required = SOLUTION_REQUIRED if what == "solution" else BRANCH_REQUIRED
    optional = SOLUTION_OPTIONAL if what == "solution" else BRANCH_OPTIONAL
    text = json.dumps(d).encode()
    if kind == "intact":
        return text, "load", ""
    if kind == "truncated":
        cut = draw.integer(0, len(text) - 1)
        return text[:cut], "refuse", f"cut at {cut} of {len(text)}"
    if kind == "empty":
        return b"", "refuse", ""
    if kind == "not_json":
        return b"casshell solution, honest", "refuse", ""
    if kind == "binary":
        return bytes(draw.integer(0, 255) for _ in range(64)), "refuse", ""
    if kind == "not_utf8":
        return b'{"format": "\xff\xfe"}', "refuse", ""
    if kind == "top_level_array":
        return json.dumps([d]).encode(), "refuse", ""
    if kind == "byte_flip":
        i = draw.integer(0, len(text) - 1)
        flipped = text[:i] + bytes([text[i] ^ (1 << draw.integer(0, 7))]) + text[i + 1:]
        return flipped, "either", f"byte {i}"
    if kind in ("directory", "missing_file"):
        return None, "refuse", ""
    detail = ""
    if kind == "wrong_format":
        d["format"] = "casshell.solution" if what == "branch" else "casshell.branch"
    elif kind == "no_format":
        del d["format"]
    elif kind == "future_version":
        d["version"] = 99
    elif kind == "version_zero":
        d["version"] = 0
    elif kind == "version_string":
        d["version"] = str(d["version"])
    elif kind == "version_bool":
        d["version"] = True
    elif kind == "drop_required":
        detail = draw.choice([k for k in required if k in d])
        del d[detail]
    elif kind == "drop_optional":
        detail = draw.choice([k for k in optional if k in d])
        del d[detail]
        return json.dumps(d).encode(), "load", detail
    elif kind == "extra_key":
        d["from_the_future"] = {"x": [1, 2, 3]}
        return json.dumps(d).encode(), "load", ""
    elif kind == "null_required":  # null is NaN for a number: only the others
        detail = draw.choice([k for k in required if k in d and k not in ("energy", "d")])
        d[detail] = None
    elif kind == "wrong_type":
        detail = draw.choice([k for k in required if k in d])
        d[detail] = _wrong_type(d[detail])
    elif kind in ("short_array", "long_array", "string_in_array"):
        detail = draw.choice(ARRAYS[what])
        arr = d[detail]
        if kind == "short_array":
            d[detail] = arr[: draw.integer(0, len(arr) - 1)]
        elif kind == "long_array":
            d[detail] = arr + arr[: draw.integer(1, len(arr))]
        else:
            arr[draw.integer(0, len(arr) - 1)] = "x"
    elif kind == "n_float":
        d["n"] = d["n"] + 0.5
    elif kind == "n_negative":
        d["n"] = -draw.integer(1, 10)
    elif kind == "unknown_scene":
        d["scene"] = "torus"
    elif kind == "unknown_model":
        d["model"] = "elastic"
    elif kind == "params_not_object":
        d["params"] = list(d["params"].values())
    elif kind == "params_unknown_name":
        d["params"]["thickness"] = 0.1
    elif kind == "params_missing_name":
        detail = draw.choice(sorted(d["params"]))
        del d["params"][detail]
    elif kind == "status_bad":
        d["status"] = {"solver": "magic", "reason": "converged"}
    elif kind == "mesh_bad":
        d["mesh"] = {**d["mesh"], "kind": "hexagonal"}
    elif kind == "converged_string":
        d["converged"] = "false"
    elif kind == "points_not_list":
        d["points"] = {"0": d["points"][0]}
    elif kind == "point_missing_key":
        i = draw.integer(0, len(d["points"]) - 1)
        detail = draw.choice([d["param"], "d", "energy"])
        del d["points"][i][detail]
    elif kind == "point_value_string":
        d["points"][draw.integer(0, len(d["points"]) - 1)]["energy"] = "0.1"
    elif kind == "states_count":
        d["states"] = d["states"][:-1]
    elif kind == "state_size":
        i = draw.integer(0, len(d["states"]) - 1)
        j = draw.integer(0, 1)
        d["states"][i][j] = d["states"][i][j][:-draw.integer(1, 5)]
    elif kind == "nodes_order":
        d["nodes"] = d["nodes"][::-1]
    elif kind == "fold_after":
        d["folds"] = [{d["param"]: 1.0, "d": 0.0, "energy": 0.0, "after": len(d["points"]) + 3}]
    elif kind == "param_unknown":
        d["param"] = "q"
    elif kind == "derived_unknown":
        d["derived"] = ["zz"]
    elif kind == "options_bad":
        d["options"] = {"max_angle": 400}
    else:
        raise ValueError(f"unknown loader case {kind!r}")
    return json.dumps(d).encode(), "refuse", detail


def loader_files(folder: Path) -> dict[str, dict]:
    """Intact casshell files to damage: a solution, and a branch as ``casshell trace
    --out`` writes it (with states and the extra keys of the command line)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", _WARNING)
        sol = casshell.solve("sphere", "classical", n=32, params={"k0": 1.5}, contact=False)
        br = casshell.trace("sphere", "classical", "k0", 1.0, 1.3, n=32, progress=False,
                            max_step=0.2, contact=False)
    sol.save(folder / "solution.json")
    br.save(folder / "branch.json", states=True,
            extra={"maxwell": [], "lowest": [{"k0": 1.0, "d": 0.0, "energy": 0.0}]})
    return {what: json.loads((folder / f"{what}.json").read_text())
            for what in ("solution", "branch")}


def run_loader_case(draw, folder: Path, files: dict, index: int) -> dict:
    """Damage one file at random (:func:`mutate_file`), load it, classify the outcome."""
    what = draw.choice(("solution", "branch"))
    kind = draw.choice(LOADER_KINDS + (BRANCH_KINDS if what == "branch" else SOLUTION_KINDS))
    data, expect, detail = mutate_file(draw, kind, files[what], what)
    path = folder / f"case{index}.json"
    if kind == "directory":
        path.mkdir()
    elif data is not None:
        path.write_bytes(data)
    load = casshell.Solution.load if what == "solution" else casshell.Branch.load
    out = {"file": what, "kind": kind, "detail": detail, "expect": expect, "anomalies": []}
    try:
        load(path)
        out["outcome"] = "loaded"
    except InputError as exc:
        out["message"] = str(exc)
        out["outcome"] = "refused" if str(path) in str(exc) else "refused_without_path"
    except Exception as exc:  # noqa: BLE001 - what the campaign hunts
        out.update(outcome="crash", message=f"{type(exc).__name__}: {exc}",
                   traceback=traceback.format_exc())
    if out["outcome"] in ("crash", "refused_without_path"):
        out["anomalies"].append(out["outcome"])
    if expect == "refuse" and out["outcome"] == "loaded":
        out["anomalies"].append("corrupt_loaded")
    if expect == "load" and out["outcome"] != "loaded":
        out["anomalies"].append("valid_refused")
    return out


def loader_campaign(cases: int, seed: int, keep: int = 5) -> dict:
    import tempfile

    draw = NumpyDraw(np.random.default_rng(seed))
    counts = {k: 0 for k in LOADER_OUTCOMES}
    anomalies = {k: 0 for k in LOADER_ANOMALIES}
    kinds: dict[str, int] = {}
    bad = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = loader_files(folder)
        for i in range(cases):
            res = run_loader_case(draw, folder, files, i)
            counts[res["outcome"]] += 1
            kinds[res["kind"]] = kinds.get(res["kind"], 0) + 1
            for a in res["anomalies"]:
                anomalies[a] += 1
            if res["anomalies"] and len(bad) < keep:
                bad.append(res)
    return {"cases": cases, "seed": seed, "counts": counts, "anomalies": anomalies,
            "kinds": dict(sorted(kinds.items())), "anomalous": bad}

