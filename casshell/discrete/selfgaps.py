"""The measures and the choice of the self-contact candidates of
:meth:`casshell.discrete.contact.ContactGeometry.candidates` in one compiled call
(:func:`self_candidates`): the same arithmetic as the numpy path of
:func:`casshell.discrete.contact._self_from_pairs`, operation for operation (compiled
without contracting multiply-adds), so that the candidates are the same; None without a
compiler (the caller takes the numpy path)."""
from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from ..jit import FLAGS, c_library

__all__ = ["self_candidates"]

_SOURCE = r"""
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

/* One candidate: node i against segment or vertex j (kind 0: vertex, "node"; 1:
   segment, "self"), its gap and, for a segment, the signed distance (cross). */
typedef struct { int64_t i, j; int kind; double gap, cross; } cand;

static int order(const void *pa, const void *pb) {
  const cand *a = (const cand *)pa, *b = (const cand *)pb;
  if (a->i != b->i) return a->i < b->i ? -1 : 1;
  if (a->gap != b->gap) return a->gap < b->gap ? -1 : 1;
  if (a->kind != b->kind) return a->kind < b->kind ? -1 : 1;
  if (a->j != b->j) return a->j < b->j ? -1 : 1;
  return 0;
}

/* u of node i against segment j (the foot's parameter along it) */
static double u_of(const double *X, int64_t i, int64_t j) {
  double t0 = X[2 * (j + 1)] - X[2 * j], t1 = X[2 * (j + 1) + 1] - X[2 * j + 1];
  double d0 = X[2 * i] - X[2 * j], d1 = X[2 * i + 1] - X[2 * j + 1];
  double L2 = t0 * t0 + t1 * t1;
  return (d0 * t0 + d1 * t1) / L2;
}

/* X: (n + 1) x 2 positions, h, A: thickness and arclength at the nodes; the
   node-segment pairs (si, sj) and the node-vertex pairs (vi, vj); the candidates kept
   (at most per_node per node, by gap, kind and j) written to out_* (room for ns + nv)
   in the order of their nodes; returns their count, or -1 if out of memory. */
int64_t casshell_self_candidates(int64_t n, const double *X, const double *h,
                                 const double *A, int64_t ns, const int64_t *si,
                                 const int64_t *sj, int64_t nv, const int64_t *vi,
                                 const int64_t *vj, double margin, int64_t per_node,
                                 int64_t *out_i, int64_t *out_j, int *out_kind,
                                 double *out_cross) {
  int64_t m = 0, k, q;
  cand *work = (cand *)malloc(sizeof(cand) * (size_t)(ns + nv > 0 ? ns + nv : 1));
  if (!work) return -1;
  for (k = 0; k < ns; ++k) {
    int64_t i = si[k], j = sj[k];
    double t0 = X[2 * (j + 1)] - X[2 * j], t1 = X[2 * (j + 1) + 1] - X[2 * j + 1];
    double d0 = X[2 * i] - X[2 * j], d1 = X[2 * i + 1] - X[2 * j + 1];
    double L2 = t0 * t0 + t1 * t1;
    double u = (d0 * t0 + d1 * t1) / L2;
    double cross = (d1 * t0 - d0 * t1) / sqrt(L2);
    double hs = fmax(h[j], h[j + 1]);
    double gap = fabs(cross) - 0.5 * (h[i] + hs);
    double Am = 0.5 * (A[j + 1] + A[j]);
    int far = fabs(A[i] - Am) > M_PI * fmax(h[i], hs);
    if (far && j > i && u >= 0 && u <= 1 && gap < margin * h[i]) {
      work[m].i = i; work[m].j = j; work[m].kind = 1; work[m].gap = gap;
      work[m].cross = cross; ++m;
    }
  }
  for (k = 0; k < nv; ++k) {
    int64_t i = vi[k], j = vj[k];
    int before = j > 0 ? u_of(X, i, j - 1) > 1 : 1;
    int after = j < n ? u_of(X, i, j) < 0 : 1;
    double dist = hypot(X[2 * i] - X[2 * j], X[2 * i + 1] - X[2 * j + 1]);
    double gap = dist - 0.5 * (h[i] + h[j]);
    int far = fabs(A[i] - A[j]) > M_PI * fmax(h[i], h[j]);
    if (far && j > i && before && after && gap < margin * h[i]) {
      work[m].i = i; work[m].j = j; work[m].kind = 0; work[m].gap = gap;
      work[m].cross = 0.0; ++m;
    }
  }
  qsort(work, (size_t)m, sizeof(cand), order);
  int64_t out = 0, run = 0;
  for (q = 0; q < m; ++q) {
    run = (q > 0 && work[q].i == work[q - 1].i) ? run + 1 : 0;
    if (run < per_node) {
      out_i[out] = work[q].i; out_j[out] = work[q].j; out_kind[out] = work[q].kind;
      out_cross[out] = work[q].cross; ++out;
    }
  }
  free(work);
  return out;
}
"""

@lru_cache(maxsize=1)
def _library():
    vp, ci, cd = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
    flags = tuple(FLAGS) + ("-ffp-contract=off",)  # (numpy's rounding: no fused a * b + c)
    return c_library("casshell_selfgaps", _SOURCE,
                     {"casshell_self_candidates": ([ci, vp, vp, vp, ci, vp, vp, ci, vp, vp, cd,
                                                    ci, vp, vp, vp, vp], ci)}, flags)


def self_candidates(X, h, A, margin: float, per_node: int, si, sj, vi, vj):
    """The candidates of ``_self_from_pairs`` (before their sides): arrays (node, j, kind
    (1 a segment, 0 a vertex), cross) in its order; None without the compiled routine."""
    lib = _library()
    if lib is None:
        return None
    X = np.ascontiguousarray(X, dtype=float)
    h = np.ascontiguousarray(h, dtype=float)
    A = np.ascontiguousarray(A, dtype=float)
    si, sj, vi, vj = (np.ascontiguousarray(a, dtype=np.int64) for a in (si, sj, vi, vj))
    total = max(len(si) + len(vi), 1)
    oi, oj = np.empty(total, np.int64), np.empty(total, np.int64)
    ok = np.empty(total, np.intc)
    oc = np.empty(total)
    count = lib.casshell_self_candidates(len(X) - 1, X.ctypes.data, h.ctypes.data,
                                         A.ctypes.data, len(si), si.ctypes.data,
                                         sj.ctypes.data, len(vi), vi.ctypes.data,
                                         vj.ctypes.data, float(margin), int(per_node),
                                         oi.ctypes.data, oj.ctypes.data, ok.ctypes.data,
                                         oc.ctypes.data)
    if count < 0:
        raise MemoryError("no memory for the self-contact candidates")
    return oi[:count], oj[:count], ok[:count], oc[:count]
