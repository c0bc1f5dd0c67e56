"""Fuzz campaign: casshell.solve on random smooth scenes and random (also bad) inputs.

Run:  python benchmarks/fuzz_campaign.py --cases 1000 --seed 0 [--loader-cases 500]
      [--environment 24]

Every case is classified (:func:`run_case`) as one of

* ``converged_ok``: ``converged=True``, finite energy and d (the reported values and
  the plain ones on the mesh), and the independent stationarity check
  (:func:`casshell.verify.stationarity.projected_gradient`) passes (below THRESHOLD, or
  within 10 x the rounding floor of a stiff case);
* ``converged_but_failed_check``: ``converged=True`` but the check fails, the mesh
  energy (``energy_mesh``) disagrees with the numpy re-implementation, or energy/d are
  not finite (must be 0);
* ``not_converged``: ``converged=False`` with a non-empty message;
* ``input_error``: :class:`casshell.InputError` with a non-empty message;
* ``other_casshell_error``: another :class:`casshell.CasshellError` with a message;
* ``crash``: any other exception (tracebacks of the first few are kept).

Apart from the category, three anomalies are counted (each must be 0):
``empty_message`` (an error or a non-convergence without a message),
``bad_input_accepted`` (input known to be bad, :func:`expected_input_errors`, that did
not raise InputError) and ``checker_exception`` (the independent check itself failed).

Loader cases (``--loader-cases``, :func:`loader_campaign`): a saved solution and a
branch (as ``casshell trace --out`` writes it) damaged at random, one of
:data:`LOADER_KINDS` (truncated, not JSON, a newer version, a dropped key, an array of
the wrong length, parameters that do not fit the scene, ...): each must load if intact
(optional keys dropped, unknown keys added) and otherwise be refused with an InputError
naming the file.  Outcomes ``loaded``, ``refused``, ``refused_without_path``, ``crash``;
anomalies (each must be 0) ``crash``, ``refused_without_path``, ``corrupt_loaded``,
``valid_refused``.

Environment cases (``--environment``, :func:`environment_campaign`): ``casshell solve``
in a fresh process under one fault of the compiled-kernel cache (:data:`ENV_FAULTS`:
libraries truncated, half-written, garbage (also with a matching checksum), emptied or
without their checksum; a compiler that writes empty files; no compiler; a read-only
cache; a full disk; a file where the cache should be; ``CASSHELL_JIT=0``).  Each must
exit 0 without a traceback and with at most a one-line warning, give the energy and d
of a clean run to 1e-12, and leave the cache healthy (damaged libraries rebuilt and
verified, no empty or half-written library, a read-only cache untouched).  Outcomes
``ok`` and the failures ``failed``, ``traceback``, ``noisy``, ``wrong_numbers``,
``cache_not_healthy`` (each must be 0).

The generator (:func:`make_case`) is written against a small ``draw`` interface so
that the same code serves this script (:class:`NumpyDraw`, a seeded numpy RNG) and the
property-based test ``tests/test_fuzz.py`` (a hypothesis adapter there).

Scenes: the unit sphere (two poles), a spherical cap (pole + free edge, either way
round), a flat disc (pole + free edge) and a spherical band (two free edges).  The
intrinsic geometry of each of f0s, f0phi, k0s, k0phi is a constant plus smoothed steps
``a H((s - p)/w)`` (shared positions/widths, ``H = (1 + tanh)/2``) plus sines.  All
numbers are scene parameters, so the NLP of a template is built once per (model, n).
Templates come in a "strict" variant (Param bounds: t > 0, widths > 0) and a "lenient"
one (no bounds at all: casshell's own checks must catch bad values).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
for _p in (str(_ROOT), str(_ROOT / "tests")):  # a source checkout: its casshell, and the
    if _p not in sys.path:                     # cases it shares with the tests
        sys.path.insert(0, _p)

from casshell.results import versions  # noqa: E402
from casshell.verify.stationarity import THRESHOLD  # noqa: E402
from fuzzing import (ANOMALIES, CATEGORIES, NumpyDraw, _jsonable, _message_kind,  # noqa: E402
                     make_case, run_case)
from fuzzing_env import environment_campaign  # noqa: E402
from fuzzing_files import loader_campaign  # noqa: E402

# ---------------------------------------------------------------------------- campaign
def campaign(cases: int, seed: int, n_range=(50, 200), keep_tracebacks=5,
             progress=True) -> dict:
    rng = np.random.default_rng(seed)
    draw = NumpyDraw(rng)
    counts = {k: 0 for k in CATEGORIES}
    anomalies = {k: 0 for k in ANOMALIES}
    times, crashes, failed, accepted, rels, locs = [], [], [], [], [], []
    kinds: dict[str, int] = {}
    records: list[dict] = []
    t_start = time.perf_counter()
    for i in range(cases):
        case = make_case(draw, n_range=n_range)
        res = run_case(case)
        cat = res["category"]
        counts[cat] += 1
        times.append(res["seconds"])
        for a in res["anomalies"]:
            anomalies[a] += 1
        if cat == "crash" and len(crashes) < keep_tracebacks:
            crashes.append({"index": i, **res})
        if cat == "converged_but_failed_check" and len(failed) < keep_tracebacks:
            failed.append({"index": i, **res})
        if "bad_input_accepted" in res["anomalies"] and len(accepted) < keep_tracebacks:
            accepted.append({"index": i, **res})
        if cat == "converged_ok":
            rels.append(res["check"]["relative"])
            locs.append(res["check"]["global_relative"])
        if cat in ("input_error", "other_casshell_error", "not_converged"):
            kind = f"{cat}: {_message_kind(res.get('message', ''))}"
            kinds[kind] = kinds.get(kind, 0) + 1
        records.append({"category": cat, "anomalies": res["anomalies"],
                        "model": case.model, "scene": case.scene.name, "n": repr(case.n),
                        "seconds": round(res["seconds"], 4), "bad": case.bad,
                        "relative": res.get("check", {}).get("relative"),
                        "global_relative": res.get("check", {}).get("global_relative"),
                        "message": str(res.get("message", ""))[:160]})
        if progress and (i + 1) % 50 == 0:
            el = time.perf_counter() - t_start
            print(f"  {i + 1}/{cases}  {el:.0f} s  " +
                  " ".join(f"{k}={v}" for k, v in {**counts, **anomalies}.items() if v),
                  flush=True)
    total = time.perf_counter() - t_start
    rel = np.array(rels) if rels else np.array([np.nan])
    loc = np.array(locs) if locs else np.array([np.nan])
    return {
        "cases": cases, "seed": seed, "n_range": list(n_range), "threshold": THRESHOLD,
        "counts": counts, "anomalies": anomalies,
        "total_seconds": total, "median_case_seconds": float(np.median(times)),
        "max_case_seconds": float(np.max(times)),
        "converged_relative_stationarity": {"max": float(np.max(rel)),
                                            "median": float(np.median(rel))},
        "converged_global_relative": {"max": float(np.max(loc)),
                                         "median": float(np.median(loc))},
        "message_kinds": dict(sorted(kinds.items(), key=lambda kv: -kv[1])),
        "crashes": crashes, "failed_checks": failed, "bad_input_accepted": accepted,
        "records": records,
        "versions": versions(),
    }

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-min", type=int, default=50)
    ap.add_argument("--n-max", type=int, default=200)
    ap.add_argument("--loader-cases", type=int, default=500,
                    help="damaged solution and branch files to load (0: none)")
    ap.add_argument("--environment", type=int, default=24,
                    help="solves in fresh processes under faults of the compiled-kernel "
                         "cache (damaged libraries, no or a broken compiler, read-only or "
                         "full disk); the first ones take each fault in turn (0: none)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "fuzz_campaign.json"))
    args = ap.parse_args(argv)
    res = campaign(args.cases, args.seed, n_range=(args.n_min, args.n_max))
    if args.loader_cases:
        res["loaders"] = loader_campaign(args.loader_cases, args.seed)
    if args.environment:
        res["environment"] = environment_campaign(args.environment, args.seed)
    print()
    print(f"fuzz campaign: {args.cases} cases, seed {args.seed}, n in "
          f"[{args.n_min}, {args.n_max}], threshold {THRESHOLD:g}")
    print(f"{'outcome':<30}{'count':>8}")
    for k, v in res["counts"].items():
        print(f"{k:<30}{v:>8}")
    for k, v in res["anomalies"].items():
        print(f"  anomaly {k:<21}{v:>8}")
    print(f"{'total time [s]':<30}{res['total_seconds']:>8.1f}")
    print(f"{'median case time [s]':<30}{res['median_case_seconds']:>8.3f}")
    r = res["converged_relative_stationarity"]
    print(f"{'max relative (converged ok)':<30}{r['max']:>8.1e}")
    print("most frequent refusals / failures:")
    for k, v in list(res["message_kinds"].items())[:12]:
        print(f"  {v:>5}  {k}")
    print(f"{'max global_relative (conv ok)':<30}"
          f"{res['converged_global_relative']['max']:>8.1e}")
    for title, items in (("crash", res["crashes"]), ("failed check", res["failed_checks"]),
                         ("bad input accepted", res["bad_input_accepted"])):
        for c in items:
            print(f"\n--- {title} #{c['index']}: {c.get('error_type', '')} "
                  f"{c.get('problem', '')} {str(c.get('message', ''))[:300]}\n"
                  f"{c['case']}\n{c.get('traceback', '')}")
    if "loaders" in res:
        lo = res["loaders"]
        print(f"\nloader cases: {lo['cases']} damaged or intact files, {len(lo['kinds'])} kinds")
        for k, v in {**lo["counts"], **{f"anomaly {a}": n for a, n in lo["anomalies"].items()}}.items():
            print(f"  {k:<28}{v:>8}")
        for c in lo["anomalous"]:
            print(f"\n--- loader {c['file']} {c['kind']} {c['detail']}: {c['outcome']} "
                  f"{c.get('message', '')[:300]}\n{c.get('traceback', '')}")
    if "environment" in res:
        en = res["environment"]
        print(f"\nenvironment faults: {en['cases']} solves in fresh processes, "
              f"{en['seconds']:.0f} s")
        for k, v in en["counts"].items():
            print(f"  {k:<28}{v:>8}")
        for fault, outcomes in en["by_fault"].items():
            print(f"    {fault:<30}" + ", ".join(f"{o} {c}" for o, c in outcomes.items()))
        for c in en["failures"]:
            print(f"\n--- environment {c['fault']} ({c['model']}, n={c['n']}): {c['outcome']}, "
                  f"exit {c['returncode']}\n{c['stderr'][-1000:]}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(_jsonable(res), indent=1, allow_nan=True, default=repr))
    print(f"wrote {out}")
    bad = (res["counts"]["crash"] + res["counts"]["converged_but_failed_check"]
           + sum(res["anomalies"].values())
           + sum(res.get("loaders", {}).get("anomalies", {}).values())
           + sum(v for k, v in res.get("environment", {}).get("counts", {}).items() if k != "ok"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
