"""The modes along a short traced branch, with progress bars (tqdm and its monitor
thread), then a normal interpreter exit: run by tests/test_exit_status.py in fresh
processes, whose exit status must be 0 (a crash at shutdown, after the results are
printed, shows only there)."""
import json

import casshell

br = casshell.trace("volvox", "classical", "k", 0.0, 4.0, n=100, params={"w": 0.8},
                    levels=1, contact=False, progress=True)
res = casshell.stability_along(br, 2, progress=True)
print(json.dumps({"points": len(res.points), "unexamined": res.unexamined}))
