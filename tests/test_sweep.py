"""Sweeps on Dask: a local cluster of 2 workers, killed part-way and resumed; failed
tasks; the netCDF file in plain xarray; branches back from the store."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
pytest.importorskip("distributed")

import casshell  # noqa: E402

ARGS = ["sweep", "volvox", "--model", "classical", "--over", "w=0.3:0.9:0.05",
        "--trace", "k=0:12:0.5", "--n", "100", "--workers", "2"]


def _cli(out, *extra, **kw):
    return subprocess.Popen([sys.executable, "-m", "casshell", *ARGS, "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)


def _records(store: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in store.glob("task-*.json")}


def _same_data(a, b):
    assert a.sizes == b.sizes
    for name in a.data_vars:
        if name == "seconds":
            continue
        va, vb = a[name].values, b[name].values
        if va.dtype.kind in "fc":
            np.testing.assert_array_equal(va, vb, err_msg=name)
        else:
            assert (va == vb).all(), name


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole") / "s.nc"
    p = _cli(out)
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    return out


def test_killed_sweep_resumes_without_recomputing(tmp_path, uninterrupted):
    out = tmp_path / "s.nc"
    store = Path(f"{out}.tasks")
    p = _cli(out)
    t0 = time.time()
    while len(list(store.glob("task-*.json"))) < 3:  # let a few tasks finish, then kill
        assert p.poll() is None, p.communicate()[1]
        assert time.time() - t0 < 300
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGTERM)  # the run and its local cluster's worker processes
    p.wait(timeout=60)
    before = _records(store)
    assert 3 <= len(before) < 13 and not out.exists()  # part-way: no result file yet
    again = _cli(out)
    text, err = again.communicate(timeout=600)
    assert again.returncode == 0, err
    assert f"{13 - len(before)} done, {len(before)} resumed" in text
    after = _records(store)
    assert len(after) == 13
    assert all(after[name] == data for name, data in before.items())  # not recomputed
    _same_data(xr.open_dataset(out), xr.open_dataset(uninterrupted))


def test_netcdf_opens_in_plain_xarray_with_the_sweep_dimensions(uninterrupted):
    ds = xr.open_dataset(uninterrupted)  # no engine named: plain xarray
    assert dict(ds.sizes) == {"model": 1, "w": 13, "k": 25, "equilibrium": 3, "fold": 2,
                              "maxwell": 1}
    assert list(ds["model"].values) == ["classical"]
    assert np.allclose(ds["w"], np.round(np.arange(0.3, 0.9001, 0.05), 12))
    for name in ("d", "d_error", "energy", "energy_error", "energy_stretch", "n_negative",
                 "stable", "self_intersects", "converged", "fold_k", "fold_d", "maxwell_k"):
        assert name in ds
    assert ds.attrs["scene"] == "volvox" and ds.attrs["traced"] == "k"
    assert json.loads(ds.attrs["versions"])["casshell"] == casshell.__version__
    assert (ds["status"] == "done").all() and (ds["converged"] == 1).all()
    # single-valued below the critical width, three equilibria somewhere above it
    assert (ds["n_equilibria"].sel(w=0.3) == 1).all()
    assert int(ds["n_equilibria"].sel(w=0.9).max()) == 3


def test_sweep_values_are_the_branch_values(uninterrupted):
    sw = casshell.load_sweep(uninterrupted)
    br = sw.branch(w=0.8)
    ds = sw.dataset.sel(model="classical", w=0.8)
    assert int(np.isfinite(ds["fold_k"]).sum()) == len(br.folds) == 2
    assert sorted(ds["fold_k"].values) == pytest.approx(sorted(f.value for f in br.folds),
                                                         rel=1e-12)
    again = casshell.trace("volvox", "classical", "k", 0.0, 12.0, n=100,
                           params={"w": 0.8}, progress=False, contact=False)
    (eq,) = casshell.equilibria_at(again, 2.0)
    assert float(ds["d"].sel(k=2.0, equilibrium=0)) == pytest.approx(eq.d, rel=1e-12)
    assert float(ds["energy"].sel(k=2.0, equilibrium=0)) == pytest.approx(eq.energy, rel=1e-12)
    assert np.isnan(ds["d"].sel(k=2.0, equilibrium=1))
    with pytest.raises(casshell.InputError, match="not on the sweep's grid"):
        sw.branch(w=0.81)


def test_a_failed_task_is_recorded_and_the_others_run(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        # an existing cluster by its address; a negative width is refused by the trace
        sw = casshell.sweep("volvox", "classical", "k", 0.0, 4.0, over={"w": [-0.5, 0.5]},
                            n=100, step=1.0, store=tmp_path / "store",
                            scheduler=cluster.scheduler_address, progress=False)
    assert sw.summary["done"] == 1 and sw.summary["failed"] == 1
    status = sw.dataset["status"].sel(model="classical")
    assert str(status.sel(w=-0.5).values).startswith("failed: InputError")
    assert str(status.sel(w=0.5).values) == "done"
    assert np.isnan(sw.dataset["d"].sel(w=-0.5)).all()
    assert np.isfinite(sw.dataset["d"].sel(w=0.5, equilibrium=0)).all()


def test_bad_sweep_input_is_refused_before_any_work(tmp_path):
    with pytest.raises(casshell.InputError, match="no parameter 'q'"):
        casshell.sweep("volvox", over={"q": [1.0]}, store=tmp_path / "s")
    with pytest.raises(casshell.InputError, match="both swept and traced"):
        casshell.sweep("volvox", over={"k": [1.0]}, store=tmp_path / "s")
    with pytest.raises(casshell.InputError, match="--over"):
        casshell.sweeps.parse_range("w=0.2:0.9", "--over")


def test_bad_sweep_options_are_refused_before_any_work(tmp_path):
    from casshell.sweeps import parse_range

    for text, words in (("w=0.9:0.2:0.1", "stop is below start"), ("w=0:1:0", "step > 0"),
                        ("w=0:1:-0.1", "step > 0"), ("w=0:1e9:1e-6", "at most 100000")):
        with pytest.raises(casshell.InputError, match=words):
            parse_range(text, "--over")
    kw = dict(over={"w": [0.5]}, store=tmp_path / "s")
    with pytest.raises(casshell.InputError, match="mesh size"):
        casshell.sweep("volvox", n=101, **kw)
    with pytest.raises(casshell.InputError, match="is traced"):
        casshell.sweep("volvox", params={"kb": -2.0}, **kw)  # an alias of the traced k
    with pytest.raises(casshell.InputError, match="the sweep's to set"):
        casshell.sweep("volvox", options={"progress": True}, **kw)
    with pytest.raises(casshell.InputError, match="output step"):
        casshell.sweep("volvox", step=float("nan"), **kw)
    with pytest.raises(casshell.InputError, match="workers"):
        casshell.sweep("volvox", workers=0, **kw)
    with pytest.raises(casshell.InputError, match="scheduler"):
        casshell.sweep("volvox", scheduler="nonsense", **kw)


def test_values_beyond_the_branch_are_missing_not_zero(tmp_path):
    """A large-bending branch ends at the constriction limit (k ~ 8.5 at w = 0.5): the
    equilibria beyond are not computed, so their count is NaN, not 0."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        sw = casshell.sweep("volvox", "large-bending", "k", 0.0, 12.0, over={"w": [0.5]},
                            n=100, step=1.0, store=tmp_path / "s",
                            scheduler=cluster.scheduler_address, progress=False)
    count = sw.dataset["n_equilibria"].sel(model="large-bending", w=0.5)
    assert (count.sel(k=slice(0, 8)) == 1).all()
    assert np.isnan(count.sel(k=slice(9, 12))).all()


def test_records_of_the_wrong_version_or_type_are_run_again(tmp_path, uninterrupted):
    """A record that is valid JSON but claims another version, holds a field of the
    wrong type or a non-finite number is not reused as resumed (it is recomputed)."""
    import shutil

    from casshell.sweeps.store import CheckpointStore

    src = Path(f"{uninterrupted}.tasks")
    store = tmp_path / "s.nc.tasks"
    shutil.copytree(src, store)
    files = sorted(store.glob("task-*.json"))
    done = [f for f in files if json.loads(f.read_text())["status"] == "done"]
    assert len(done) >= 3
    bad = {done[0]: lambda r: {**r, "version": 99},
           done[1]: lambda r: {**r, "equilibria": "none"},
           done[2]: lambda r: {**r, "seconds": "soon"}}
    for f, change in bad.items():
        f.write_text(json.dumps(change(json.loads(f.read_text()))))
    nan = files[-1] if files[-1] not in bad else files[-2]
    nan.write_text(nan.read_text().replace('"seconds": ', '"seconds": NaN, "x": ', 1))
    cs = CheckpointStore(store)
    for f in list(bad) + [nan]:
        key = f.stem[len("task-"):]
        with pytest.warns(casshell.CasshellWarning) if f in bad else _no_warning():
            assert cs.get(key) is None
    good = [f for f in files if f not in bad and f != nan]
    assert all(cs.get(f.stem[len("task-"):]) is not None for f in good)


class _no_warning:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_a_server_that_never_answers_is_refused_in_bounded_time(monkeypatch):
    """A port that accepts connections and never answers as a Dask scheduler (no hang)."""
    import socket
    import threading

    from casshell.sweeps import runner

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held = []
    threading.Thread(target=lambda: [held.append(srv.accept()) for _ in range(8)],
                     daemon=True).start()
    monkeypatch.setattr(runner, "CONNECT_SECONDS", 1.0)
    try:
        with pytest.raises(casshell.InputError, match="did not answer as a Dask scheduler"):
            runner._client(f"tcp://127.0.0.1:{srv.getsockname()[1]}", None)
    finally:
        srv.close()


def test_local_workers_are_bounded_by_the_cores(monkeypatch):
    from casshell.sweeps import runner

    monkeypatch.setattr(runner.os, "cpu_count", lambda: 2)
    with pytest.raises(casshell.InputError, match="at most 8 local worker processes"):
        runner._client(None, 16)
