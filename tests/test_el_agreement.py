"""Acceptance: ``casshell solve volvox --json`` at default settings (default n and mesh)
gives "d" and "energy" within 1e-6 relative of an independent Euler-Lagrange solution.

The reference is :func:`casshell.verify.solve_el` (scipy ``solve_bvp`` on the Appendix-B
equations, series pole treatment at offset 1e-3, tol 1e-10: its own error in E and d is
~1e-12 relative, far below 1e-6), reached by continuation in k from k = 0
(:func:`casshell.verify.continue_el`, which follows the branch from the undeformed shell
independently of the minimiser; a direct solve if that fails).  The points: the paper's
Fig. 5 points (both models at (k, w) = (2, 0.2) and (8.5, 0.5); k = -kb) and three
points off the paper.  benchmarks/el_agreement.py runs more points, through a subprocess.
"""
from __future__ import annotations

import functools
import json
import math

import pytest

from casshell.app.cli import main
from casshell.errors import SolverError
from casshell.verify import continue_el, solve_el

REL_TOL = 1e-6
EL_TOL = 1e-10

#: (model, scene parameters besides the defaults t=0.15, fp=0.8, s0=1.5, delta=0.02)
POINTS = [
    ("classical", {"k": 2.0, "w": 0.2}),              # Fig. 5
    ("large-bending", {"k": 2.0, "w": 0.2}),          # Fig. 5
    ("classical", {"k": 8.5, "w": 0.5}),              # Fig. 5
    ("large-bending", {"k": 8.5, "w": 0.5}),          # Fig. 5 (max|eta| = 0.996)
    ("large-bending", {"t": 0.2, "k": 4.0, "w": 0.35}),              # off: max|eta| 0.63
    ("classical", {"s0": 1.3, "k": 6.0, "w": 0.35}),                 # off
    ("large-bending", {"t": 0.1, "s0": 1.7, "k": 4.0, "w": 0.5}),    # off: max|eta| 0.31
]


def _id(point):
    model, params = point
    return model + "-" + "-".join(f"{k}{v:g}" for k, v in params.items())


@functools.lru_cache(maxsize=None)
def _reference(model: str, items: tuple):
    params = dict(items)
    try:
        return continue_el("volvox", model, params, name="k", start=0.0, tol=EL_TOL)
    except SolverError:
        return solve_el("volvox", model, params, tol=EL_TOL)


def _argv(model, params):
    argv = ["solve", "volvox", "--model", model]
    for k, v in params.items():
        argv += ["--set", f"{k}={v:g}"]
    return argv + ["--json"]


@pytest.mark.parametrize("point", POINTS, ids=[_id(p) for p in POINTS])
def test_cli_solve_agrees_with_euler_lagrange(point, capsys):
    model, params = point
    el = _reference(model, tuple(sorted(params.items())))
    assert el.success, el.message
    assert el.settings["tol"] == EL_TOL

    assert main(_argv(model, params)) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] is True
    assert out["params"]["k"] == params["k"] and out["params"]["w"] == params["w"]

    d, energy = out["d"], out["energy"]
    assert abs(d - el.d) <= REL_TOL * abs(el.d), (
        f"d = {d!r}, Euler-Lagrange {el.d!r}: relative error {abs(d - el.d) / abs(el.d):.2e}")
    assert abs(energy - el.energy) <= REL_TOL * abs(el.energy), (
        f"energy = {energy!r}, Euler-Lagrange {el.energy!r}: relative error "
        f"{abs(energy - el.energy) / abs(el.energy):.2e}")

    err_d = out["error"]["d"]
    assert isinstance(err_d, (int, float)) and not isinstance(err_d, bool)
    assert math.isfinite(err_d) and err_d >= 0
