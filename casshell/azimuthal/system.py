"""The discretised second variation about an axisymmetric shape (the mode system).

Discretisation in s: the displacements at the nodes of the equilibrium's mesh; X_s and
X_ss by the three-point differences of the (non-uniform) mesh, the density at the
interior nodes and the trapezoidal rule (the poles carry no area).  The Hessian of the
density in each node's jet is computed once per state, for every m
(:mod:`casshell.azimuthal.density`), and contracted with the mode's trigonometric
pattern in closed form.  The equilibrium is first solved again on this discretisation
(Newton on the axisymmetric energy from the given shape), so that rigid rotations are
exact zero modes.  Regularity at a pole: m = 0, u = v = 0 (w free); m = 1, w = 0 and
v = -u (a uniform transverse displacement); m >= 2, u = v = w = 0.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.sparse as sps

from ..discrete.mesh import MeshSpec, make_mesh
from ..errors import SolverError
from ..problem.models import get_model
from .density import AXISYMMETRIC, JET, axisymmetric, form, jet_maps, node

__all__ = ["ModeSystem", "rigid_motions", "system_of", "SHAPE_LIMIT", "MOVE_LIMIT"]


def _second_difference(s: np.ndarray) -> np.ndarray:
    """Three-point second-derivative weights at the interior nodes of a non-uniform
    mesh."""
    h1 = s[1:-1] - s[:-2]
    h2 = s[2:] - s[1:-1]
    return np.stack([2 / (h1 * (h1 + h2)), -2 / (h1 * h2), 2 / (h2 * (h1 + h2))], 1)


_SCATTERS: dict = {}  # (N, m) -> ModeSystem._scatter (the few most recent)
_REDUCTIONS: dict = {}  # (N, m) -> ModeSystem.reduction


class ModeSystem:
    """The discretised second variation about an axisymmetric shape (module docstring):
    nodes ``s``, undeformed radius ``r0``, intrinsic geometry per node ``intr``
    (f0s, f0phi, k0s, k0phi), thickness ``t``, deformed (r, z) in ``base``; ``model``
    the energy model (its general density, :mod:`casshell.azimuthal.density`)."""

    def __init__(self, s, r0, intr, t, base_r, base_z, model="classical"):
        self.s = np.asarray(s, float)
        self.r0 = np.asarray(r0, float)
        self.intr = np.asarray(intr, float)
        self.t = float(t)
        self.r = np.asarray(base_r, float).copy()
        self.z = np.asarray(base_z, float).copy()
        self.N = len(self.s)
        self.model = get_model(model)
        self.c2 = _second_difference(self.s)
        self.sk = np.stack([self.s[:-2], self.s[1:-1], self.s[2:]], 1)  # stencil arclengths
        w = np.zeros(self.N)
        w[1:-1] = 0.5 * (self.s[2:] - self.s[:-2])
        self.quad = w * self.r0  # area weights / (2 pi or pi): the poles carry none
        i = np.arange(1, self.N - 1)
        self._idx = 3 * (i[:, None] - 1) + np.arange(9)[None, :]  # (N-2, 9): stencil dofs
        self._rows = np.repeat(self._idx, 9, axis=1).ravel()
        self._cols = np.tile(self._idx, (1, 9)).ravel()
        self._jet_key = None  # the state the cached jet Hessians belong to
        self._jet_cache = None
        self._forms: dict = {}  # the form function mapped over nodes x phi samples
        self._masses: dict = {}  # m -> the reduced mass diagonal

    # ------------------------------------------------------------ the node jets
    def _fixed_args(self) -> list:
        i = np.arange(1, self.N - 1)
        return [self.sk.T, self.c2.T, self.intr[i].T, self.r0[i][None, :],
                np.full((1, self.N - 2), self.t)]

    def base_jet(self) -> np.ndarray:
        """The jets of the interior nodes about the axisymmetric shape, (JET, N-2):
        R = r and Z = z at the nodes i-1, i, i+1, no V and no phi-derivatives."""
        i = np.arange(1, self.N - 1)
        J = np.zeros((JET, self.N - 2))
        for k in range(3):
            J[9 * k], J[9 * k + 2] = self.r[i - 1 + k], self.z[i - 1 + k]
        return J

    def jets(self):
        """(e, g, G, Gp) at every interior node: the density, its gradient (JET, N-2) and
        its Hessian (N-2, JET, JET) in the jet, and that Hessian by amplitude and
        derivative order (N-2, 81, 9) (amplitude pairs, derivative-order pairs),
        evaluated once per state (shape, intrinsic geometry and thickness) for every
        m."""
        key = (self.r.tobytes(), self.z.tobytes(), self.intr.tobytes(), self.t)
        if key != self._jet_key:
            e, g, H = node(self.model, self.N - 2)(self.base_jet(), *self._fixed_args())
            # (the mapped Hessians come side by side, JET x JET (N-2))
            G = np.asarray(H).reshape(JET, self.N - 2, JET).transpose(1, 0, 2)
            # G[n, j(a, d), j(b, e)] as Gp[n, (a, b), (d, e)]: amplitude a = 3 k + c of
            # node k and component c, its phi-derivative d, jet entry j(a, d) = 9 k + 3 d + c
            Gp = G.reshape(-1, 3, 3, 3, 3, 3, 3).transpose(0, 1, 3, 4, 6, 2, 5)
            self._jet_cache = (np.asarray(e).ravel(), np.asarray(g), G,
                               np.ascontiguousarray(Gp).reshape(-1, 81, 9))
            self._jet_key = key
        return self._jet_cache

    def _local(self, m: int):
        """The local energies, gradients (9, N-2) and Hessians (N-2, 9, 9) at every
        interior node for mode m, integrated over phi (in closed form, :func:`jet_maps`)."""
        e, g, _, Gp = self.jets()
        C, S, wphi = jet_maps(m)
        # C^T G C + S^T G S: each amplitude enters one jet entry per derivative order
        a = np.arange(9)
        j = 9 * (a // 3)[:, None] + 3 * np.arange(3)[None, :] + (a % 3)[:, None]  # j(a, d)
        Cp, Sp = C[j, a[:, None]], S[j, a[:, None]]  # (9, 3)
        W = np.einsum("ad,be->abde", Cp, Cp) + np.einsum("ad,be->abde", Sp, Sp)
        H = np.einsum("nkl,kl->nk", Gp, W.reshape(81, 9)).reshape(-1, 9, 9)
        if m > 0:
            gq = np.zeros((9, self.N - 2))  # (the first variation integrates to zero)
        else:
            gq = C.T @ g
        return e * 2 * math.pi, gq * wphi, H * wphi

    def form(self, m: int, q: np.ndarray) -> float:
        """q^T H q for 3N amplitudes q in mode m, node by node by forward-over-forward
        differentiation of the density in the jet (:func:`density.form_function`) at the
        2m + 1 values of phi that integrate it exactly (the trapezoidal rule: the second
        variation is a trigonometric polynomial of degree 2m in phi)."""
        nphi = 2 * m + 1
        n = self.N - 2
        if nphi not in self._forms:
            self._forms[nphi] = form(self.model, n * nphi)
        q = np.asarray(q, float)
        dq = q[self._idx.T]  # (9, N-2): each stencil's amplitudes
        C, S, _ = jet_maps(m)
        phi = 2 * math.pi * np.arange(nphi) / nphi
        c, s = (np.ones(nphi), np.zeros(nphi)) if m == 0 else (np.cos(m * phi), np.sin(m * phi))
        dJ = ((C @ dq)[:, None, :] * c[None, :, None]
              + (S @ dq)[:, None, :] * s[None, :, None]).reshape(JET, -1)
        rep = [np.tile(a, (1, nphi)) if a.shape[1] == n else a
               for a in [self.base_jet()] + self._fixed_args()]
        total = np.asarray(self._forms[nphi](dJ, *rep)).reshape(nphi, n).sum(0)
        return float(np.sum(total * self.quad[1:-1]) * 2 * math.pi / nphi)

    def energy(self) -> float:
        e = self.jets()[0] * 2 * math.pi
        return float(np.sum(e * self.quad[1:-1]))

    def _axisymmetric(self, rows=None, cols=None):
        """(H, g): the Hessian and gradient of the energy in the 3N amplitudes of mode 0
        restricted to u and w (the v rows and columns zero), from the node function of
        the jet's R and Z alone (:func:`density.axisymmetric_function`); with index
        arrays ``rows`` and ``cols``, H[rows][:, cols] (CSC) instead."""
        y = self.base_jet()[AXISYMMETRIC]
        _, g, H = axisymmetric(self.model, self.N - 2)(y, *self._fixed_args())
        w = 2 * math.pi * self.quad[1:-1]
        idx = self._idx[:, [0, 2, 3, 5, 6, 8]]  # (N-2, 6): u, w of the three nodes
        Hl = np.asarray(H).reshape(6, self.N - 2, 6).transpose(1, 0, 2) * w[:, None, None]
        gg = np.zeros(3 * self.N)
        np.add.at(gg, idx.ravel(), (np.asarray(g) * w[None, :]).T.ravel())
        I, J = np.repeat(idx, 6, axis=1).ravel(), np.tile(idx, (1, 6)).ravel()
        if rows is None:
            return sps.csr_matrix((Hl.ravel(), (I, J)), shape=(3 * self.N,) * 2), gg
        rmap, cmap = np.full(3 * self.N, -1), np.full(3 * self.N, -1)
        rmap[rows], cmap[cols] = np.arange(len(rows)), np.arange(len(cols))
        r, c = rmap[I], cmap[J]
        ok = (r >= 0) & (c >= 0)
        return sps.csc_matrix((Hl.ravel()[ok], (r[ok], c[ok])), shape=(len(rows), len(cols))), gg

    def pencil(self, m: int):
        """(Hr, mr, local): mode m's Hessian on the free amplitudes (the pole conditions
        of :meth:`reduction` eliminated; CSC, symmetric), the diagonal of its L2 mass
        there (:meth:`mass` reduced) and the weighted local Hessians (N-2, 9, 9) it is
        assembled from (those of :meth:`assemble`)."""
        _, _, H = self._local(m)
        Hl = 0.5 * (H + H.transpose(0, 2, 1)) * self.quad[1:-1][:, None, None]
        key = (self.N, m)
        if key not in _SCATTERS:
            if len(_SCATTERS) >= 64:
                _SCATTERS.pop(next(iter(_SCATTERS)))
            _SCATTERS[key] = self._scatter(m)
        if m not in self._masses:
            _, _, _, nf, col, coef = _SCATTERS[key]
            has = col >= 0
            self._masses[m] = np.bincount(col[has], coef[has] ** 2 * self.mass(m)[has],
                                          minlength=nf)
        P, indices, indptr, nf, _, _ = _SCATTERS[key]
        mr = self._masses[m]
        Hr = sps.csc_matrix((P @ Hl.ravel(), indices, indptr), shape=(nf, nf))
        return Hr, mr, Hl

    def _scatter(self, m: int):
        """(P, indices, indptr, nf, col, coef): the reduced Hessian's CSC pattern and the
        matrix P taking the local Hessians' entries to its nonzeros; the free amplitude
        ``col`` each amplitude enters (-1: none) with its coefficient ``coef``.  It
        depends on N and m only."""
        T = self.reduction(m).tocsr()
        nf = T.shape[1]
        has = np.diff(T.indptr) > 0  # (each amplitude enters at most one free one)
        col = np.full(3 * self.N, -1)
        coef = np.zeros(3 * self.N)
        col[has], coef[has] = T.indices[T.indptr[:-1][has]], T.data[T.indptr[:-1][has]]
        rr, cc = col[self._rows], col[self._cols]
        ok = (rr >= 0) & (cc >= 0)
        key = cc[ok].astype(np.int64) * nf + rr[ok]
        uniq, inv = np.unique(key, return_inverse=True)
        P = sps.csr_matrix(((coef[self._rows] * coef[self._cols])[ok],
                            (inv, np.flatnonzero(ok))), shape=(len(uniq), len(self._rows)))
        indptr = np.concatenate([[0], np.cumsum(np.bincount(uniq // nf, minlength=nf))])
        return P, (uniq % nf).astype(np.int32), indptr.astype(np.int32), nf, col, coef

    def assemble(self, m: int):
        """(H, g): the Hessian and gradient of the energy in the 3N nodal amplitudes
        (u, v, w per node) for mode m."""
        _, g, H = self._local(m)
        N = self.N
        wq = self.quad[1:-1]
        Hs = sps.csr_matrix(((H * wq[:, None, None]).ravel(), (self._rows, self._cols)),
                            shape=(3 * N, 3 * N))
        gg = np.zeros(3 * N)
        np.add.at(gg, self._idx.ravel(), (g * wq[None, :]).T.ravel())
        return Hs, gg

    def mass(self, m: int) -> np.ndarray:
        """The L2 mass of the amplitudes (u, v, w) per node: r ds (trapezoidal; at a pole
        the half cell's integral of r = s, h^2/8) times the integral of the pattern
        squared over phi (2 pi for m = 0, pi else)."""
        wt = self.quad.copy()
        wt[0] = 0.125 * (self.s[1] - self.s[0]) ** 2
        wt[-1] = 0.125 * (self.s[-1] - self.s[-2]) ** 2
        return np.repeat(wt, 3) * (2 * math.pi if m == 0 else math.pi)

    def reduction(self, m: int) -> sps.csr_matrix:
        """T with q = T q_free: the pole conditions of mode m."""
        key = (self.N, m)  # (it depends on N and m only)
        if key not in _REDUCTIONS:
            if len(_REDUCTIONS) >= 64:
                _REDUCTIONS.pop(next(iter(_REDUCTIONS)))
            _REDUCTIONS[key] = self._reduction_matrix(m)
        return _REDUCTIONS[key]

    def _reduction_matrix(self, m: int) -> sps.csr_matrix:
        N = self.N
        rows, cols, vals = [], [], []
        c = 0
        for i in range(N):
            pole = i in (0, N - 1)
            if not pole:
                rows += [3 * i, 3 * i + 1, 3 * i + 2]
                cols += [c, c + 1, c + 2]
                vals += [1.0, 1.0, 1.0]
                c += 3
            elif m == 0:
                rows, cols, vals = rows + [3 * i + 2], cols + [c], vals + [1.0]
                c += 1
            elif m == 1:
                rows, cols, vals = rows + [3 * i, 3 * i + 1], cols + [c, c], vals + [1.0, -1.0]
                c += 1
        return sps.csr_matrix((vals, (rows, cols)), shape=(3 * N, c))

    def equilibrate(self, tol: float = 1e-12, max_iter: int = 30, intrinsic_at=None,
                    value: float | None = None) -> float | None:
        """Newton on the axisymmetric energy of this discretisation (u, w of m = 0) from
        the current shape, the last node's axial position held (d's convention).  At the
        current intrinsic geometry; or, with ``intrinsic_at(mu) -> (intr, t)`` and the
        current parameter ``value``, at the current d = z of the first node with the
        parameter free (near a fold the discretisation's equilibrium at the same
        parameter may not exist).  Returns the parameter value (None at fixed
        intrinsic geometry); raises RuntimeError if Newton does not converge."""
        import scipy.sparse.linalg as spla

        N = self.N
        free_d = intrinsic_at is not None
        keep = [3 * i for i in range(1, N - 1)] + [3 * i + 2 for i in range(1 if free_d else 0, N - 1)]
        rows = [3 * i for i in range(1, N - 1)] + [3 * i + 2 for i in range(0, N - 1)]
        keep, rows = np.array(sorted(keep)), np.array(sorted(rows))
        mu = value
        last = math.inf
        for it in range(1, max_iter + 1):
            A, g = self._axisymmetric(rows, keep)
            if free_d:  # the parameter's column: dg/dmu by central differences
                eps = 1e-6 * max(1.0, abs(mu))
                base = (self.intr, self.t)
                self.intr, self.t = intrinsic_at(mu + eps)
                gp = self._axisymmetric()[1]
                self.intr, self.t = intrinsic_at(mu - eps)
                gm = self._axisymmetric()[1]
                self.intr, self.t = base
                A = sps.hstack([A, sps.csc_matrix(((gp - gm)[rows] / (2 * eps))[:, None])]).tocsc()
            with warnings.catch_warnings():
                warnings.simplefilter("error", spla.MatrixRankWarning)
                try:
                    sol = spla.spsolve(A, -g[rows])
                except spla.MatrixRankWarning:
                    raise RuntimeError("singular Newton matrix") from None
            if not np.all(np.isfinite(sol)):
                raise RuntimeError("non-finite Newton step")
            dq = np.zeros(3 * N)
            dq[keep] = sol[:len(keep)]
            self.r += dq[0::3]
            self.z += dq[2::3]
            step = float(np.max(np.abs(sol)))
            if free_d:
                mu += float(sol[-1])
                self.intr, self.t = intrinsic_at(mu)
            if step < tol or (step < 1e-8 and it > 1 and step > 0.3 * last):  # at rounding
                return mu
            if step > 1.0 or (it >= 3 and step > 4 * last):  # (lengths are O(1))
                raise RuntimeError(f"Newton diverges (step {step:.2g} at iteration {it})")
            last = step
        raise RuntimeError(f"the axisymmetric equilibrium did not converge in {max_iter} iterations")


def rigid_motions(ms: ModeSystem, m: int) -> dict[str, np.ndarray]:
    """The rigid motions in mode m as 3N amplitudes: m = 0, the translation along the
    axis (w = 1) and the rotation about it (v = r); m = 1, the translation across it
    (u = 1, v = -1) and the tilt (u = z, v = -z, w = -r)."""
    N = ms.N
    out = {}
    if m == 0:
        q = np.zeros(3 * N)
        q[2::3] = 1.0
        out["axial translation"] = q
        q = np.zeros(3 * N)
        q[1::3] = ms.r
        out["rotation about the axis"] = q
    elif m == 1:
        q = np.zeros(3 * N)
        q[0::3], q[1::3] = 1.0, -1.0
        out["transverse translation"] = q
        q = np.zeros(3 * N)
        q[0::3], q[1::3], q[2::3] = ms.z, -ms.z, -ms.r
        out["tilt"] = q
    return out




SHAPE_LIMIT = 0.02  # the largest nodal change of (r, z) a solve at the same parameters may
#                    make from the interpolated shape (more: another equilibrium)
MOVE_LIMIT = 5e-3  # the largest change of the parameter (times max(1, |value|)) that a
#                   solve at fixed d may make: beside a fold the discretisations' folds
#                   differ by O(h^2); more means another equilibrium, not this one


def system_of(scene, params: dict, s_solution, rt, zt, n: int | None = None,
              param: str | None = None, derived=(),
              model: str = "classical") -> tuple[ModeSystem, float | None]:
    """The mode system about an axisymmetric equilibrium (nodes ``s_solution``, deformed
    ``rt``, ``zt``) of ``scene`` at ``params``: on the scene's mesh of n intervals
    (default as many as the solution's) adapted to its steps but not graded at the
    poles (tiny pole cells would carry the mass matrix's conditioning into the
    spectrum), the shape interpolated by cubic splines and solved again there: at the
    same parameters (the shape may move by :data:`SHAPE_LIMIT`), or, if that fails and
    ``param`` is given, at the same d with
    ``param`` free (beside a fold; the parameter may move by :data:`MOVE_LIMIT`), on n
    and then on 2n intervals.  Returns the system and the value of ``param`` it was
    solved at (None: the given parameters); raises SolverError if none of these
    converges."""
    from scipy.interpolate import CubicSpline


    n = len(s_solution) - 1 if n is None else int(n)
    tried = []
    for nn in (n, 2 * n):
        s = make_mesh(scene, params, nn, MeshSpec(pole_grading=1))
        r0 = np.abs(np.asarray(scene.midline(s)[0], dtype=float).ravel())

        def intrinsic(p, s=s):
            return np.stack([np.asarray(v, dtype=float).ravel() * np.ones_like(s)
                             for v in scene.intrinsic(s, p)], 1)

        def fresh(s=s, r0=r0, intrinsic=intrinsic):
            ms = ModeSystem(s, r0, intrinsic(params), params["t"], CubicSpline(s_solution, rt)(s),
                            CubicSpline(s_solution, zt)(s), model)
            ms.r[0] = ms.r[-1] = 0.0
            return ms

        ms = fresh()
        start = (ms.r.copy(), ms.z.copy())
        try:
            ms.equilibrate()
            moved = max(float(np.max(np.abs(ms.r - start[0]))), float(np.max(np.abs(ms.z - start[1]))))
            if moved <= SHAPE_LIMIT:
                return ms, None
            tried.append(f"n = {nn} at fixed {param or 'parameters'}: the shape moved by "
                         f"{moved:.2g}, another equilibrium")
        except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:
            tried.append(f"n = {nn} at fixed {param or 'parameters'}: {exc}")
        if param is None:
            continue
        path = scene.path(params, param, derived)
        ms = fresh()
        try:
            def at(v, intrinsic=intrinsic):
                q = path.values(v)
                return intrinsic(q), q["t"]

            mu = ms.equilibrate(intrinsic_at=at, value=params[param])
        except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:
            tried.append(f"n = {nn} at fixed d: {exc}")
            continue
        if abs(mu - params[param]) > MOVE_LIMIT * max(1.0, abs(params[param])):
            tried.append(f"n = {nn} at fixed d: {param} moved from {params[param]:.6g} to "
                         f"{mu:.6g}, another equilibrium")
            continue
        ms.intr, ms.t = intrinsic(path.values(mu)), path.values(mu)["t"]
        return ms, mu
    raise SolverError("the modes' discretisation has no equilibrium beside this one (near a "
                      "fold or the constriction limit, its equilibrium need not exist at "
                      "the same parameters): " + "; ".join(tried))


