"""A process that traced a branch and examined its modes exits with status 0: nothing
crashes at interpreter shutdown (the destruction of the cached CasADi functions and
their buffers, the compiled libraries, tqdm's monitor thread).  Each run is a fresh
process with a fixed PYTHONHASHSEED (hash randomisation changes the order in which
dicts and sets, hence the caches, are torn down) and faulthandler on, so that a crash
shows the Python stack of every thread."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("seed", [0, 1])
def test_modes_process_exits_cleanly(seed):
    env = {**os.environ, "PYTHONHASHSEED": str(seed), "PYTHONFAULTHANDLER": "1",
           "PYTHONPATH": os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, str(HERE / "modes_exit.py")], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, f"exit status {out.returncode}:\n{out.stderr[-4000:]}"
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["points"] > 10 and res["unexamined"] == 0
