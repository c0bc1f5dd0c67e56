"""The fuzz cases of casshell.solve: random smooth scenes and random (also bad) inputs,
each run and classified (:func:`run_case`), shared by tests/test_fuzz.py and the
campaign ``benchmarks/fuzz_campaign.py`` (which runs many and describes the categories
and anomalies).  The damaged files are in :mod:`fuzzing_files`, the faults of the
kernel cache's environment in :mod:`fuzzing_env`."""
from __future__ import annotations

import math
import time
import traceback
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

import casshell
from casshell.errors import CasshellError, InputError
from casshell.problem.scene import FREE, POLE, Param, Scene
from casshell.verify.stationarity import THRESHOLD, projected_gradient, rounding_floor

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
