"""The banded LDL^T factorisation (casshell/linalg/ldlt.c) against the code before, on
the real KKT matrices of one 3D point, in one process, interleaved.

One ``casshell.solve3d`` (Volvox k = 2, w = 0.2, ns = 256, nz = 8 and its two halved
meshes) records every matrix it factorises (``SymmetricBand.factor``); the last one of
each band size is then factorised by this code's ``casshell_ldlt_factor`` and by the
C source of ``--old`` (``git show REF:casshell/linalg/ldlt.c``, compiled under another
library name with the same flags), ``--reps`` times alternating the two; the medians,
their ratio, the multiply-add rate (N kl^2 / 2 per factorisation) and the largest
relative difference of the two factors (L and D, relative to the largest entry) and
their negative counts, and each one's difference from the same factorisation in long
double (the rounding errors: the KKT matrices amplify them to ~1e-10).  The new code
is also compiled without AVX2/FMA (plain -O3) to check that it builds and gives the
same factors.

Run:  python benchmarks/ldlt_cost.py [--reps 15] [--old REF]  (REF default BEFORE)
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
BEFORE = "197c9c2"  # the last commit whose ldlt.c factorises one pivot at a time
RESULTS = HERE / "results"
POINT = {"k": 2.0, "w": 0.2}
# the right-looking factorisation of the code before in long double (x86: 80 bits), the
# reference both codes' rounding errors are measured against
LONG_DOUBLE = r"""
#include <math.h>
#include <stdlib.h>
int casshell_ldlt_factor(double *a0, int n, int kl, double tol, const double *rowmax, double *c0, double *l0) {
  long V = kl + 1; long N = (long)n * V;
  long double *a = malloc(sizeof(long double) * N), *c = malloc(sizeof(long double) * (kl + 1)), *l = malloc(sizeof(long double) * (kl + 1));
  for (long i = 0; i < N; ++i) a[i] = a0[i];
  int k, t, s, neg = 0;
  for (k = 0; k < n; ++k) {
    long double d = a[k * V + kl];
    int m = (k + kl < n - 1 ? k + kl : n - 1) - k;
    if (!(fabsl(d) > tol * rowmax[k])) { neg = -(k + 1); break; }
    if (d < 0) ++neg;
    long double inv = 1.0L / d;
    for (t = 0; t < m; ++t) { long i = k + 1 + t; c[t] = a[i * V + (k - i + kl)]; l[t] = c[t] * inv; }
    for (t = 0; t < m; ++t) {
      long i = k + 1 + t; long double ci = c[t];
      long double *row = a + i * V + (kl - i) + k + 1;
      for (s = 0; s <= t; ++s) row[s] -= ci * l[s];
      row[-1] = l[t];
    }
  }
  for (long i = 0; i < N; ++i) a0[i] = (double)a[i];
  free(a); free(c); free(l);
  return neg;
}
"""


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


def long_double_library():
    from casshell.jit import c_library

    vp, ci, cd = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib = c_library("casshell_ldlt_long_double", LONG_DOUBLE,
                    {"casshell_ldlt_factor": ([vp, ci, ci, cd, vp, vp, vp], ci)},
                    ("-O2", "-fPIC", "-shared"))

    def run(ab, n, kl, tol, rmax):
        work = np.empty(2 * max(kl, 1))
        return lib.casshell_ldlt_factor(ab.ctypes.data, n, kl, tol, rmax.ctypes.data,
                                        work.ctypes.data, work[max(kl, 1):].ctypes.data)
    return run


def rel_diff(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--old", default=BEFORE, help="git ref of the code before (default: "
                    "the last commit with the factorisation one pivot at a time)")
    args = ap.parse_args(argv)
    from casshell.linalg import ldlt

    old, _ = old_library(args.old)
    new = new_library()
    plain = new_library(("-O3", "-fPIC", "-shared"))
    wide = long_double_library()
    mats = record_matrices()
    out = {"point": {"scene": "volvox", **POINT, "ns": 256, "nz": 8}, "old_ref": args.old,
           "flags": list(ldlt._flags()), "reps": args.reps, "bands": []}
    for N in sorted(mats, reverse=True):
        band, data = mats[N]
        ab0 = band.band(data)
        rmax = np.empty(N)
        ldlt._library().casshell_ldlt_rowmax(ab0.ctypes.data, N, band.kl, rmax.ctypes.data)
        fac, info, times = {}, {}, {"old": [], "new": []}
        for name, f in (("old", old), ("new", new), ("plain", plain), ("long_double", wide)):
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
               "plain_rel_diff": rel_diff(fac["plain"], fac["old"]),
               "old_error": rel_diff(fac["old"], fac["long_double"]),
               "new_error": rel_diff(fac["new"], fac["long_double"])}
        out["bands"].append(row)
        print(f"N = {N}, kl = {band.kl}: old {1e3 * mo:.1f} ms ({flops / mo / 1e9:.2f}e9 FMA/s), "
              f"new {1e3 * mn:.1f} ms ({flops / mn / 1e9:.2f}e9 FMA/s), speed-up {mo / mn:.2f}x; "
              f"negatives {info}; factors' relative difference {row['factor_rel_diff']:.1e} "
              f"(plain -O3: {row['plain_rel_diff']:.1e}); against long double: old "
              f"{row['old_error']:.1e}, new {row['new_error']:.1e}", flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "ldlt_cost.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
