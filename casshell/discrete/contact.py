"""Contact gaps of the box scheme: positions, thickness, candidates and gap functions.

The deformed midline's points are ``X_i = (rt_i, zt_i + zeta)``: ``rt_i`` an unknown,
``zt_i = z_end - sum_{l >= i} h_l fs_l sin(psit_m,l)`` (eq:drz, the midpoint rule of
:meth:`casshell.discrete.layout.Layout.deformed_z`) and ``zeta`` the shell's
translation along the axis (an unknown only against a wall).  A gap is a smooth
function of the coordinates of one to three points (:data:`GAP_POINTS`) and of the
thicknesses there, ``h0 = t / (f0s f0phi)`` at the nodes:

* ``"axis"`` at node i: ``rt_i - h_i / 2``;
* ``"wall"`` at node i: ``R - |X_i - c| - h_i / 2`` (a spherical wall of radius R
  centred at ``c`` on the axis);
* ``"node"``, node i against node j where i lies in the corner region of the vertex
  j (beyond both of its segments): ``|X_i - X_j| - (h_i + h_j) / 2``;
* ``"self"``, node i against the segment (j, j+1) onto which it projects: the signed distance of X_i from the
  segment's line, ``side`` fixing the normal that faces the node, minus
  ``(h_i + max(h_j, h_j+1)) / 2`` (the larger end thickness: then node i also keeps
  the sum of the half thicknesses from both ends of the segment, what the geometric
  check of a shape measures).

A gap that is far from zero plays no part; :func:`candidates` lists the ones below a
margin (for self-contact a spatial search, by a k-d tree, among the pairs far apart
along the sheet, one-sided: each node against the segments after it onto whose lines
it projects),
which the solvers hold at every point.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.spatial import cKDTree

from ..kernels import BufferedFunction
from ..numerics import unique_sorted
from ..problem.scene import POLE
from .selfgaps import self_candidates

__all__ = ["Gap", "GAP_POINTS", "gap_functions", "thickness_function", "ContactGeometry",
           "node_areas", "smoothed_pressure", "PRESSURE_WIDTH"]

#: the points a gap of each kind depends on
GAP_POINTS = {"axis": 1, "wall": 1, "self": 3, "node": 2}

#: the standard deviation in s (undeformed arclength, the scene's length unit) of the
#: Gaussian that smooths the contact force into a pressure (:func:`smoothed_pressure`)
PRESSURE_WIDTH = 0.02


@dataclass(frozen=True)
class Gap:
    """One non-penetration condition: its kind, its node, and for self-contact the
    segment (``segment``, ``segment + 1``) and the side of it the node is on."""

    kind: str
    node: int
    segment: int = -1
    side: float = 1.0

    @property
    def points(self) -> tuple[int, ...]:
        if self.kind == "self":
            return (self.node, self.segment, self.segment + 1)
        if self.kind == "node":  # (segment holds the other node, a vertex)
            return (self.node, self.segment)
        return (self.node,)

    def key(self) -> tuple:
        return (self.kind, self.node, self.segment)


@lru_cache(maxsize=4)
def gap_functions(kind: str) -> ca.Function:
    """SX function of one gap: inputs the points' coordinates ``P = (r, z, ...)``, their
    thicknesses ``h`` and ``par`` (self: [side, 0]; wall: [R, c]); outputs the gap,
    its gradient and Hessian in P, its derivative in h and the derivative of its
    gradient in h."""
    npt = GAP_POINTS[kind]
    P = ca.SX.sym("P", 2 * npt)
    h = ca.SX.sym("h", npt)
    par = ca.SX.sym("par", 2)
    if kind == "axis":
        G = P[0] - 0.5 * h[0]
    elif kind == "wall":
        G = par[0] - ca.sqrt(P[0] ** 2 + (P[1] - par[1]) ** 2) - 0.5 * h[0]
    elif kind == "node":
        G = ca.sqrt((P[0] - P[2]) ** 2 + (P[1] - P[3]) ** 2) - 0.5 * (h[0] + h[1])
    elif kind == "self":
        xi, xj, xk = P[0:2], P[2:4], P[4:6]
        t = xk - xj
        L2 = ca.dot(t, t)
        normal = par[0] * ca.vertcat(-t[1], t[0]) / ca.sqrt(L2)
        G = ca.dot(xi - xj, normal) - 0.5 * (h[0] + ca.fmax(h[1], h[2]))
    else:
        raise ValueError(f"unknown gap kind {kind!r}")
    grad = ca.gradient(G, P)
    return ca.Function(f"gap_{kind}", [P, h, par],
                       [G, grad, ca.densify(ca.hessian(G, P)[0]), ca.densify(ca.gradient(G, h)),
                        ca.densify(ca.jacobian(grad, h))])


@lru_cache(maxsize=16)
def thickness_function(scene) -> ca.Function:
    """SX function (s, p, dp) -> (h0, dh0 along dp): the deformed thickness
    t / (f0s f0phi) at arclength s and its derivative along a direction of the scene
    parameters."""
    s = ca.SX.sym("s")
    pv = ca.SX.sym("p", len(scene.names))
    dp = ca.SX.sym("dp", len(scene.names))
    p = {n: pv[i] for i, n in enumerate(scene.names)}
    f0s, f0phi, _, _ = scene.intrinsic(s, p)
    h = p["t"] / (f0s * f0phi)
    return ca.Function("thickness", [s, pv, dp], [h, ca.jtimes(h, pv, dp)])


def node_areas(rt: np.ndarray, zt: np.ndarray) -> np.ndarray:
    """Each node's share of the deformed midsurface: half of each conical band between
    it and its neighbours."""
    ell = np.hypot(np.diff(rt), np.diff(zt))
    band = np.pi * ell * (rt[1:] + rt[:-1])
    area = np.zeros(len(rt))
    area[:-1] += 0.5 * band
    area[1:] += 0.5 * band
    return area


def smoothed_pressure(nodes, rt, zt, at, forces, width: float = PRESSURE_WIDTH,
                      area: np.ndarray | None = None):
    """The contact pressure at the nodes, smoothed: each ring force of ``forces`` (at
    the undeformed arclength ``at``, a node's) spread over the nodes i in proportion
    to ``exp(-(s_i - at)^2 / (2 width^2)) ds_i`` (ds_i the node's share of s), which
    keeps every force whole; the pressure at a node is the force it receives over its
    share of the deformed area (:func:`node_areas`).  Where the mesh spacing is well
    above ``width`` each force stays on its own node (each node's ring force over its
    area, :meth:`casshell.continuation.contact.ContactSystem.pressure`); where it is
    below, this is the force measure smoothed by a Gaussian of standard deviation
    ``width`` in s, the same on every mesh.

    The ring forces of the gaps are node-to-segment collocation's: a bending-dominated
    sheet pressed on another carries concentrated ring forces where the contact zone
    ends and a small distributed pressure between, and the nodes a force goes to
    change with the mesh, so the forces converge as a measure (weakly), not node by
    node.  Smoothed by the fixed kernel they converge (``benchmarks/contact_pressure.py``
    measures the orders); as ``width`` goes to 0 the smoothing goes to the measure.
    ``area``: the nodes' areas, if already at hand."""
    s = np.asarray(nodes, dtype=float)
    at = np.asarray(at, dtype=float)
    forces = np.asarray(forces, dtype=float)
    if not len(at) or len(s) < 2:
        return np.zeros(len(s))
    share = np.zeros(len(s))
    ds = np.diff(s)
    share[:-1] += 0.5 * ds
    share[1:] += 0.5 * ds
    u = (s[:, None] - at[None, :]) / width
    K = np.exp(-0.5 * u * u) * share[:, None]
    K /= K.sum(axis=0)  # (>= the force's own node's share: each force kept whole)
    if area is None:
        area = node_areas(np.asarray(rt, dtype=float), np.asarray(zt, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(area > 0, (K @ forces) / area, 0.0)


class ContactGeometry:
    """Positions, thicknesses and gaps of one discretisation on fixed nodes."""

    def __init__(self, disc, nodes: np.ndarray, spec):
        self.disc, self.nodes, self.spec = disc, np.asarray(nodes, dtype=float), spec
        self.layout = disc.layout
        self.n = disc.n
        self.z_end = float(disc.scene.midline(float(self.nodes[-1]))[1])
        self.poles = tuple(end == POLE for end in disc.scene.ends)
        self._hfun = thickness_function(disc.scene)
        self._h = BufferedFunction(self._hfun.map(len(self.nodes)))
        self._h_some: dict = {}  # the thickness mapped over fewer nodes, by count
        self.hcell = np.diff(self.nodes)
        self._h_cache: dict = {}
        self._last_search = None  # (key, candidates) of the last search
        self._pairs = None  # the node pairs of the last wider search (_far_pairs)

    # ---------------------------------------------------------------- thickness
    def thickness(self, pvec: np.ndarray, direction: np.ndarray | None = None):
        """h0 at the nodes (and its derivative along ``direction`` of the parameters);
        the last few are kept (read-only arrays): a trace asks at the same parameters
        for every check of a point."""
        pvec = np.asarray(pvec, dtype=float)
        dp = np.zeros(len(pvec)) if direction is None else np.asarray(direction, dtype=float)
        key = (pvec.tobytes(), dp.tobytes())
        hit = self._h_cache.get(key)
        if hit is not None:
            return hit
        h, dh = self._h(self.nodes[None, :], pvec, dp)
        out = (np.asarray(h).ravel(), np.asarray(dh).ravel())
        for a in out:
            a.setflags(write=False)
        if len(self._h_cache) >= 8:
            self._h_cache.pop(next(iter(self._h_cache)))
        self._h_cache[key] = out
        return out

    def thickness_at(self, idx: np.ndarray, pvec: np.ndarray,
                     direction: np.ndarray | None = None):
        """h0 and its derivative along ``direction`` at the nodes ``idx`` alone: the
        values of :meth:`thickness` at those nodes (the same function at each node),
        for the fraction of the cost (the nodes padded to a power of two, so that a few
        mapped functions serve every count)."""
        idx = np.asarray(idx, dtype=int)
        m = max(8, 1 << max(len(idx) - 1, 0).bit_length())
        if m >= len(self.nodes):
            h, dh = self.thickness(pvec, direction)
            return h[idx], dh[idx]
        f = self._h_some.get(m)
        if f is None:
            f = self._h_some[m] = BufferedFunction(self._hfun.map(m))
        s = np.full(m, self.nodes[idx[0]] if len(idx) else self.nodes[0])
        s[:len(idx)] = self.nodes[idx]
        pvec = np.asarray(pvec, dtype=float)
        dp = np.zeros(len(pvec)) if direction is None else np.asarray(direction, dtype=float)
        h, dh = f(s[None, :], pvec, dp)
        return np.asarray(h).ravel()[:len(idx)], np.asarray(dh).ravel()[:len(idx)]

    # ---------------------------------------------------------------- positions
    def positions(self, x: np.ndarray, zeta: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        u = self.layout.split(x)
        return u.rt.copy(), self.layout.deformed_z(self.nodes, x, self.z_end) + zeta

    def cell_terms(self, x: np.ndarray):
        """Per cell l: a_l = h_l fs_l sin(pm_l) (zt_i = z_end - sum_{l >= i} a_l), its
        gradient in the cell's (psit_l, psit_l+1, fs_l) and its Hessian there."""
        u = self.layout.split(x)
        h = self.hcell
        pm = 0.5 * (u.psit[1:] + u.psit[:-1])
        s, c = np.sin(pm), np.cos(pm)
        grad = np.stack([0.5 * h * u.fs * c, 0.5 * h * u.fs * c, h * s])
        hpp = -0.25 * h * u.fs * s
        hpf = 0.5 * h * c
        hess = np.zeros((3, 3, self.n))
        hess[0, 0] = hess[0, 1] = hess[1, 0] = hess[1, 1] = hpp
        hess[0, 2] = hess[2, 0] = hess[1, 2] = hess[2, 1] = hpf
        return grad, hess

    def cell_coefficients(self, x: np.ndarray):
        """:meth:`cell_terms` with the Hessian by its two distinct entries: the gradient
        (3, n), d2a/dpsit2 (every (psit, psit) entry) and d2a/dpsit dfs (the (fs, fs)
        entry is zero)."""
        u = self.layout.split(x)
        h = self.hcell
        pm = 0.5 * (u.psit[1:] + u.psit[:-1])
        s, c = np.sin(pm), np.cos(pm)
        grad = np.stack([0.5 * h * u.fs * c, 0.5 * h * u.fs * c, h * s])
        return grad, -0.25 * h * u.fs * s, 0.5 * h * c

    def arclength(self, rt: np.ndarray, zt: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(rt), np.diff(zt)))])

    # ---------------------------------------------------------------- gaps
    def gap_values(self, gaps, rt, zt, h) -> np.ndarray:
        """The gaps' values at positions (rt, zt) and node thicknesses h.  A self gap is
        measured to its segment (the foot of the node clamped to the segment's ends, the
        distance signed by the side), which is the active constraint's value while the
        node's projection lies on the segment and no smaller than the truth beyond."""
        if not gaps:
            return np.zeros(0)
        out = np.empty(len(gaps))
        for kind in GAP_POINTS:
            idx = [a for a, g in enumerate(gaps) if g.kind == kind]
            if not idx:
                continue
            if kind == "self":
                gs = [gaps[a] for a in idx]
                i = np.array([g.node for g in gs])
                j = np.array([g.segment for g in gs])
                side = np.array([g.side for g in gs])
                X = np.column_stack([rt[i], zt[i]])
                A = np.column_stack([rt[j], zt[j]])
                t = np.column_stack([rt[j + 1], zt[j + 1]]) - A
                u = np.clip(np.einsum("ij,ij->i", X - A, t) / np.einsum("ij,ij->i", t, t), 0, 1)
                foot = A + u[:, None] * t
                dist = np.hypot(*(X - foot).T)
                sgn = np.sign(side * ((X - A)[:, 1] * t[:, 0] - (X - A)[:, 0] * t[:, 1]))
                hs = np.maximum(h[j], h[j + 1])
                out[idx] = np.where(sgn == 0, 1.0, sgn) * dist - 0.5 * (h[i] + hs)
            else:
                out[idx] = self.line_gaps([gaps[a] for a in idx], rt, zt, h)
        return out

    def line_gaps(self, gaps, rt, zt, h) -> np.ndarray:
        """The gaps as the equations measure them (a self gap to its segment's line,
        beyond the segment's ends too)."""
        out = np.empty(len(gaps))
        for kind in GAP_POINTS:
            idx = [a for a, g in enumerate(gaps) if g.kind == kind]
            if idx:
                out[idx] = np.ravel(self.evaluate_kind(kind, [gaps[a] for a in idx], rt, zt, h)[0])
        return out

    def evaluate_kind(self, kind: str, gaps, rt, zt, h, outputs: int = 1):
        """The first ``outputs`` outputs of :func:`gap_functions` for gaps of one kind,
        stacked (one column per gap)."""
        pts = np.array([g.points for g in gaps])
        P = np.empty((2 * pts.shape[1], len(gaps)))
        P[0::2] = rt[pts].T
        P[1::2] = zt[pts].T
        H = h[pts].T
        res = self.kind_function(kind, len(gaps))(P, H, self.gap_parameters(kind, gaps))
        return [np.asarray(r) for r in res[:outputs]]

    def gap_parameters(self, kind: str, gaps) -> np.ndarray:
        """The ``par`` input (2 x count) of :func:`gap_functions` for gaps of one kind."""
        par = np.zeros((2, len(gaps)))
        if kind == "self":
            par[0] = [g.side for g in gaps]
        elif kind == "wall":
            par[0], par[1] = self.spec.wall, self.spec.wall_centre
        return par

    @staticmethod
    def kind_function(kind: str, count: int):
        """The gap function of ``kind`` mapped over ``count`` gaps (inputs: the points'
        coordinates (2 npt x count, r and z of each point in turn), their thicknesses
        (npt x count) and :meth:`gap_parameters`; the outputs of :func:`gap_functions`,
        one column per gap)."""
        return _mapped(kind, count)

    def candidates(self, rt, zt, h, previous=()) -> list[Gap]:
        """The gaps below ``spec.margin`` times the local thickness at (rt, zt): a
        search over every node (axis, wall: not at a pole) and every pair far apart along
        the sheet (self); a self pair keeps the side of ``previous`` for the same node and
        segment (the side it came from), else the side it is on.  The last search is
        kept: a trace asks again at the same point."""
        rt, zt, h = (np.asarray(a, dtype=float) for a in (rt, zt, h))
        key = (rt.tobytes(), zt.tobytes(), h.tobytes(),
               tuple((g.node, g.segment, g.side) for g in previous if g.kind == "self"))
        if self._last_search is not None and self._last_search[0] == key:
            return list(self._last_search[1])
        out = self._candidates(rt, zt, h, previous)
        self._last_search = (key, tuple(out))
        return out

    def _candidates(self, rt, zt, h, previous) -> list[Gap]:
        spec = self.spec
        out: list[Gap] = []
        A = self.arclength(rt, zt)
        n1 = len(rt)
        if spec.axis:
            keep = np.ones(n1, dtype=bool)
            if self.poles[0]:
                keep &= A > np.pi * h
            if self.poles[1]:
                keep &= A < A[-1] - np.pi * h
            gap = rt - 0.5 * h
            out += [Gap("axis", int(i)) for i in np.flatnonzero(keep & (gap < spec.margin * h))]
        if spec.wall is not None:  # (not at a pole: the node on the axis next to its
            # neighbour makes nearly the same condition, and the forces indeterminate)
            gap = spec.wall - np.hypot(rt, zt - spec.wall_centre) - 0.5 * h
            off = np.ones(n1, dtype=bool)
            off[0] &= not self.poles[0]
            off[-1] &= not self.poles[1]
            out += [Gap("wall", int(i)) for i in np.flatnonzero(off & (gap < spec.margin * h))]
        if spec.self_contact:
            out += self._self_candidates(rt, zt, h, A, previous)
        return out

    def _self_candidates(self, rt, zt, h, A, previous, per_node: int = 3) -> list[Gap]:
        """Node i against the part of the midline after it that is far apart along the
        sheet, by the region its nearest points lie in: a segment onto which it
        projects (its signed distance to the segment's line), or a vertex beyond both
        of that vertex's segments (its distance to the vertex); the ``per_node``
        nearest of those, where their gap is below the margin.

        The pairs are found by a spatial search (:class:`scipy.spatial.cKDTree`): a
        gap below the margin has its node within ``r`` of the vertex or of an end of
        the segment, ``r`` the largest such gap's distance plus half the longest
        segment, so only the pairs of nodes within ``r`` are measured (with the same
        measures, and the same result, as a search over all pairs)."""
        spec = self.spec
        X = np.column_stack([rt, zt])
        n = len(rt) - 1
        if n < 1:
            return []
        t = X[1:] - X[:-1]
        L2 = np.einsum("ij,ij->i", t, t)
        reach = float(np.max(spec.margin * h + 0.5 * h) + 0.5 * np.max(h))
        r = (reach + 0.5 * float(np.sqrt(np.max(L2)))) * (1 + 1e-9) + 1e-300
        # only pairs far apart along the sheet can pass (a segment's middle lies within
        # half the longest segment of its ends)
        thr = (np.pi * float(np.min(h)) - float(np.sqrt(np.max(L2)))) * (1 - 1e-9)
        pairs = self._far_pairs(X, A, r, thr)  # i < j
        pi, pj = pairs[:, 0], pairs[:, 1]
        if not len(pi):
            return []
        # segments j - 1 and j of each pair (those after i), and vertices j
        si = np.concatenate([pi, pi])
        sj = np.concatenate([pj - 1, pj])
        keep = (sj > si) & (sj < n)
        seg = unique_sorted(si[keep].astype(np.int64) * n + sj[keep])  # (np.unique's, faster)
        si, sj = seg // n, seg % n
        return _self_from_pairs(spec, X, h, A, previous, per_node, si, sj, pi, pj)

    def _far_pairs(self, X, A, r, thr) -> np.ndarray:
        """The pairs i < j (one per row) of nodes within ``r`` of each other whose
        arclengths differ by more than ``thr`` (a pair at ``r`` to rounding either way:
        the measures decide).  They are taken from the pairs of an earlier, wider search
        (within R0 = 5/4 of its r, arclengths apart by more than T0 = its thr - r/4),
        kept while every pair that qualifies now is among them: the nodes have moved by
        at most delta, their arclengths by at most alpha, with r + 2 delta <= R0 and
        thr - 2 alpha >= T0; else a new search (:class:`scipy.spatial.cKDTree`) is made
        and kept.  A trace's points are close enough that most searches are reused."""
        kept = self._pairs
        if kept is not None:
            X0, A0, R0, T0, cand = kept
            ok = X0.shape == X.shape
            if ok:
                dX = X - X0
                delta = float(np.sqrt(np.max(np.einsum("ij,ij->i", dX, dX))))
                alpha = float(np.max(np.abs(A - A0)))
                ok = r + 2 * delta <= R0 * (1 - 1e-12) and thr - 2 * alpha >= T0 + 1e-12 * r
            if not ok:
                kept = None
        if kept is None:
            R0, T0 = 1.25 * r, thr - 0.25 * r
            cand = cKDTree(X).query_pairs(R0, output_type="ndarray")
            cand = cand[np.abs(A[cand[:, 0]] - A[cand[:, 1]]) > T0]
            self._pairs = (X.copy(), np.array(A, dtype=float), R0, T0, cand)
        d = X[cand[:, 0]] - X[cand[:, 1]]
        near = (np.einsum("ij,ij->i", d, d) <= r * r) & (np.abs(A[cand[:, 0]] - A[cand[:, 1]]) > thr)
        return cand[near]


def _self_from_pairs(spec, X, h, A, previous, per_node, si, sj, vi, vj) -> list[Gap]:
    """The self candidates among node-segment pairs (si, sj) and node-vertex pairs (vi,
    vj), by the measures of :meth:`ContactGeometry._self_candidates`."""
    n = len(X) - 1
    a = X[:-1]
    t = X[1:] - a
    L2 = np.einsum("ij,ij->i", t, t)
    Am = 0.5 * (A[1:] + A[:-1])
    hs = np.maximum(h[:-1], h[1:])
    sides = {(g.node, g.segment): g.side for g in previous if g.kind == "self"}
    fast = self_candidates(X, h, A, spec.margin, per_node, si, sj, vi, vj)  # (compiled)
    if fast is not None:
        return [Gap("self", i, j, sides.get((i, j), float(np.sign(c)) or 1.0)) if kind
                else Gap("node", i, j) for i, j, kind, c in zip(*(a.tolist() for a in fast))]

    def measure(i, j):  # (u, cross) of nodes i against segments j
        d = X[i] - a[j]
        u = np.einsum("ij,ij->i", d, t[j]) / L2[j]
        cross = (d[:, 1] * t[j, 0] - d[:, 0] * t[j, 1]) / np.sqrt(L2)[j]
        return u, cross

    u, cross = measure(si, sj)
    gap_s = np.abs(cross) - 0.5 * (h[si] + hs[sj])
    far_s = np.abs(A[si] - Am[sj]) > np.pi * np.maximum(h[si], hs[sj])
    ok_s = far_s & (sj > si) & (u >= 0) & (u <= 1) & (gap_s < spec.margin * h[si])
    # vertices: beyond the segment before (u > 1) and before the segment after (u < 0)
    before = np.ones(len(vi), dtype=bool)
    m = vj > 0
    before[m] = measure(vi[m], vj[m] - 1)[0] > 1
    after_ = np.ones(len(vi), dtype=bool)
    m = vj < n
    after_[m] = measure(vi[m], vj[m])[0] < 0
    dist_v = np.hypot(X[vi, 0] - X[vj, 0], X[vi, 1] - X[vj, 1])
    gap_v = dist_v - 0.5 * (h[vi] + h[vj])
    far_v = np.abs(A[vi] - A[vj]) > np.pi * np.maximum(h[vi], h[vj])
    ok_v = far_v & (vj > vi) & before & after_ & (gap_v < spec.margin * h[vi])
    by_node: dict[int, list] = {}
    for k in np.flatnonzero(ok_s):
        by_node.setdefault(int(si[k]), []).append((gap_s[k], "self", int(sj[k]), float(cross[k])))
    for k in np.flatnonzero(ok_v):
        by_node.setdefault(int(vi[k]), []).append((gap_v[k], "node", int(vj[k]), 0.0))
    out = []
    for i in sorted(by_node):
        for _, kind, j, c in sorted(by_node[i], key=lambda q: q[:3])[:per_node]:
            if kind == "self":
                side = sides.get((i, j), float(np.sign(c)) or 1.0)
                out.append(Gap("self", i, j, side))
            else:
                out.append(Gap("node", i, j))
    return out


_LOCAL = threading.local()  # the buffered maps, per thread (their buffers are shared)


def _mapped(kind: str, count: int) -> BufferedFunction:
    """The gap function of ``kind`` mapped over ``count`` gaps, called through buffers."""
    maps = getattr(_LOCAL, "maps", None)
    if maps is None:
        maps = _LOCAL.maps = {}
    f = maps.get((kind, count))
    if f is None:
        if len(maps) >= 256:
            maps.pop(next(iter(maps)))
        f = maps[(kind, count)] = BufferedFunction(gap_functions(kind).map(count))
    return f
