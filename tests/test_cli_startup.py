"""The command line's start: the parser of one command is the full parser's, and a
command loads what it uses alone (benchmarks/startup.py measures the time)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from casshell.app.cli import DESCRIPTION, build_parser
from casshell.app.commands import COMMANDS
from casshell.numerics import unique_sorted


def _subparser(parser, name):
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices[name]


@pytest.mark.parametrize("name", [name for name, _ in COMMANDS])
def test_one_command_parser_is_the_full_one(name):
    """Building the options of one command only gives that command the same options,
    defaults and help as the parser of every command."""
    full = build_parser()
    alone = build_parser(name, full=False)
    assert _subparser(alone, name).format_help() == _subparser(full, name).format_help()
    assert alone.format_help() == full.format_help()
    others = [n for n, _ in COMMANDS if n != name]
    assert all(_subparser(alone, n)._actions[1:] == [] for n in others)  # only -h


def test_description_is_a_sentence():
    assert DESCRIPTION.endswith(".") and "``" not in DESCRIPTION
    assert build_parser(full=False).description == DESCRIPTION


_PROBE = """
import json, sys
from casshell.app.cli import main
code = main({argv!r})
heavy = ("scipy", "matplotlib", "tqdm", "xarray", "dask", "casadi", "numpy", "numpy.ma")
print(json.dumps({{"code": code, "loaded": [m for m in heavy if m in sys.modules]}}))
"""


def _loaded(argv):
    res = subprocess.run([sys.executable, "-c", _PROBE.format(argv=argv)], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_solve_loads_neither_scipy_nor_plots_nor_progress_bars():
    out = _loaded(["solve", "volvox", "--n", "100", "--no-error-estimate", "--json"])
    assert out["code"] == 0
    assert sorted(out["loaded"]) == ["casadi", "numpy"]


def test_listing_commands_and_scenes_loads_little():
    assert _loaded(["--version"])["loaded"] == []
    out = _loaded(["cache", "info", "--json"])
    assert out["code"] == 0 and "scipy" not in out["loaded"]


def test_unique_sorted_is_numpys_unique():
    rng = np.random.default_rng(7)
    cases = [rng.integers(-20, 20, 500), rng.standard_normal(200).round(1),
             np.array([2.0, np.nan, -0.0, 0.0, np.nan, 2.0]), np.array([], dtype=float),
             rng.integers(0, 3, (4, 5))]
    for a in cases:
        u, v = np.unique(a), unique_sorted(a)
        assert u.dtype == v.dtype
        assert np.array_equal(u, v, equal_nan=True)
        assert np.array_equal(np.signbit(u), np.signbit(v))
