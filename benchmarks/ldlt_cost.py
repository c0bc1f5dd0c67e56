"""The banded LDL^T factorisation (casshell/linalg/ldlt.c) against the code before, on
the real KKT matrices of one 3D point, in one process, interleaved.

One ``casshell.solve3d`` (Volvox k = 2, w = 0.2, ns = 256, nz = 8 and its two halved
meshes) records every matrix it factorises (``SymmetricBand.factor``); the last one of
each band size is then factorised by this code's ``casshell_ldlt_factor`` and by the
C source of ``--old`` (``git show REF:casshell/linalg/ldlt.c``, compiled under another
library name with the same flags), ``--reps`` times alternating the two; the medians,
their ratio, the multiply-add rate (N kl^2 / 2 per factorisation) and the largest
relative difference of the two factors (L and D) and of their negative counts.  The
new code is also compiled without AVX2/FMA (plain -O3) to check that it builds and
gives the same factors.

Run:  python benchmarks/ldlt_cost.py [--reps 15] [--old main]
Writes benchmarks/results/ldlt_cost.json.
"""
import argparse
import ctypes
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
POINT = {"k": 2.0, "w": 0.2}


def record_matrices():
    """{N: (SymmetricBand, data)}: the last matrix of each size one solve3d factorises."""
    import casshell
    from casshell.linalg import ldlt

    seen = {}
    factor = ldlt.SymmetricBand.factor

    def keep(self, data, tol=ldlt.PIVOT_TOL):
        seen[self.N] = (self, np.array(data, dtype=float))
        return factor(self, data, tol)

    ldlt.SymmetricBand.factor = keep
    try:
        casshell.solve3d("volvox", params=POINT, progress=False)
    finally:
        ldlt.SymmetricBand.factor = factor
    return seen


def old_library(ref: str):
    """The factorisation of ``git show REF:casshell/linalg/ldlt.c`` (the old signature:
    two work arrays of kl doubles)."""
    from casshell.jit import c_library
    from casshell.linalg.ldlt import _flags

    src = subprocess.run(["git", "show", f"{ref}:casshell/linalg/ldlt.c"], cwd=HERE.parent,
                         capture_output=True, text=True, check=True).stdout
    vp, ci, cd = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib = c_library("casshell_ldlt_before", src,
                    {"casshell_ldlt_factor": ([vp, ci, ci, cd, vp, vp, vp], ci)}, _flags())

    def run(ab, n, kl, tol, rmax):
        work = np.empty(2 * max(kl, 1))
        return lib.casshell_ldlt_factor(ab.ctypes.data, n, kl, tol, rmax.ctypes.data,
                                        work.ctypes.data, work[max(kl, 1):].ctypes.data)
    return run, src


def new_library(flags=None):
    """This code's factorisation (compiled with ``flags``, default the package's)."""
    from casshell.jit import c_library
    from casshell.linalg import ldlt

    vp, ci, cd = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib = c_library("casshell_ldlt" if flags is None else "casshell_ldlt_plain", ldlt._SOURCE,
                    {"casshell_ldlt_factor": ([vp, ci, ci, cd, vp, vp], ci),
                     "casshell_ldlt_work": ([ci], ci)},
                    ldlt._flags() if flags is None else flags)

    def run(ab, n, kl, tol, rmax):
        work = np.empty(lib.casshell_ldlt_work(kl))
        return lib.casshell_ldlt_factor(ab.ctypes.data, n, kl, tol, rmax.ctypes.data,
                                        work.ctypes.data)
    return run


def rel_diff(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--old", default="main", help="git ref of the code before")
    args = ap.parse_args(argv)
    from casshell.linalg import ldlt

    old, _ = old_library(args.old)
    new = new_library()
    plain = new_library(("-O3", "-fPIC", "-shared"))
    mats = record_matrices()
    out = {"point": {"scene": "volvox", **POINT, "ns": 256, "nz": 8}, "old_ref": args.old,
           "flags": list(ldlt._flags()), "reps": args.reps, "bands": []}
    for N in sorted(mats, reverse=True):
        band, data = mats[N]
        ab0 = band.band(data)
        rmax = np.empty(N)
        ldlt._library().casshell_ldlt_rowmax(ab0.ctypes.data, N, band.kl, rmax.ctypes.data)
        fac, info, times = {}, {}, {"old": [], "new": []}
        for name, f in (("old", old), ("new", new), ("plain", plain)):
            ab = ab0.copy()
            info[name] = f(ab, N, band.kl, ldlt.PIVOT_TOL, rmax)
            fac[name] = ab
        for _ in range(args.reps):
            for name, f in (("old", old), ("new", new)):
                ab = ab0.copy()
                t = time.perf_counter()
                f(ab, N, band.kl, ldlt.PIVOT_TOL, rmax)
                times[name].append(time.perf_counter() - t)
        mo, mn = statistics.median(times["old"]), statistics.median(times["new"])
        flops = N * band.kl ** 2 / 2
        row = {"N": N, "kl": band.kl, "old_seconds": times["old"], "new_seconds": times["new"],
               "old_median": mo, "new_median": mn, "speedup": mo / mn,
               "old_fma_per_second": flops / mo, "new_fma_per_second": flops / mn,
               "negative": info, "factor_rel_diff": rel_diff(fac["new"], fac["old"]),
               "plain_rel_diff": rel_diff(fac["plain"], fac["old"])}
        out["bands"].append(row)
        print(f"N = {N}, kl = {band.kl}: old {1e3 * mo:.1f} ms ({flops / mo / 1e9:.2f}e9 FMA/s), "
              f"new {1e3 * mn:.1f} ms ({flops / mn / 1e9:.2f}e9 FMA/s), speed-up {mo / mn:.2f}x; "
              f"negatives {info}; factors' relative difference {row['factor_rel_diff']:.1e} "
              f"(plain -O3: {row['plain_rel_diff']:.1e})", flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "ldlt_cost.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
