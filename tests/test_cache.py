"""The disk cache of compiled functions (casshell.jit).

Damaged, empty or half-written libraries are rebuilt; a read-only or full cache, a
compiler that writes nothing and a missing compiler fall back without a traceback, with
at most one warning and the same numbers; the key separates CPU architectures,
platforms, compilers and flags; the cache's size is bounded and it can be listed and
cleared.  Each test has its own cache directory and resets casshell.jit's directory
state; what needs fresh library handles runs in a subprocess.
"""
from __future__ import annotations

import ctypes
import json
import os
import platform
import shutil
import subprocess
import sys
import time
import tomllib
import warnings
from pathlib import Path

import casadi as ca
import pytest

import env_faults as faults
from casshell import jit
DAMAGE = faults.DAMAGE
_libraries, _verified = faults.libraries, faults.verified
_simulate, _simulation_prelude = faults.simulate, faults.simulation_prelude

REPO = Path(__file__).resolve().parents[1]
# the command line's entry point (casshell.cli:main), wherever the project declares it
CLI = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]["casshell"]
SOLVE = ["solve", "volvox", "--n", "200", "--json"]
RUN = ("import importlib, sys, casshell\n"
       f"assert casshell.__file__.startswith({str(REPO)!r}), casshell.__file__\n"
       f"main = getattr(importlib.import_module({CLI.split(':')[0]!r}), {CLI.split(':')[1]!r})\n"
       f"sys.exit(main({SOLVE!r}))\n")
SRC = "int casshell_test_add(int a, int b) { return a + b + %d; }\n"
SIGS = {"casshell_test_add": ([ctypes.c_int, ctypes.c_int], ctypes.c_int)}
COMPILER = shutil.which("gcc") or shutil.which("cc")
needs_compiler = pytest.mark.skipif(COMPILER is None, reason="no C compiler")


def _fresh_state(monkeypatch):
    """casshell.jit as in a new process (the directory it uses, its warning)."""
    for name, value in (("_DIR", None), ("_DIR_PROBLEM", None), ("_STORE_PROBLEM", None),
                        ("_PRIVATE", None), ("_WARNED", False)):
        monkeypatch.setattr(jit, name, value, raising=False)


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv("CASSHELL_CACHE", str(root))
    for var in ("CASSHELL_JIT", "CASSHELL_CACHE_MAX_MB"):
        monkeypatch.delenv(var, raising=False)
    _fresh_state(monkeypatch)
    return root


def _env(root, **extra):
    env = {k: v for k, v in os.environ.items()
           if k not in ("CASSHELL_JIT", "CASSHELL_CACHE_MAX_MB")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    env["CASSHELL_CACHE"] = str(root)
    env.update(extra)
    return env


def _solve(root, prelude="", **env):
    return subprocess.run([sys.executable, "-c", prelude + RUN], env=_env(root, **env),
                          capture_output=True, text=True, timeout=300)


def _check(out, reference, max_lines=1):
    """Exit 0, no traceback, at most ``max_lines`` lines on stderr, the reference's
    energy and displacement; the stderr lines."""
    assert out.returncode == 0, out.stderr[-3000:]
    assert "Traceback" not in out.stderr, out.stderr[-3000:]
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) <= max_lines, out.stderr
    result = json.loads(out.stdout)
    for key in ("energy", "d"):
        assert abs(result[key] - reference[key]) <= 1e-12 * abs(reference[key]), key
    return lines


def _replace_bytes(path: Path, data: bytes):
    """New contents under the same name (a new file: this process may have the old one
    mapped, and must not see it change)."""
    tmp = path.with_name(path.name + ".new")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _count_builds(monkeypatch) -> list:
    """The compiler runs that produce a library (argument lists), from now on."""
    runs = []
    real = subprocess.run

    def run(args, *a, **k):
        if "-o" in list(args):
            runs.append(list(args))
        return real(args, *a, **k)

    monkeypatch.setattr(subprocess, "run", run)
    return runs


def _casshell_warnings(caught) -> list[str]:
    return [str(w.message) for w in caught if "cach" in str(w.message)
            or "compil" in str(w.message)]


def _casadi_function(name):
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * 2 + x**2])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A solve into an empty cache: its energy and displacement, and the filled cache."""
    root = tmp_path_factory.mktemp("reference") / "cache"
    out = _solve(root)
    assert out.returncode == 0 and not out.stderr.strip(), out.stderr[-3000:]
    result = json.loads(out.stdout)
    return {"energy": result["energy"], "d": result["d"], "cache": root}


# -- damaged libraries ----------------------------------------------------------------

@needs_compiler
@pytest.mark.parametrize("damage", list(DAMAGE))
def test_damaged_libraries_are_rebuilt(damage, reference, cache):
    shutil.copytree(reference["cache"], cache)
    libs = _libraries(cache)
    names = {lib.name.rsplit("-", 1)[0] for lib in libs}
    assert {"casshell_banded", "casshell_geometry", "kkt_cells"} <= names  # ctypes and CasADi
    for lib in libs:
        DAMAGE[damage](lib, lib.read_bytes())
    _check(_solve(cache), reference)
    assert _libraries(cache) == libs
    assert all(_verified(lib) for lib in libs)  # rebuilt, not left as they were


@needs_compiler
def test_damaged_casadi_libraries_are_rebuilt_not_bypassed(reference, cache):
    shutil.copytree(reference["cache"], cache)
    ctypes_loaded = ("casshell_banded-", "casshell_geometry-")
    libs = [lib for lib in _libraries(cache) if not lib.name.startswith(ctypes_loaded)]
    assert any(lib.name.startswith("kkt_cells-") for lib in libs)
    for lib in libs:  # loaded by ca.external: a failure would quietly run interpreted
        DAMAGE["garbage"](lib, lib.read_bytes())
    _check(_solve(cache), reference, max_lines=0)
    assert all(lib.read_bytes()[:4] == b"\x7fELF" for lib in libs)  # rebuilt
    assert all(_verified(lib) for lib in libs)


@needs_compiler
@pytest.mark.parametrize("damage", ["half", "no checksum", "garbage checksum"])
def test_unverified_library_is_rebuilt_not_used(damage, cache, monkeypatch):
    lib = jit.shared_library("casshell_test_verify", SRC % 5)
    data = lib.read_bytes()
    sums = lib.with_name(lib.name + ".sha256")
    if damage == "half":
        _replace_bytes(lib, data[: len(data) // 2])
    elif damage == "no checksum":
        sums.unlink(missing_ok=True)
    else:
        _replace_bytes(sums, os.urandom(64))
    _fresh_state(monkeypatch)
    builds = _count_builds(monkeypatch)
    assert jit.shared_library("casshell_test_verify", SRC % 5) == lib
    assert len(builds) == 1 and lib.read_bytes() == data and _verified(lib)


# -- broken, missing compiler ------------------------------------------------------

@needs_compiler
def test_compiler_writing_empty_files_leaves_no_poison(reference, cache, tmp_path):
    bindir = tmp_path / "bin"
    bindir.mkdir()

    path = faults.install_compiler(bindir, faults.EMPTY_COMPILER)  # succeeds, writes nothing
    lines = _check(_solve(cache, PATH=path), reference)
    assert len(lines) == 1 and "CompilationWarning" in lines[0], lines
    assert _libraries(cache) == []
    # repaired in place: same path and version, same keys
    faults.install_compiler(bindir, f'exec {COMPILER} "$@"\n')
    _check(_solve(cache, PATH=path), reference, max_lines=0)
    libs = _libraries(cache)
    assert len(libs) >= 5 and all(_verified(lib) for lib in libs)


def test_no_compiler_runs_interpreted(reference, cache, tmp_path):
    empty = tmp_path / "no-compiler"
    empty.mkdir()
    _check(_solve(cache, PATH=str(empty)), reference, max_lines=0)
    assert _libraries(cache) == []


# -- read-only and full cache ---------------------------------------------------------

@needs_compiler
def test_cache_path_that_is_a_file(reference, cache):
    cache.write_text("not a directory")
    lines = _check(_solve(cache), reference)
    assert len(lines) == 1 and "cannot write to the cache directory" in lines[0], lines


@needs_compiler
def test_read_only_cache_is_used_and_new_libraries_stay_private(cache, monkeypatch):
    lib = jit.c_library("casshell_test_ro", SRC % 1, SIGS)
    assert lib.casshell_test_add(2, 3) == 6
    _fresh_state(monkeypatch)
    builds = _count_builds(monkeypatch)
    undo = _simulate(cache, "read-only")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            again = jit.c_library("casshell_test_ro", SRC % 1, SIGS)
            other = jit.shared_library("casshell_test_ro_new", SRC % 2)
            f = jit.compiled(_casadi_function("casshell_test_ro_f"))
    finally:
        undo()
    assert again.casshell_test_add(2, 3) == 6
    assert len(builds) == 2  # the cached library is read, not compiled again
    assert other is not None and cache not in other.parents
    assert ctypes.CDLL(str(other)).casshell_test_add(2, 3) == 7
    assert f.is_a("External")
    found = _casshell_warnings(caught)
    assert len(found) == 1 and "Read-only file system" in found[0], found


@needs_compiler
def test_full_disk_keeps_libraries_private(cache, monkeypatch):
    directory = jit.cache_directory()  # exists; then the disk fills up
    undo = _simulate(cache, "full")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            lib = jit.c_library("casshell_test_full", SRC % 1, SIGS)
            f = jit.compiled(_casadi_function("casshell_test_full_f"))
            lib2 = jit.c_library("casshell_test_full_2", SRC % 2, SIGS)
    finally:
        undo()
    assert lib.casshell_test_add(1, 2) == 4 and lib2.casshell_test_add(1, 2) == 5
    assert f.is_a("External")
    assert float(f([1, 2, 3])[0]) == pytest.approx(2 * float(ca.sin(1)) + 1, rel=1e-14)
    found = _casshell_warnings(caught)
    assert len(found) == 1 and "No space left on device" in found[0], found
    assert os.listdir(directory) == []  # nothing half-written left behind


@needs_compiler
def test_full_disk_solve(reference, cache):
    lines = _check(_solve(cache, prelude=_simulation_prelude(cache, "full")), reference)
    assert len(lines) == 1 and "No space left on device" in lines[0], lines


# -- concurrency --------------------------------------------------------------------

RACE = """
import sys, time
from pathlib import Path
import casadi as ca
from casshell import jit
go = Path(sys.argv[1])
Path(sys.argv[2]).touch()
while not go.exists():
    time.sleep(0.005)
lib = jit.c_library("casshell_test_race", {src!r}, {{"casshell_test_add": (
    [__import__("ctypes").c_int] * 2, __import__("ctypes").c_int)}})
x = ca.SX.sym("x", 3)
f = jit.compiled(ca.Function("casshell_test_race_f", [x], [ca.sin(x) * 2 + x**2]))
assert lib.casshell_test_add(2, 3) == 12 and f.is_a("External")
assert abs(float(f([1, 2, 3])[2]) - (2 * float(ca.sin(3)) + 9)) < 1e-12
print("ok")
"""


@needs_compiler
def test_concurrent_processes_and_a_half_written_library(cache, tmp_path):
    src = SRC % 7
    lib = jit.shared_library("casshell_test_race", src)  # its name and contents
    data = lib.read_bytes()
    race = tmp_path / "race"
    planted = race / lib.relative_to(cache)
    planted.parent.mkdir(parents=True)
    planted.write_bytes(data[: len(data) // 2])  # as a writer stopped halfway leaves it
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", RACE.format(src=src), str(go),
                               str(tmp_path / f"ready-{i}")],
                              env=_env(race), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for i in range(3)]
    deadline = time.monotonic() + 120
    while not all((tmp_path / f"ready-{i}").exists() for i in range(3)):
        assert time.monotonic() < deadline and all(p.poll() is None for p in procs)
        time.sleep(0.01)
    go.touch()  # all at once
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0 and out.strip() == "ok" and not err.strip(), err[-3000:]
    libs = _libraries(race)
    assert planted in libs and len(libs) == 2 and all(_verified(lib) for lib in libs)
    assert planted.read_bytes() == data
    assert not list(planted.parent.glob("*.tmp")) and not list(planted.parent.glob(".*"))


# -- key, size bound, info and clear ------------------------------------------------------

@needs_compiler
def test_key_separates_architecture_platform_compiler_and_flags(cache, monkeypatch, tmp_path):
    base = jit.shared_library("casshell_test_key", SRC % 0)
    assert platform.machine() in base.parent.name and sys.platform in base.parent.name

    def variant(**patch):
        with monkeypatch.context() as m:
            _fresh_state(m)
            for name, value in patch.items():
                if name == "machine":
                    m.setattr(platform, "machine", lambda: value)
                elif name == "PATH":
                    m.setenv(name, value)
            flags = ("-O1", "-fPIC", "-shared") if "flags" in patch else jit.FLAGS
            return jit.shared_library("casshell_test_key", SRC % 0, flags)

    arm = variant(machine="aarch64")
    assert "aarch64" in arm.parent.name and arm.name != base.name
    wrapper = tmp_path / "bin"
    wrapper.mkdir()
    (wrapper / "gcc").write_text(f'#!/bin/sh\nexec {COMPILER} "$@"\n')
    (wrapper / "gcc").chmod(0o755)
    other_compiler = variant(PATH=f"{wrapper}{os.pathsep}{os.environ.get('PATH', '')}")
    assert other_compiler.parent == base.parent and other_compiler.name != base.name
    other_flags = variant(flags="-O1")
    assert other_flags.parent == base.parent and other_flags.name != base.name


@needs_compiler
def test_compiler_identity_asked_once_and_lazily(cache, tmp_path):
    wrapper, log = tmp_path / "bin", tmp_path / "compiler.log"
    wrapper.mkdir()
    (wrapper / "gcc").write_text(f'#!/bin/sh\necho "$@" >> {log}\nexec {COMPILER} "$@"\n')
    (wrapper / "gcc").chmod(0o755)
    code = (f"import casshell.jit as jit\nfrom pathlib import Path\nlog = Path({str(log)!r})\n"
            "assert not log.exists()\n"
            f"assert jit.shared_library('casshell_test_once_a', {SRC % 1!r})\n"
            f"assert jit.shared_library('casshell_test_once_b', {SRC % 2!r})\n"
            "print(log.read_text().count('--version'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=_env(cache, PATH=f"{wrapper}{os.pathsep}{os.environ.get('PATH', '')}"))
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "1"


@needs_compiler
def test_size_bound_info_and_clear(cache, monkeypatch):
    a = jit.shared_library("casshell_test_lru_a", SRC % 1)
    b = jit.shared_library("casshell_test_lru_b", SRC % 2)
    size = a.stat().st_size + a.with_name(a.name + ".sha256").stat().st_size
    now = time.time()
    os.utime(a, (now - 100, now - 100))
    os.utime(b, (now - 200, now - 200))
    assert jit.shared_library("casshell_test_lru_b", SRC % 2) == b  # a use: b is now newer
    monkeypatch.setenv("CASSHELL_CACHE_MAX_MB", str(2.5 * size / 2**20))
    c = jit.shared_library("casshell_test_lru_c", SRC % 3)
    assert not a.exists() and b.exists() and c.exists()  # a, least recently used, is gone
    assert not a.with_name(a.name + ".sha256").exists()
    (c.parent / "notes.txt").write_text("not casshell's")
    info = jit.cache_info()
    assert info["directory"] == str(c.parent)
    assert sorted(e["name"] for e in info["entries"]) == sorted([b.name, c.name])
    assert all(e["verified"] for e in info["entries"])
    files = [b, c, b.with_name(b.name + ".sha256"), c.with_name(c.name + ".sha256")]
    assert info["files"] == 4 and info["bytes"] == sum(p.stat().st_size for p in files)
    assert abs(info["max_bytes"] - 2.5 * size) <= 1
    assert jit.cache_clear() == 2
    assert os.listdir(c.parent) == ["notes.txt"]
    after = jit.cache_info()
    assert after["files"] == 0 and after["bytes"] == 0 and after["entries"] == []
    # cleared libraries are simply compiled again
    assert jit.c_library("casshell_test_lru_a", SRC % 1, SIGS).casshell_test_add(1, 1) == 3
