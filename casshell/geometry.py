"""Geometry of deformed shapes: thickness, self-intersection and interpenetration.

Nothing in the energy stops the sheet from passing through itself (docs/model.md),
so every reported shape is checked.  The deformed thickness is
``h0 = t / (f0s f0phi)`` to leading order (the paper's section on other shell theories).
The midline (a meridian in the half-plane r >= 0) self-intersects where two of its
segments cross, or where it crosses the axis away from a pole; it interpenetrates where
two parts that are far apart along the sheet come closer than the sum of their half
thicknesses.  "Far apart" means more than ``pi`` times the local thickness along the
deformed midline: nearer points are neighbours round a bend, never a contact.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from .jit import c_library

__all__ = ["deformed_thickness", "contact_check"]


def deformed_thickness(t: float, f0s: np.ndarray, f0phi: np.ndarray) -> np.ndarray:
    """Leading-order deformed thickness h0 = t / (f0s f0phi)."""
    return t / (np.asarray(f0s) * np.asarray(f0phi))


def _pairs_cross(a: np.ndarray, d: np.ndarray, i: np.ndarray, j: np.ndarray) -> bool:
    """Whether any segment a[i] + u d[i] crosses a[j] + v d[j] strictly inside both."""
    r, s = d[i], d[j]
    denom = r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]
    qp = a[j] - a[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / denom
        v = (qp[:, 0] * r[:, 1] - qp[:, 1] * r[:, 0]) / denom
    return bool(np.any((denom != 0) & (u > 0) & (u < 1) & (v > 0) & (v < 1)))


def _segments_cross(p: np.ndarray, gap: int = 2) -> bool:
    """Whether any two non-adjacent segments of the polyline through points p cross.

    Compiled (geometry.c): blocks of segments and their bounding boxes.  Without a
    compiler, broad phase: only pairs whose z-ranges overlap (segments sorted by their lower z)
    and whose r-ranges overlap are tested exactly, so a meridian that is monotone in z
    costs O(n log n) rather than O(n^2)."""
    lib = _library() if gap == 2 else None
    if lib is not None:
        x, z = np.ascontiguousarray(p[:, 0], dtype=float), np.ascontiguousarray(p[:, 1], dtype=float)
        box = np.empty(4 * (-(-len(x) // 16) + 1))
        return bool(lib.casshell_segments_cross(x.ctypes.data, z.ctypes.data, len(x),
                                                box.ctypes.data))
    return _segments_cross_numpy(p, gap)


def _segments_cross_numpy(p: np.ndarray, gap: int = 2) -> bool:
    """The broad phase of :func:`_segments_cross` in numpy."""
    a, d = p[:-1], np.diff(p, axis=0)
    n = len(a)
    if n < 3:
        return False
    b = a + d
    zlo, zhi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    order = np.argsort(zlo, kind="stable")
    zlo_s, zhi_s = zlo[order], zhi[order]
    ends = np.searchsorted(zlo_s, zhi_s, side="right")
    counts = np.maximum(ends - np.arange(n) - 1, 0)
    if counts.sum() == 0:
        return False
    ii = np.repeat(np.arange(n), counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    jj = ii + 1 + offsets
    i, j = order[ii], order[jj]
    rlo, rhi = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
    keep = (np.abs(i - j) >= gap) & (rlo[i] <= rhi[j]) & (rlo[j] <= rhi[i])
    i, j = i[keep], j[keep]
    if not len(i):
        return False
    return _pairs_cross(a, d, i, j)


def _segments_cross_bruteforce(p: np.ndarray, gap: int = 2) -> bool:
    """All pairs (for tests of the broad phase)."""
    a, d = p[:-1], np.diff(p, axis=0)
    n = len(a)
    if n < 3:
        return False
    i, j = np.triu_indices(n, k=gap)
    return _pairs_cross(a, d, i, j)


def _gaps(P, A, H, i, j) -> np.ndarray:
    """Gap (distance minus half thicknesses) of the pairs (i, j) far apart along the
    sheet (|A_i - A_j| > pi max(H_i, H_j)); inf for the others."""
    far = np.abs(A[i] - A[j]) > np.pi * np.maximum(H[i], H[j])
    gap = np.hypot(P[i, 0] - P[j, 0], P[i, 1] - P[j, 1]) - 0.5 * (H[i] + H[j])
    return np.where(far, gap, np.inf)


_SOURCE = (Path(__file__).with_name("geometry.c")).read_text()


@lru_cache(maxsize=1)
def _library():
    """The compiled exact searches of geometry.c (casshell.jit), or None without a
    compiler (then the numpy versions here are used)."""
    import ctypes

    vp, ci = ctypes.c_void_p, ctypes.c_int
    return c_library("casshell_geometry", _SOURCE,
                     {"casshell_segments_cross": ([vp, vp, ci, vp], ci),
                      "casshell_min_far_gap": ([vp, vp, vp, vp, ci, vp, vp], ctypes.c_double),
                      "casshell_contact": ([vp, vp, vp, ci, ci, ci, vp, vp], None)},
                     ("-O2", "-fPIC", "-shared"))


def _gap_matrix(P: np.ndarray, A: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Gaps of all pairs of the points (inf for pairs not far apart along the sheet)."""
    G = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
    G -= 0.5 * (H[:, None] + H[None, :])
    G[np.abs(A[:, None] - A[None, :]) <= np.pi * np.maximum(H[:, None], H[None, :])] = np.inf
    return G


def _min_far_gap(P: np.ndarray, A: np.ndarray, H: np.ndarray, sample: int = 150) -> float:
    """min over pairs far apart along the sheet of their distance minus their half
    thicknesses; inf if there is no such pair.

    Compiled (geometry.c): exact, by blocks of points and their bounding boxes.
    Without a compiler: all pairs of a subsample of at most ``sample`` points, then
    every pair of points within one subsample stride of each near-minimal subsample pair: exact when the
    closest approach lies within a stride of a pair that is near-minimal in the
    subsample, as it does for a smooth midline.  Cost O(sample^2), whatever the mesh."""
    lib = _library()
    if lib is not None:
        x, z = np.ascontiguousarray(P[:, 0]), np.ascontiguousarray(P[:, 1])
        A, H = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(H, dtype=float)
        nb = -(-len(x) // 16) + 1
        box, hmax = np.empty(4 * nb), np.empty(4 * nb)
        return float(lib.casshell_min_far_gap(x.ctypes.data, z.ctypes.data, A.ctypes.data,
                                              H.ctypes.data, len(x), box.ctypes.data,
                                              hmax.ctypes.data))
    n = len(P)
    stride = max(1, -(-n // sample))
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    Ps, As, Hs = P[idx], A[idx], H[idx]
    G = _gap_matrix(Ps, As, Hs).ravel()
    best = float(np.min(G))
    if not np.isfinite(best) or stride == 1:
        return best
    step = np.max(np.hypot(*np.diff(Ps, axis=0).T))
    cand = np.flatnonzero(G <= best + 2 * step)
    cand = cand[np.argsort(G[cand])[:32]]
    ci, cj = idx[cand // len(idx)], idx[cand % len(idx)]
    off = np.arange(-stride, stride + 1)
    a = np.clip(ci[:, None, None] + off[None, :, None], 0, n - 1)
    b = np.clip(cj[:, None, None] + off[None, None, :], 0, n - 1)
    a, b = np.broadcast_arrays(a, b)
    return min(best, float(np.min(_gaps(P, A, H, a.ravel(), b.ravel()))))


def contact_check(rt: np.ndarray, zt: np.ndarray, thickness: np.ndarray,
                  pole_ends: tuple[bool, bool] = (True, True)) -> dict:
    """Self-intersection and interpenetration of a deformed midline.

    ``rt, zt`` at the nodes, ``thickness`` at the nodes.  Returns
    ``{"self_intersects", "interpenetrates", "min_gap"}`` with ``min_gap`` the smallest
    distance between far-apart parts minus their half thicknesses (negative: overlap).
    """
    rt, zt, h = (np.ascontiguousarray(a, dtype=float) for a in (rt, zt, thickness))
    lib = _library()
    if lib is not None and rt.ndim == 1 and rt.shape == zt.shape == h.shape:
        m = len(rt)
        work, out = np.empty(10 * (m // 16 + 2) + m), np.empty(2)
        lib.casshell_contact(rt.ctypes.data, zt.ctypes.data, h.ctypes.data, m,
                             int(pole_ends[0]), int(pole_ends[1]), work.ctypes.data,
                             out.ctypes.data)
        min_gap = float(out[0])
        return {"self_intersects": bool(out[1]), "interpenetrates": bool(min_gap < 0),
                "min_gap": min_gap}
    return _contact_check_numpy(rt, zt, h, pole_ends)


def _contact_check_numpy(rt, zt, h, pole_ends) -> dict:
    """:func:`contact_check` in numpy (no compiler, and the reference of the tests)."""
    pts = np.column_stack([rt, zt])
    crosses = _segments_cross(pts)
    inner = slice(1 if pole_ends[0] else 0, len(rt) - 1 if pole_ends[1] else len(rt))
    through_axis = bool(np.any(rt[inner] < 0))
    seg = np.hypot(np.diff(rt), np.diff(zt))
    A = np.concatenate([[0.0], np.cumsum(seg)])
    min_gap = _min_far_gap(pts, A, h)
    # the mirror image across the axis: a part nearer the axis than half its thickness
    keep = np.ones(len(rt), dtype=bool)
    if pole_ends[0]:
        keep &= A > np.pi * h
    if pole_ends[1]:
        keep &= A < A[-1] - np.pi * h
    if keep.any():
        min_gap = min(min_gap, float(np.min(np.abs(rt[keep]) - 0.5 * h[keep])))
    return {"self_intersects": bool(crosses or through_axis),
            "interpenetrates": bool(min_gap < 0), "min_gap": min_gap}
