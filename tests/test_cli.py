"""Command line: summaries, JSON, and one-line errors with exit status 2."""
import json
import subprocess
import sys

import pytest

from casshell.app.cli import main


def test_solve_json_has_the_documented_keys(capsys):
    assert main(["solve", "volvox", "--model", "classical", "--set", "k=3", "--n", "200", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("scene", "model", "params", "n", "energy", "energy_split_mesh", "d",
                "energy_mesh", "d_mesh", "converged", "status", "iterations", "seconds",
                "error"):
        assert key in out
    assert set(out["energy_split_mesh"]) == {"stretch", "couple", "bend"}
    assert {"energy", "d"} <= set(out["error"])
    assert out["params"]["k"] == 3.0 and out["n"] == 200 and out["converged"] is True


def test_solve_summary_is_readable(capsys, tmp_path):
    path = tmp_path / "s.json"
    assert main(["solve", "volvox", "--set", "kb=-2", "--n", "200", "--out", str(path)]) == 0
    text = capsys.readouterr().out
    assert "energy E" in text and "displacement d" in text and "converged      True" in text
    assert path.exists()


@pytest.mark.parametrize("argv, words", [
    (["solve", "volvox", "--set", "wdth=0.3"], "unknown parameter 'wdth'"),
    (["solve", "volvox", "--set", "w=-1"], "w=-1"),
    (["solve", "volvox", "--set", "w=abc"], "not a number"),
    (["solve", "volvox", "--set", "k=9", "--set", "w=0.5"], "constriction"),
    (["solve", "volvox", "--model", "elastic"], "argument --model: invalid choice: 'elastic'"),
    (["solve", "torus"], "unknown scene"),
    (["solve", "volvox", "--n", "7"], "mesh size"),
    (["solve", "volvox", "--n", "x"], "invalid int"),
    (["frobnicate"], "invalid choice"),
    (["sweep", "volvox", "--over", "w=0.2:0.9", "--out", "x.nc"], "--over 'w=0.2:0.9'"),
    (["sweep", "volvox", "--over", "q=1,2", "--out", "x.nc"], "no parameter 'q' to sweep"),
    (["sweep", "volvox", "--over", "w=0.5", "--trace", "k=0", "--out", "x.nc"], "--trace"),
    (["sweep", "volvox", "--over", "w=0.5", "--out", "x.nc", "--set", "k=3"], "is traced"),
    (["phase", "no-such-file.nc", "--out", "x.png"], "no sweep file"),
    (["folds", "volvox", "--param2", "q"], "no parameter 'q'"),
    (["folds", "volvox", "--set", "w=0.5"], "do not set it"),
    (["solve", "volvox", "--set", "k=1_000"], "not a number"),
    (["solve", "volvox", "--set", "k=nan"], "not a number"),
    (["solve", "volvox", "--set", "k=1e400"], "too large for a double"),
    (["solve", "volvox", "--set", "k=1" + "0" * 400], "too large for a double"),
    (["trace", "volvox", "--start", "1_000"], "invalid decimal value"),
    (["trace", "volvox", "--stop", "inf"], "invalid decimal value"),
    (["sweep", "volvox", "--over", "w=0.5", "--trace", "k=0:1_2", "--out", "x.nc"], "--trace stop"),
    (["folds", "volvox", "--model", "classical", "--n", "100"], "use n >= 224 (not 100)"),
    (["folds", "volvox", "--model", "classical", "--out", "/proc/x.json"], "cannot write"),
    (["solve", "volvox", "--out", ""], "needs a name"),
    (["sweep", "volvox", "--over", "w=0.5", "--trace", "k=0:1", "--store", "/proc/store",
      "--out", "x.nc"], "cannot create the folder /proc/store"),
    (["sweep", "volvox", "--over", "w=0.5", "--trace", "k=0:1", "--out", "/sys/x.nc"],
     "cannot write /sys/x.nc"),
    (["sweep", "volvox", "--over", "w=0.5", "--trace", "k=0:1", "--out", "x.nc", "--plot",
      "x.xyz"], "cannot write a figure to x.xyz"),
])
def test_errors_are_one_line_with_status_2(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_installed_entry_point_exit_status():
    res = subprocess.run([sys.executable, "-m", "casshell.app.cli", "solve", "volvox", "--set", "t=0"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "t=0" in res.stderr and "Traceback" not in res.stderr


def test_scenes_lists_parameters(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "volvox" in out and "delta" in out and "kb" in out


def test_bench_accuracy_small(tmp_path):
    """The accuracy benchmark's API on one point and model: every route timed, errors
    against the BVP, the extrapolated d far more accurate than the plain one, JSON and
    plot written."""
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "accuracy.py"
    run = subprocess.run([sys.executable, str(script), "--points", "kb-2_w0.2", "--models",
                          "classical", "--ns", "200", "400", "--repeats", "1", "--out",
                          str(tmp_path), "--bvp-tol", "1e-8", "--json"],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    res = json.loads(run.stdout)
    ROUTES = ("plain", "richardson", "extrapolated", "ungraded")  # the benchmark's routes
    data = json.loads((tmp_path / "accuracy.json").read_text())
    runs = data["points"]["kb-2_w0.2"]["models"]["classical"]["runs"]
    assert [r["n"] for r in runs] == [200, 400]
    for r in runs:
        assert all(r[route]["available"] for route in ROUTES)
        assert r["extrapolated"]["vs_bvp"]["error_d"] < 1e-2 * r["plain"]["vs_bvp"]["error_d"]
        assert r["extrapolated"]["wall_seconds"] > 0
    assert (tmp_path / "accuracy_kb-2_w0.2.png").stat().st_size > 10_000
    assert res["points"]["kb-2_w0.2"]["models"]["classical"]["fastest_to_target_d"]


def test_bench_cli_rejects_bad_arguments(capsys):
    assert main(["bench", "accuracy", "--repeats", "0"]) == 2
    assert "repeats" in capsys.readouterr().err
    assert main(["bench", "nonsense"]) == 2


def test_folds_json(capsys):
    assert main(["folds", "volvox", "--model", "classical", "--n", "100", "--levels", "1",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["format"] == "casshell.foldcurve" and out["model"] == "classical"
    assert 0.55 < out["cusp"]["w"] < 0.61 and len(out["points"]) > 10
    assert {"d", "k", "w", "energy", "error"} <= set(out["points"][0])


def test_stability_command_prints_modes_and_json(capsys):
    assert main(["stability", "volvox", "--model", "classical", "--set", "k=5", "--set", "w=0.8",
                 "--n", "120", "--modes", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [m["m"] for m in data["modes"]] == [0, 1, 2]
    assert data["stable"] and data["n_negative_axisymmetric"] == 0
    eq = data["equilibrium"]  # which equilibrium was examined
    assert eq["n_negative"] == 0 and eq["converged"] and 0.3 < eq["d"] < 0.6
    assert main(["stability", "volvox", "--model", "classical", "--set", "k=5", "--set", "w=0.8",
                 "--n", "120", "--modes", "1"]) == 0
    out = capsys.readouterr().out
    assert f"d = {eq['d']:.10g}" in out and "axisymmetrically stable" in out
    assert main(["stability", "volvox", "--model", "classical", "--set", "w=0.8", "--n", "120",
                 "--modes", "1", "--trace", "4.9", "5.0"]) == 0
    out = capsys.readouterr().out
    assert "mode 0 has the axisymmetric inertia everywhere: True" in out
    assert main(["stability", "volvox", "--n", "120", "--modes", "-1"]) == 2


def test_redirected_stderr_gets_no_progress_bar(tmp_path):
    """Progress bars are for terminals and notebooks: stderr sent to a file gets no
    carriage returns (the bars' redraws)."""
    import subprocess
    import sys

    err = tmp_path / "err.txt"
    with open(err, "w") as f:
        r = subprocess.run([sys.executable, "-m", "casshell", "trace", "volvox", "--model",
                            "classical", "--set", "w=0.3", "--stop", "0.5", "--n", "120",
                            "--levels", "1", "--no-contact"], stdout=subprocess.DEVNULL,
                           stderr=f)
    assert r.returncode == 0
    assert "\r" not in err.read_text()


def test_phase_of_a_json_file_is_one_line(capsys, tmp_path):
    f = tmp_path / "br.json"
    f.write_text('{"format": "casshell.branch"}')
    assert main(["phase", str(f), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a netCDF file" in err and "casshell sweep" in err


def test_a_failed_computation_exits_1_not_2(capsys, monkeypatch):
    """A SolverError is the computation's failure, not the user's input: status 1."""
    import casshell.app.commands.solve as cmd
    from casshell.errors import SolverError

    def fail(*a, **k):
        raise SolverError("the contact candidates do not settle at k = 15.6")

    monkeypatch.setattr(cmd.cascade, "solve", fail)
    assert main(["solve", "volvox", "--set", "k=3"]) == 1
    err = capsys.readouterr().err
    assert "do not settle" in err and err.count("\n") == 1


def test_output_to_a_full_device_is_one_line_exit_1():
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "casshell", "scenes"], stdout=full,
                           stderr=subprocess.PIPE, text=True)
    assert r.returncode == 1 and "cannot write the output" in r.stderr
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1


def test_a_refused_sweep_leaves_no_store(capsys, tmp_path):
    d = tmp_path / "adir"
    d.mkdir()
    assert main(["sweep", "volvox", "--over", "w=0.5", "--trace", "k=0:1", "--out", str(d)]) == 2
    assert not (tmp_path / "adir.tasks").exists()


def test_sigterm_ends_like_an_exit_and_cleans_up(tmp_path):
    """SIGTERM: status 143 and the exit handlers run (the private folder of compiled
    code, used where the cache cannot be written, is removed)."""
    import glob
    import os
    import signal
    import subprocess
    import sys
    import time

    env = {**os.environ, "CASSHELL_CACHE": "/proc/no-cache-here", "TMPDIR": str(tmp_path)}
    # (a long trace: the signal comes while it runs)
    p = subprocess.Popen([sys.executable, "-m", "casshell", "trace", "volvox", "--model",
                          "classical", "--stop", "1000", "--no-contact", "--n", "400"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    t0 = time.time()
    while not glob.glob(str(tmp_path / "casshell-jit-*")) and time.time() - t0 < 60:
        time.sleep(0.05)
    assert glob.glob(str(tmp_path / "casshell-jit-*")), "no private folder was made"
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=60) == 143
    assert not glob.glob(str(tmp_path / "casshell-jit-*"))
