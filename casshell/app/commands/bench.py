"""``casshell bench``: run a benchmark script of the source checkout (benchmarks/)."""
from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

from ...errors import InputError


def arguments(p) -> None:
    p.add_argument("which", choices=("accuracy", "traces", "trace_vs_bvp", "extreme_cases",
                                     "setup_cost", "memory", "fuzz_campaign", "el_agreement",
                                     "solve_trace_timing", "sweep_scaling"),
                   help="which benchmark")
    p.add_argument("rest", nargs=argparse.REMAINDER,
                   help="the benchmark's own options (see 'casshell bench NAME --help')")


def run(args) -> int:
    script = benchmarks_folder() / f"{args.which}.py"
    old = sys.argv
    sys.argv = [str(script), *args.rest]
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            return int(exc.code or 0)
        print(f"casshell: error: {exc.code}", file=sys.stderr)
        return 1
    finally:
        sys.argv = old
    return 0


def benchmarks_folder() -> Path:
    """The source checkout's benchmarks/ folder (the benchmarks are not installed)."""
    root = Path(__file__).resolve().parents[3] / "benchmarks"
    if not (root / "accuracy.py").is_file():
        raise InputError("casshell bench runs the scripts of a source checkout's benchmarks/ "
                         "folder, which this installation does not have")
    return root
