"""Fuzz campaign: casshell.solve on random smooth scenes and random (also bad) inputs.

Run:  python benchmarks/fuzz_campaign.py --cases 1000 --seed 0 [--loader-cases 500]
      [--environment 24]

Every case is classified (:func:`run_case`) as one of

* ``converged_ok``: ``converged=True``, finite energy and d (the reported values and
  the plain ones on the mesh), and the independent stationarity check
  (:func:`casshell.verify.stationarity.projected_gradient`) passes (below THRESHOLD, or
  within 10 x the rounding floor of a stiff case);
* ``converged_but_failed_check``: ``converged=True`` but the check fails, the mesh
  energy (``energy_mesh``) disagrees with the numpy re-implementation, or energy/d are
  not finite (must be 0);
* ``not_converged``: ``converged=False`` with a non-empty message;
* ``input_error``: :class:`casshell.InputError` with a non-empty message;
* ``other_casshell_error``: another :class:`casshell.CasshellError` with a message;
* ``crash``: any other exception (tracebacks of the first few are kept).

Apart from the category, three anomalies are counted (each must be 0):
``empty_message`` (an error or a non-convergence without a message),
``bad_input_accepted`` (input known to be bad, :func:`expected_input_errors`, that did
not raise InputError) and ``checker_exception`` (the independent check itself failed).

Loader cases (``--loader-cases``, :func:`loader_campaign`): a saved solution and a
branch (as ``casshell trace --out`` writes it) damaged at random, one of
:data:`LOADER_KINDS` (truncated, not JSON, a newer version, a dropped key, an array of
the wrong length, parameters that do not fit the scene, ...): each must load if intact
(optional keys dropped, unknown keys added) and otherwise be refused with an InputError
naming the file.  Outcomes ``loaded``, ``refused``, ``refused_without_path``, ``crash``;
anomalies (each must be 0) ``crash``, ``refused_without_path``, ``corrupt_loaded``,
``valid_refused``.

Environment cases (``--environment``, :func:`environment_campaign`): ``casshell solve``
in a fresh process under one fault of the compiled-kernel cache (:data:`ENV_FAULTS`:
libraries truncated, half-written, garbage (also with a matching checksum), emptied or
without their checksum; a compiler that writes empty files; no compiler; a read-only
cache; a full disk; a file where the cache should be; ``CASSHELL_JIT=0``).  Each must
exit 0 without a traceback and with at most a one-line warning, give the energy and d
of a clean run to 1e-12, and leave the cache healthy (damaged libraries rebuilt and
verified, no empty or half-written library, a read-only cache untouched).  Outcomes
``ok`` and the failures ``failed``, ``traceback``, ``noisy``, ``wrong_numbers``,
``cache_not_healthy`` (each must be 0).

The generator (:func:`make_case`) is written against a small ``draw`` interface so
that the same code serves this script (:class:`NumpyDraw`, a seeded numpy RNG) and the
property-based test ``tests/test_fuzz.py`` (a hypothesis adapter there).

Scenes: the unit sphere (two poles), a spherical cap (pole + free edge, either way
round), a flat disc (pole + free edge) and a spherical band (two free edges).  The
intrinsic geometry of each of f0s, f0phi, k0s, k0phi is a constant plus smoothed steps
``a H((s - p)/w)`` (shared positions/widths, ``H = (1 + tanh)/2``) plus sines.  All
numbers are scene parameters, so the NLP of a template is built once per (model, n).
Templates come in a "strict" variant (Param bounds: t > 0, widths > 0) and a "lenient"
one (no bounds at all: casshell's own checks must catch bad values).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

_ROOT = str(Path(__file__).resolve().parents[1])
if _ROOT not in sys.path:  # run from a source checkout: use its casshell
    sys.path.insert(0, _ROOT)

import casshell  # noqa: E402
from casshell.errors import CasshellError, InputError  # noqa: E402
from casshell.problem.scene import FREE, POLE, Param, Scene  # noqa: E402
from casshell.results import versions  # noqa: E402
from casshell.verify.stationarity import THRESHOLD, projected_gradient, rounding_floor  # noqa: E402

_WARNING = getattr(casshell, "CasshellWarning", UserWarning)  # solve()'s warnings
FUNCS = ("f0s", "f0phi", "k0s", "k0phi")
CATEGORIES = ("converged_ok", "converged_but_failed_check", "not_converged", "input_error",
              "other_casshell_error", "crash")
ANOMALIES = ("empty_message", "bad_input_accepted", "checker_exception")
GEOMETRIES = ("sphere", "cap", "cap_rev", "disc", "band")
LENGTHS = {"sphere": (math.pi,), "cap": (1.0, 1.8, 2.6), "cap_rev": (1.2, 2.2),
           "disc": (0.8, 1.5), "band": (1.5, 2.3)}
BAND_OFFSET = 0.4
CONSTRAINT_TOL = 1e-9  # compatibility residual of a converged solution (casshell: 1e-10)
ENERGY_RTOL = 1e-12


# ---------------------------------------------------------------------------- draws
class NumpyDraw:
    """The draw interface on a numpy Generator."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def uniform(self, lo, hi):
        return float(self.rng.uniform(lo, hi))

    def loguniform(self, lo, hi):
        return float(math.exp(self.rng.uniform(math.log(lo), math.log(hi))))

    def integer(self, lo, hi):  # inclusive
        return int(self.rng.integers(lo, hi + 1))

    def choice(self, seq):
        return seq[int(self.rng.integers(len(seq)))]

    def chance(self, p):
        """True with probability p."""
        return bool(self.rng.random() < p)


# ---------------------------------------------------------------------------- scenes
_TEMPLATES: dict[tuple, Scene] = {}


def _midline(geom: str, L: float):
    if geom == "disc":
        return lambda s: (s, 0 * s, 0 * s)
    off = {"sphere": 0.0, "cap": 0.0, "cap_rev": math.pi - L, "band": BAND_OFFSET}[geom]
    return lambda s: (ca.sin(s + off), -ca.cos(s + off), s + off)


def _ends(geom: str):
    return {"sphere": (POLE, POLE), "cap": (POLE, FREE), "cap_rev": (FREE, POLE),
            "disc": (POLE, FREE), "band": (FREE, FREE)}[geom]


def template(geom: str, L: float, nsteps: int, nsines: int, lenient: bool) -> Scene:
    """The (cached) scene of one structure; every number is a parameter."""
    key = (geom, L, nsteps, nsines, lenient)
    if key in _TEMPLATES:
        return _TEMPLATES[key]
    pos = None if lenient else 0.0
    params = [Param("t", 0.1, "thickness", lower=pos)]
    params += [Param(f"{f}_c", 1.0, f"constant part of {f}") for f in FUNCS]
    for k in range(nsteps):
        params += [Param(f"p{k}", 0.5 * L, f"position of step {k}"),
                   Param(f"w{k}", 0.1, f"width of step {k}", lower=pos)]
        params += [Param(f"{f}_a{k}", 0.0, f"height of step {k} in {f}") for f in FUNCS]
    for j in range(nsines):
        params += [Param(f"om{j}", 1.0, f"frequency of sine {j}"),
                   Param(f"ph{j}", 0.0, f"phase of sine {j}")]
        params += [Param(f"{f}_b{j}", 0.0, f"amplitude of sine {j} in {f}") for f in FUNCS]

    def intrinsic(s, p):
        out = []
        for f in FUNCS:
            v = p[f"{f}_c"] + 0 * s
            for k in range(nsteps):
                v = v + p[f"{f}_a{k}"] * 0.5 * (1 + ca.tanh((s - p[f"p{k}"]) / p[f"w{k}"]))
            for j in range(nsines):
                v = v + p[f"{f}_b{j}"] * ca.sin(p[f"om{j}"] * s + p[f"ph{j}"])
            out.append(v)
        return tuple(out)

    def features(p):
        return [(p[f"p{k}"], p[f"w{k}"]) for k in range(nsteps)]

    name = f"fuzz_{geom}_{L:g}_{nsteps}s{nsines}_{'lenient' if lenient else 'strict'}"
    sc = Scene(name=name, length=L, midline=_midline(geom, L), intrinsic=intrinsic,
               params=tuple(params), ends=_ends(geom), features=features,
               description="random smooth scene of the fuzz campaign")
    _TEMPLATES[key] = sc
    return sc


# ---------------------------------------------------------------------------- cases
@dataclass
class Case:
    scene: Scene
    model: str
    n: object
    params: dict
    error_estimate: bool = True
    bad: list = field(default_factory=list)  # why this input must raise InputError
    template_key: tuple = ()  # (geometry, L, nsteps, nsines, lenient)

    def describe(self) -> dict:
        return {"scene": self.scene.name, "model": self.model, "n": repr(self.n),
                "params": {k: repr(v) for k, v in self.params.items()},
                "error_estimate": self.error_estimate, "bad": list(self.bad)}


BAD_KINDS = ("t_negative", "t_zero", "nan", "inf", "zero_width", "huge_curvature",
             "stretch_nonpositive", "unknown_name", "bad_n")


def make_case(draw, n_range=(16, 800), bad_rate=0.3) -> Case:
    """One random case (see module docstring); ``bad`` lists the reasons it must fail."""
    geom = draw.choice(GEOMETRIES)
    L = draw.choice(LENGTHS[geom])
    nsteps = draw.integer(0, 3)
    nsines = draw.integer(0, 2)
    lenient = draw.chance(0.5)
    sc = template(geom, L, nsteps, nsines, lenient)
    model = draw.choice(("classical", "large-bending"))
    curv = 0.0 if geom == "disc" else 1.0  # curvature of the undeformed midline
    p = {"t": draw.loguniform(0.005, 0.4)}
    fbase = draw.uniform(0.6, 1.4)
    p["f0s_c"] = fbase
    p["f0phi_c"] = fbase if draw.chance(0.5) else draw.uniform(0.6, 1.4)
    p["k0s_c"] = curv + draw.uniform(-1.5, 1.5)
    p["k0phi_c"] = p["k0s_c"] if draw.chance(0.5) else curv + draw.uniform(-1.5, 1.5)
    for k in range(nsteps):
        p[f"p{k}"] = draw.uniform(-0.1 * L, 1.1 * L)
        p[f"w{k}"] = draw.loguniform(0.02, 0.5)
        for f in FUNCS:
            amp = 0.3 if f.startswith("f") else 6.0
            p[f"{f}_a{k}"] = draw.uniform(-amp, amp) if draw.chance(0.6) else 0.0
    for j in range(nsines):
        p[f"om{j}"] = draw.uniform(0.5, 6.0)
        p[f"ph{j}"] = draw.uniform(0.0, 2 * math.pi)
        for f in FUNCS:
            amp = 0.1 if f.startswith("f") else 2.0
            p[f"{f}_b{j}"] = draw.uniform(-amp, amp) if draw.chance(0.5) else 0.0
    n = draw.integer(*n_range)
    if draw.chance(0.9):
        n += n % 2  # mostly even meshes; odd ones are bad input
    error_estimate = draw.chance(0.8)
    case = Case(sc, model, n, p, error_estimate,
                template_key=(geom, L, nsteps, nsines, lenient))

    if draw.chance(bad_rate):
        kind = draw.choice(BAD_KINDS)
        if kind == "t_negative":
            p["t"] = -draw.loguniform(1e-3, 1.0)
        elif kind == "t_zero":
            p["t"] = 0.0
        elif kind in ("nan", "inf"):
            key = draw.choice(sorted(p))
            p[key] = float("nan") if kind == "nan" else draw.choice((math.inf, -math.inf))
        elif kind == "zero_width" and nsteps:
            k = draw.integer(0, nsteps - 1)
            p[f"w{k}"] = 0.0
            p[f"p{k}"] = draw.uniform(0.05 * L, 0.95 * L)
            for f in FUNCS:
                p[f"{f}_a{k}"] = p[f"{f}_a{k}"] or 0.1
        elif kind == "huge_curvature":
            p["k0s_c"] = draw.choice((1.0, -1.0)) * draw.loguniform(1e2, 1e8)
        elif kind == "stretch_nonpositive":
            f = draw.choice(("f0s", "f0phi"))
            if nsteps and draw.chance(0.5):
                k = draw.integer(0, nsteps - 1)
                p[f"p{k}"] = draw.uniform(0.2 * L, 0.8 * L)
                p[f"{f}_a{k}"] = -(p[f"{f}_c"] + 0.6 + draw.uniform(0.0, 1.0))
            else:
                p[f"{f}_c"] = draw.uniform(-1.0, 0.0)
        elif kind == "unknown_name":
            p[draw.choice(("thickness", "T", "t0", "f0s", "w9"))] = 0.1
        elif kind == "bad_n":
            case.n = draw.choice((8, 15, 17, 101, 0, -4, 100.0, "100", True, None))
    case.bad = expected_input_errors(case)
    return case


def expected_input_errors(case: Case) -> list[str]:
    """Reasons (visible without solving) why casshell must raise InputError on ``case``."""
    sc, p, n = case.scene, case.params, case.n
    why = []
    unknown = sorted(set(p) - set(sc.names))
    if unknown:
        why.append(f"unknown parameters {unknown}")
    bad_values = sorted(k for k, v in p.items() if not math.isfinite(v))
    if bad_values:
        why.append(f"non-finite {bad_values}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 16 or n % 2:
        why.append(f"bad n={n!r}")
    if p.get("t", 1.0) <= 0:
        why.append(f"t={p['t']:g} <= 0")
    if why:
        return why
    full = {**sc.defaults(), **p}
    s = np.unique(np.concatenate([sc.sample(full, 4001),
                                  [p[f"p{k}"] for k in range(_nsteps(sc))
                                   if 0 <= p[f"p{k}"] <= sc.length]]))
    with np.errstate(all="ignore"):
        g = sc.evaluate(s, full)
    for key in ("f0s", "f0phi"):
        if np.any(np.isnan(g[key])):
            why.append(f"{key} is NaN somewhere")
        elif np.min(g[key]) < -1e-6:
            why.append(f"{key} = {np.min(g[key]):.3g} < 0 somewhere")
    for key in ("k0s", "k0phi"):
        if not np.all(np.isfinite(g[key])):
            why.append(f"{key} not finite somewhere")
    if case.model == "large-bending" and not why:
        if np.nanmax(np.abs(g["eta"])) >= 1 + 1e-9:
            why.append(f"|eta| = {np.nanmax(np.abs(g['eta'])):.3g} >= 1")
    return why


def _nsteps(sc: Scene) -> int:
    return sum(1 for name in sc.names if name.startswith("w") and name[1:].isdigit())


# ---------------------------------------------------------------------------- running
def check_solution(sol, scene: Scene) -> tuple[bool, str, dict]:
    """Whether a converged solution passes the independent checks (and why not)."""
    chk = projected_gradient(sol, scene)
    info = {k: chk[k] for k in ("relative", "global_relative", "absolute", "constraint",
                                "boundary", "energy")}
    info["worst"] = chk["worst"]
    info["casshell_stationarity"] = sol.stationarity
    problems = []
    values = {"energy": sol.energy, "d": sol.d, "energy_mesh": sol.energy_mesh,
              "d_mesh": sol.d_mesh}
    if not all(math.isfinite(v) for v in values.values()):
        problems.append(" ".join(f"{k}={v!r}" for k, v in values.items()))
    if not chk["relative"] <= THRESHOLD:
        # a stiff case may sit at its rounding floor (casshell accepts within 10x of it)
        floor = rounding_floor(sol, scene)
        info["rounding_floor"] = floor
        if not chk["relative"] <= 10 * floor:
            problems.append(f"relative stationarity {chk['relative']:.3g} > {THRESHOLD:g} "
                            f"and > 10 x its rounding floor {floor:.3g}")
    if not chk["constraint"] <= CONSTRAINT_TOL:
        problems.append(f"constraint {chk['constraint']:.3g} > {CONSTRAINT_TOL:g}")
    if not chk["boundary"] <= 1e-12:
        problems.append(f"pole condition violated by {chk['boundary']:.3g}")
    tol = ENERGY_RTOL * max(chk["energy_magnitude"], 1e-300)
    if not abs(chk["energy"] - sol.energy_mesh) <= tol:  # the plain value on the mesh
        problems.append(f"energy_mesh {sol.energy_mesh!r} vs numpy {chk['energy']!r}")
    return not problems, "; ".join(problems), info


def run_case(case: Case) -> dict:
    """Solve one case and classify the outcome (module docstring).

    ``category`` is one of CATEGORIES; ``anomalies`` lists what else is wrong with the
    outcome: ``empty_message`` (an error or non-convergence without a message),
    ``bad_input_accepted`` (input that :func:`expected_input_errors` knows to be bad
    did not raise InputError), ``checker_exception`` (the independent check itself
    failed: a bug of the checker, counted apart from casshell's crashes).
    """
    out = {"case": case.describe(), "anomalies": []}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # they repeat sol.message, which is recorded
            warnings.simplefilter("ignore", _WARNING)
            sol = casshell.solve(case.scene, case.model, n=case.n, params=case.params,
                                 error_estimate=case.error_estimate, contact=False)
    except InputError as exc:
        out.update(category="input_error", message=str(exc), error_type=type(exc).__name__)
    except CasshellError as exc:
        out.update(category="other_casshell_error", message=str(exc),
                   error_type=type(exc).__name__)
    except Exception as exc:  # noqa: BLE001 - this is what the campaign hunts
        out.update(category="crash", error_type=type(exc).__name__,
                   message=str(exc), traceback=traceback.format_exc())
    else:
        out.update(converged=sol.converged, status=str(sol.status), message=sol.message,
                   stationarity=sol.stationarity)
        if sol.converged:
            try:
                ok, why, info = check_solution(sol, case.scene)
            except Exception as exc:  # noqa: BLE001 - a failure of the checker itself
                out["anomalies"].append("checker_exception")
                out.update(category="converged_but_failed_check", problem="checker_exception",
                           error_type=type(exc).__name__, check_error=str(exc),
                           traceback=traceback.format_exc())
            else:
                out.update(check=info)
                out.update(category="converged_ok" if ok else "converged_but_failed_check")
                if not ok:
                    out["problem"] = why
        else:
            out["category"] = "not_converged"
    if out["category"] != "converged_ok" and not str(out.get("message", "")).strip():
        out["anomalies"].append("empty_message")
    if case.bad and out["category"] != "input_error":
        out["anomalies"].append("bad_input_accepted")
        out["bad_input_accepted"] = case.bad
    out["seconds"] = time.perf_counter() - t0
    return out


# ---------------------------------------------------------------------------- loaders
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


# ---------------------------------------------------------------------------- environment
# Faults of the compiled-kernel cache's environment (benchmarks/env_faults.py): each case
# runs ``casshell solve --json`` in a fresh process with one fault and must exit 0,
# without a traceback, with at most one line on stderr (the one-line warning), the same
# energy and d as a clean run (to 1e-12), and a cache left healthy (damaged libraries
# rebuilt and verified, nothing half-written or poisoned).
ENV_FAULTS = ("truncated", "half", "garbage", "empty", "garbage, checksum to match",
              "missing checksum", "empty-writing compiler", "no compiler", "read-only cache",
              "full disk", "cache path is a file", "CASSHELL_JIT=0")
ENV_OUTCOMES = ("ok", "failed", "traceback", "noisy", "wrong_numbers", "cache_not_healthy")
ENV_MODELS = ("classical", "large-bending")
ENV_NS = (200, 400)
ENV_REFERENCE = (1.0, 0.3)  # (k, w) of the runs that fill the caches to damage


def _env_solve(cache: Path, argv: list[str], prelude: str = "", **extra):
    import os
    import subprocess

    env = {k: v for k, v in os.environ.items() if k not in ("CASSHELL_JIT", "CASSHELL_CACHE_MAX_MB")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (_ROOT, env.get("PYTHONPATH")) if p)
    env["CASSHELL_CACHE"] = str(cache)
    env.update(extra)
    code = prelude + ("import sys\nfrom casshell.app.cli import main\n"
                      f"sys.exit(main({argv!r}))\n")
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=600)


def _argv(model: str, n: int, k: float, w: float) -> list[str]:
    return ["solve", "volvox", "--model", model, "--n", str(n), "--set", f"k={k!r}",
            "--set", f"w={w!r}", "--json"]


def environment_case(faults, draw, work: Path, references: dict, index: int,
                     kind: str | None = None) -> dict:
    """One environment fault (module comment above): run and classify.  A damaged
    cache is a copy of the cache a clean run of the same solve filled (``references``,
    by model and n), so that every library in it is one the run loads."""
    import shutil

    kind = kind or draw.choice(ENV_FAULTS)
    model, n = draw.choice(ENV_MODELS), draw.choice(ENV_NS)
    k, w = round(draw.uniform(0.0, 5.0), 6), round(draw.uniform(0.2, 0.4), 6)
    reference_cache = references.get((model, n))
    if kind in faults.DAMAGE or kind in ("missing checksum", "read-only cache"):
        k, w = ENV_REFERENCE
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", _WARNING)
        ref = casshell.solve("volvox", model, n=n, params={"k": k, "w": w}, contact=False)
    cache = work / f"cache{index}"
    extra, prelude, damaged = {}, "", []
    if kind in faults.DAMAGE or kind == "missing checksum":
        shutil.copytree(reference_cache, cache)
        libs = faults.libraries(cache)
        damaged = [lib for lib in libs if draw.chance(0.5)] or [draw.choice(libs)]
        for lib in damaged:
            if kind == "missing checksum":
                lib.with_name(lib.name + ".sha256").unlink()
            else:
                faults.DAMAGE[kind](lib, lib.read_bytes())
    elif kind == "empty-writing compiler":
        extra["PATH"] = faults.install_compiler(work / f"bin{index}", faults.EMPTY_COMPILER)
    elif kind == "no compiler":
        (work / f"empty{index}").mkdir()
        extra["PATH"] = str(work / f"empty{index}")
    elif kind == "read-only cache":
        shutil.copytree(reference_cache, cache)
        for lib in faults.libraries(cache):  # some libraries missing: built privately
            if draw.chance(0.5):
                lib.unlink()
                lib.with_name(lib.name + ".sha256").unlink()
        prelude = faults.simulation_prelude(cache, "read-only")
    elif kind == "full disk":
        prelude = faults.simulation_prelude(cache, "full")
    elif kind == "cache path is a file":
        cache.write_text("not a directory")
    elif kind == "CASSHELL_JIT=0":
        extra["CASSHELL_JIT"] = "0"
    before = {p: p.stat().st_mtime_ns for p in cache.rglob("*")} if kind == "read-only cache" else {}
    out = _env_solve(cache, _argv(model, n, k, w), prelude, **extra)
    res = {"fault": kind, "model": model, "n": n, "k": k, "w": w, "returncode": out.returncode,
           "stderr": out.stderr[-2000:], "damaged": len(damaged)}
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    if "Traceback" in out.stderr:
        res["outcome"] = "traceback"
    elif out.returncode != 0:
        res["outcome"] = "failed"
    elif len(lines) > 1:
        res["outcome"] = "noisy"
    else:
        got = json.loads(out.stdout)
        same = all(abs(got[key] - getattr(ref, key)) <= 1e-12 * abs(getattr(ref, key))
                   for key in ("energy", "d"))
        healthy = _cache_healthy(faults, kind, cache, damaged, before)
        res["outcome"] = "ok" if same and healthy else ("wrong_numbers" if not same
                                                        else "cache_not_healthy")
    return res


def _cache_healthy(faults, kind, cache: Path, damaged: list, before: dict) -> bool:
    """What the cache must look like after the run with this fault."""
    if kind in faults.DAMAGE or kind == "missing checksum":
        return all(faults.verified(lib) for lib in damaged)  # rebuilt and checksummed
    if kind in ("empty-writing compiler", "full disk"):  # no poison, nothing half-written
        return not any(p.is_file() and p.stat().st_size == 0 for p in cache.rglob("*")) and \
            all(faults.verified(lib) for lib in faults.libraries(cache))
    if kind == "read-only cache":  # untouched
        return {p: p.stat().st_mtime_ns for p in cache.rglob("*")} == before
    return True


def environment_campaign(cases: int, seed: int, keep: int = 5, progress: bool = True) -> dict:
    """``cases`` environment faults (the kinds in turn, the rest drawn at random)."""
    import tempfile

    from casshell import jit

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import env_faults as faults

    draw = NumpyDraw(np.random.default_rng(seed))
    counts = {k: 0 for k in ENV_OUTCOMES}
    by_fault: dict[str, dict[str, int]] = {}
    bad = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        references = {}
        if jit.jit_available():  # the caches of clean runs, to damage
            for model in ENV_MODELS:
                for n in ENV_NS:
                    references[model, n] = work / f"reference-{model}-{n}"
                    out = _env_solve(references[model, n], _argv(model, n, *ENV_REFERENCE))
                    if out.returncode != 0:
                        raise RuntimeError(f"the reference run failed: {out.stderr[-2000:]}")
        for i in range(cases):
            kind = ENV_FAULTS[i] if i < len(ENV_FAULTS) else None
            if not jit.jit_available() and (kind or "") not in ("no compiler", "CASSHELL_JIT=0"):
                kind = draw.choice(("no compiler", "CASSHELL_JIT=0"))
            res = environment_case(faults, draw, work, references, i, kind)
            counts[res["outcome"]] += 1
            entry = by_fault.setdefault(res["fault"], {})
            entry[res["outcome"]] = entry.get(res["outcome"], 0) + 1
            if res["outcome"] != "ok" and len(bad) < keep:
                bad.append(res)
            if progress:
                print(f"  environment {i + 1}/{cases}: {res['fault']}: {res['outcome']} "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return {"cases": cases, "seed": seed, "counts": counts, "by_fault": by_fault,
            "failures": bad, "seconds": time.perf_counter() - t0}


# ---------------------------------------------------------------------------- campaign
def campaign(cases: int, seed: int, n_range=(50, 200), keep_tracebacks=5,
             progress=True) -> dict:
    rng = np.random.default_rng(seed)
    draw = NumpyDraw(rng)
    counts = {k: 0 for k in CATEGORIES}
    anomalies = {k: 0 for k in ANOMALIES}
    times, crashes, failed, accepted, rels, locs = [], [], [], [], [], []
    kinds: dict[str, int] = {}
    records: list[dict] = []
    t_start = time.perf_counter()
    for i in range(cases):
        case = make_case(draw, n_range=n_range)
        res = run_case(case)
        cat = res["category"]
        counts[cat] += 1
        times.append(res["seconds"])
        for a in res["anomalies"]:
            anomalies[a] += 1
        if cat == "crash" and len(crashes) < keep_tracebacks:
            crashes.append({"index": i, **res})
        if cat == "converged_but_failed_check" and len(failed) < keep_tracebacks:
            failed.append({"index": i, **res})
        if "bad_input_accepted" in res["anomalies"] and len(accepted) < keep_tracebacks:
            accepted.append({"index": i, **res})
        if cat == "converged_ok":
            rels.append(res["check"]["relative"])
            locs.append(res["check"]["global_relative"])
        if cat in ("input_error", "other_casshell_error", "not_converged"):
            kind = f"{cat}: {_message_kind(res.get('message', ''))}"
            kinds[kind] = kinds.get(kind, 0) + 1
        records.append({"category": cat, "anomalies": res["anomalies"],
                        "model": case.model, "scene": case.scene.name, "n": repr(case.n),
                        "seconds": round(res["seconds"], 4), "bad": case.bad,
                        "relative": res.get("check", {}).get("relative"),
                        "global_relative": res.get("check", {}).get("global_relative"),
                        "message": str(res.get("message", ""))[:160]})
        if progress and (i + 1) % 50 == 0:
            el = time.perf_counter() - t_start
            print(f"  {i + 1}/{cases}  {el:.0f} s  " +
                  " ".join(f"{k}={v}" for k, v in {**counts, **anomalies}.items() if v),
                  flush=True)
    total = time.perf_counter() - t_start
    rel = np.array(rels) if rels else np.array([np.nan])
    loc = np.array(locs) if locs else np.array([np.nan])
    return {
        "cases": cases, "seed": seed, "n_range": list(n_range), "threshold": THRESHOLD,
        "counts": counts, "anomalies": anomalies,
        "total_seconds": total, "median_case_seconds": float(np.median(times)),
        "max_case_seconds": float(np.max(times)),
        "converged_relative_stationarity": {"max": float(np.max(rel)),
                                            "median": float(np.median(rel))},
        "converged_global_relative": {"max": float(np.max(loc)),
                                         "median": float(np.median(loc))},
        "message_kinds": dict(sorted(kinds.items(), key=lambda kv: -kv[1])),
        "crashes": crashes, "failed_checks": failed, "bad_input_accepted": accepted,
        "records": records,
        "versions": versions(),
    }


def _message_kind(msg: str) -> str:
    """A message with its numbers and quoted names blanked: what kind of outcome it is."""
    import re

    msg = re.sub(r"'[^']*'", "'*'", str(msg))
    msg = re.sub(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|nan|inf", "#", msg)
    return msg[:70]


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-min", type=int, default=50)
    ap.add_argument("--n-max", type=int, default=200)
    ap.add_argument("--loader-cases", type=int, default=500,
                    help="damaged solution and branch files to load (0: none)")
    ap.add_argument("--environment", type=int, default=24,
                    help="solves in fresh processes under faults of the compiled-kernel "
                         "cache (damaged libraries, no or a broken compiler, read-only or "
                         "full disk); the first ones take each fault in turn (0: none)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "fuzz_campaign.json"))
    args = ap.parse_args(argv)
    res = campaign(args.cases, args.seed, n_range=(args.n_min, args.n_max))
    if args.loader_cases:
        res["loaders"] = loader_campaign(args.loader_cases, args.seed)
    if args.environment:
        res["environment"] = environment_campaign(args.environment, args.seed)
    print()
    print(f"fuzz campaign: {args.cases} cases, seed {args.seed}, n in "
          f"[{args.n_min}, {args.n_max}], threshold {THRESHOLD:g}")
    print(f"{'outcome':<30}{'count':>8}")
    for k, v in res["counts"].items():
        print(f"{k:<30}{v:>8}")
    for k, v in res["anomalies"].items():
        print(f"  anomaly {k:<21}{v:>8}")
    print(f"{'total time [s]':<30}{res['total_seconds']:>8.1f}")
    print(f"{'median case time [s]':<30}{res['median_case_seconds']:>8.3f}")
    r = res["converged_relative_stationarity"]
    print(f"{'max relative (converged ok)':<30}{r['max']:>8.1e}")
    print("most frequent refusals / failures:")
    for k, v in list(res["message_kinds"].items())[:12]:
        print(f"  {v:>5}  {k}")
    print(f"{'max global_relative (conv ok)':<30}"
          f"{res['converged_global_relative']['max']:>8.1e}")
    for title, items in (("crash", res["crashes"]), ("failed check", res["failed_checks"]),
                         ("bad input accepted", res["bad_input_accepted"])):
        for c in items:
            print(f"\n--- {title} #{c['index']}: {c.get('error_type', '')} "
                  f"{c.get('problem', '')} {str(c.get('message', ''))[:300]}\n"
                  f"{c['case']}\n{c.get('traceback', '')}")
    if "loaders" in res:
        lo = res["loaders"]
        print(f"\nloader cases: {lo['cases']} damaged or intact files, {len(lo['kinds'])} kinds")
        for k, v in {**lo["counts"], **{f"anomaly {a}": n for a, n in lo["anomalies"].items()}}.items():
            print(f"  {k:<28}{v:>8}")
        for c in lo["anomalous"]:
            print(f"\n--- loader {c['file']} {c['kind']} {c['detail']}: {c['outcome']} "
                  f"{c.get('message', '')[:300]}\n{c.get('traceback', '')}")
    if "environment" in res:
        en = res["environment"]
        print(f"\nenvironment faults: {en['cases']} solves in fresh processes, "
              f"{en['seconds']:.0f} s")
        for k, v in en["counts"].items():
            print(f"  {k:<28}{v:>8}")
        for fault, outcomes in en["by_fault"].items():
            print(f"    {fault:<30}" + ", ".join(f"{o} {c}" for o, c in outcomes.items()))
        for c in en["failures"]:
            print(f"\n--- environment {c['fault']} ({c['model']}, n={c['n']}): {c['outcome']}, "
                  f"exit {c['returncode']}\n{c['stderr'][-1000:]}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(_jsonable(res), indent=1, allow_nan=True, default=repr))
    print(f"wrote {out}")
    bad = (res["counts"]["crash"] + res["counts"]["converged_but_failed_check"]
           + sum(res["anomalies"].values())
           + sum(res.get("loaders", {}).get("anomalies", {}).values())
           + sum(v for k, v in res.get("environment", {}).get("counts", {}).items() if k != "ok"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
