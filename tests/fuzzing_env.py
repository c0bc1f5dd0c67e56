"""Faults of the compiled-kernel cache's environment (the fuzz campaign's environment
cases, benchmarks/fuzz_campaign.py; tests/test_fuzz.py), injected with
:mod:`env_faults`."""
from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import casshell
import env_faults as faults
from casshell import jit
from fuzzing import _WARNING, NumpyDraw

_ROOT = str(Path(__file__).resolve().parents[1])  # the source checkout, for the subprocesses

# Faults of the compiled-kernel cache's environment (tests/env_faults.py): each case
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

