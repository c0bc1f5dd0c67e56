"""The KKT equations with contact: a :class:`ContactSystem` for the continuation core.

For an active set of gaps (:mod:`casshell.discrete.contact`) the equilibrium solves

    min  c E(x)   subject to   g(x) = 0 (compatibility),   gamma_a(X) = 0 (a active),

with the points' coordinates ``X`` as auxiliary unknowns tied to the midline by
``X = p(x) + u zeta`` (rt at a node is an unknown; zt is the sum of the cell terms
after it; ``zeta`` the translation along the axis, an unknown only while a wall is
touched).  With multipliers ``lam`` (compatibility), ``pi`` (the coordinates) and
``nu`` (the gaps, the contact forces) the Lagrangian is

    L = c E + lam.g + pi.(p(x) + u zeta - X) - nu.gamma(X),

and the unknowns of Newton's method are ``(z, X, pi, nu, zeta)`` with the scene
parameter ``mu`` last.  Its Jacobian is sparse: the banded KKT matrix of the shell
(plus the cell terms of the curvature of zt weighted by pi) and a border of as many
rows as the contact has coordinates.  Solves eliminate the border with the banded
factorisation and a small dense Schur complement (:class:`ContactFactor`; the
coordinates' multipliers eliminated from it in closed form), whose inertia with the
banded one's gives the stability by Haynsworth's additivity.  The coordinates'
gradient is ``D = U Dl``: its local part ``Dl`` holds each cell once (zt of a point
only the cells up to the next point) and ``U`` sums the zt rows of the points after,
so that its products cost the cells, not the cells times the points; the
sparse matrix itself, for the continuation core's refinements and fallbacks, is
assembled from the parts only when asked for (:attr:`ContactPoint.J`).
The multipliers ``nu`` are the contact forces: a gap of positive ``nu`` pushes, and
``(2 pi t / c) nu`` is the force of the ring of that node (virtual work), so that the
pressure on the deformed midsurface is that over the node's share of its area
(:meth:`ContactSystem.pressure`).
"""
from __future__ import annotations

import copy
import math

import numpy as np
import scipy.sparse as sps

from ..discrete.contact import GAP_POINTS, ContactGeometry, node_areas, smoothed_pressure
from ..discrete.kkt import KKTPoint
from ..solvers.newton import Acceptance, STATIONARITY_TOL, accept, turning
from .contactfactor import (ContactFactor, LocalGradient, apply_parts, cell_gather,
                            jacobian_pattern, one_blas_thread, solve_many, up_transpose)
from .contactstructure import full_gradient, gradient_structure, units_of
from .core import bordered_matrix

__all__ = ["ContactSystem", "ContactPoint", "ContactFactor", "one_blas_thread", "solve_many"]


class ContactPoint(KKTPoint):
    """A :class:`KKTPoint` of a ContactSystem, with the parts its factorisation needs."""

    def __init__(self, F, J, Fmu, base: KKTPoint, hb: KKTPoint, Dl, S, Gp, gaps, units):
        super().__init__(F, J, Fmu, cells=base.cells, energies=base.energies)
        self.base, self.hb, self.Dl, self.S, self.Gp = base, hb, Dl, S, Gp
        self.gap_values = gaps
        self._units = units  # (the units, or a function making them on first use)
        self._system = None  # the ContactSystem evaluated (its J assembled on first use)
        self._Ddata, self._D_pattern, self._D = None, None, None

    @property
    def Ddata(self) -> np.ndarray:
        """The nonzeros of :attr:`D` (CSR order), made on first use."""
        self._Ddata = self._Ddata() if callable(self._Ddata) else self._Ddata
        return self._Ddata

    @property
    def D(self) -> sps.csr_matrix:
        """The coordinates' gradient (k x N), assembled on first use (the solves use
        its local part Dl: :func:`coordinate_products`)."""
        if self._D is None:
            ind, ptr, shape = self._D_pattern
            self._D = sps.csr_matrix((self.Ddata, ind, ptr), shape=shape)
        return self._D

    @property
    def units(self) -> np.ndarray:
        """Per free unknown of the shell: the unit of its entry of F in the relative
        stationarity measure (made on first use: the acceptance check asks for it at
        fewer points than are evaluated)."""
        if callable(self._units):
            self._units = self._units()
        return self._units

    @property
    def J(self) -> sps.csc_matrix:
        if self._J is None:
            self._J = self._system._jacobian(self)
        return self._J

    def apply_abs(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J v, |J| |v|) from the parts, J not assembled (the backward errors of the
        continuation core's solves: :func:`.contactfactor.apply_parts`)."""
        return apply_parts(self._system, self, v)


class ContactSystem:
    """The shell's KKT equations (``base``, a :class:`ShellSystem`) with the active gaps
    ``gaps`` as equality constraints (module docstring); ``zeta``: the translation
    along the axis (held at this value unless a wall gap is active)."""

    def __init__(self, base, geometry: ContactGeometry, gaps, zeta: float = 0.0,
                 smoothing: float | None = None, hard: dict | None = None):
        self.base, self.geometry = base, geometry
        self.gaps = list(gaps)
        self.smoothing = smoothing
        self.zeta = float(zeta)
        self.free_zeta = any(g.kind == "wall" for g in self.gaps)
        pts = sorted({p for g in self.gaps for p in g.points})
        self.pnodes = np.array(pts, dtype=int)
        self._where = {p: a for a, p in enumerate(pts)}
        K = base.kkt
        self.N, self.nf, self.m = K.z.N, base.nf, base.m
        self.k, self.mc, self.o = 2 * len(pts), len(self.gaps), int(self.free_zeta)
        N, k, mc, o = self.N, self.k, self.mc, self.o
        self.sP, self.sPi = slice(N, N + k), slice(N + k, N + 2 * k)
        self.sNu = slice(N + 2 * k, N + 2 * k + mc)
        self.sZ = slice(N + 2 * k + mc, N + 2 * k + mc + o)
        self.size = N + 2 * k + mc + o
        W = np.zeros(self.size + 1)
        W[:N] = base.W[:N]
        W[-1] = base.W[-1]
        if o:
            W[self.sZ] = 1.0 / self.nf
        self.W = W
        # Newton's step tests leave out the coordinates' and the gaps' multipliers: node
        # forces against a smooth wall or sheet have a spurious alternating mode that
        # the rounding leaves undetermined at about 1e-6 relative on fine meshes
        # (the residual, which the acceptance checks, is at rounding level)
        self.step_scale = np.ones(self.size + 1)
        self.step_scale[self.sPi] = 0.0
        self.step_scale[self.sNu] = 0.0
        self.uz = np.zeros(k)
        self.uz[1::2] = 1.0
        self._structure()
        self._jpattern = None  # the Jacobian's structure (jacobian_pattern), on first use
        self._h_memo = self._gap_memo = None  # the last thickness and gap kernels
        # the systems of the gaps in contact (n_negative), by those gaps: ``hard``, a
        # dict shared by the systems of one trace (their base and geometry the same)
        self._hard = {} if hard is None else hard
        self._coords = [np.array([[2 * self._where[p], 2 * self._where[p] + 1] for p in g.points]).ravel()
                        for g in self.gaps]
        self.by_kind = {kind: [a for a, g in enumerate(self.gaps) if g.kind == kind]
                        for kind in GAP_POINTS}
        # per kind: the gaps' indices, their coordinates' positions in P (one row per
        # gap), their points and the S entries their Hessians go to
        self._kinds = []
        for kind, idx in self.by_kind.items():
            if idx:
                C = np.array([self._coords[a] for a in idx], dtype=int)
                pts = np.array([self.gaps[a].points for a in idx], dtype=int)
                self._kinds.append((kind, np.array(idx, dtype=int), C, pts))
        self._hnode = np.array([g.node for g in self.gaps], dtype=int)
        # the nodes whose thickness the gaps read (their points, their nodes)
        self._nh = len(geometry.nodes)
        self._hidx = np.union1d(self.pnodes, self._hnode).astype(int)
        # per kind the gap functions' parameters; the flat positions in S (k x k) of the
        # kinds' Hessian entries and in P of their gradients' (bincount in the order
        # of the kinds' gaps and entries, the order np.add.at would sum them in)
        self._kind_par = [geometry.gap_parameters(kind, [self.gaps[a] for a in idx])
                          for kind, idx, _, _ in self._kinds]
        kk = max(self.k, 1)
        self._S_flat = np.concatenate(
            [(C[:, :, None] * kk + C[:, None, :]).ravel() for _, _, C, _ in self._kinds]
            or [np.zeros(0, int)])
        self._P_flat = np.concatenate([C.ravel() for _, _, C, _ in self._kinds]
                                      or [np.zeros(0, int)])

    # ------------------------------------------------------------ structure
    def _structure(self):
        """Where the coordinates' gradients go (:func:`.contactstructure.gradient_structure`:
        shared by the systems of the same points)."""
        vars(self).update(gradient_structure(self))

    # ------------------------------------------------------------ conversions
    def extend(self, w_base: np.ndarray, nu: np.ndarray | None = None,
               zeta: float | None = None) -> np.ndarray:
        """w of this system from a state of the base system (and contact forces)."""
        x = self.base.x_of_w(w_base)
        zeta = self.zeta if zeta is None else zeta
        rt, zt = self.geometry.positions(x, zeta)
        P = np.empty(self.k)
        P[0::2], P[1::2] = rt[self.pnodes], zt[self.pnodes]
        nu = np.zeros(self.mc) if nu is None else np.asarray(nu, dtype=float)
        w = np.zeros(self.size + 1)
        w[:self.N] = w_base[:-1]
        w[-1] = w_base[-1]
        w[self.sP] = P
        w[self.sNu] = nu
        if self.o:
            w[self.sZ] = zeta
        if self.mc:  # pi from the coordinates' stationarity: pi = -Gp^T nu
            h, _ = self.geometry.thickness(self.base.pvec(float(w[-1])))
            _, Gp, _ = self._gaps(P, h, None, 2)
            w[self.sPi] = -(Gp.T @ nu)
        return w

    def base_w(self, w: np.ndarray) -> np.ndarray:
        return np.concatenate((w[:self.N], w[-1:]))

    def zeta_of(self, w: np.ndarray) -> float:
        return float(w[self.sZ][0]) if self.o else self.zeta

    def x_of_w(self, w: np.ndarray) -> np.ndarray:
        return self.base.x_of_w(self.base_w(w))

    def nu_of(self, w: np.ndarray) -> np.ndarray:
        return w[self.sNu].copy()

    def positions(self, w: np.ndarray):
        return self.geometry.positions(self.x_of_w(w), self.zeta_of(w))

    # ------------------------------------------------------------ gaps
    def _gaps(self, P, h, dh, outputs):
        """Values (mc), gradients (mc x k) and (outputs >= 3) the weighted Hessian
        pieces of the active gaps at coordinates P: per kind the Hessians (m, 2 npt,
        2 npt), the derivatives of the values along dh (mc) and of the gradients
        (m, 2 npt)."""
        k, mc = self.k, self.mc
        G = np.zeros(mc)
        Gp = np.zeros((mc, k))
        dG = np.zeros(mc)
        pieces = []
        key = (P.tobytes(), h[self._hidx].tobytes())  # (the corrector's safeguard asks
        memo = self._gap_memo                          # first at the next iterate)
        outs = memo[1] if memo is not None and memo[0] == key else [
            self.geometry.kind_function(kind, len(idx))(P[C].T, h[pts].T, par)
            for (kind, idx, C, pts), par in zip(self._kinds, self._kind_par)]
        self._gap_memo = (key, outs)
        for (kind, idx, C, pts), out in zip(self._kinds, outs):
            # (the points' coordinates P[C], one row per gap: evaluate_kind's inputs)
            npt, m = GAP_POINTS[kind], len(idx)
            G[idx] = np.ravel(out[0])
            Gp[idx[:, None], C] = out[1].T
            if outputs >= 3:
                hess = out[2].reshape(2 * npt, m, 2 * npt).transpose(1, 0, 2)
                dgrad = None
                if dh is not None:
                    dhp = dh[pts]  # (m, npt)
                    dG[idx] = np.einsum("pm,mp->m", out[3], dhp)
                    dgrad = np.einsum("rmp,mp->mr", out[4].reshape(2 * npt, m, npt), dhp)
                pieces.append((idx, C, hess, dgrad))
        return G, Gp, (pieces, dG)

    def thickness_at_gaps(self, mu: float):
        """The thickness and its derivative along the path at the nodes the gaps read
        (arrays over every node, the others not set; the last parameter's kept)."""
        memo = self._h_memo
        if memo is None or memo[0] != mu:
            h, dh = np.empty(self._nh), np.empty(self._nh)
            h[self._hidx], dh[self._hidx] = self.geometry.thickness_at(
                self._hidx, self.base.pvec(mu), self.base.path.direction(mu))
            h.setflags(write=False), dh.setflags(write=False)
            memo = self._h_memo = (mu, h, dh)
        return memo[1], memo[2]

    # ------------------------------------------------------------ protocol
    def evaluate(self, w: np.ndarray, derivative: bool = True,
                 base_point: KKTPoint | None = None) -> ContactPoint:
        """F, J (its parts) and with ``derivative`` dF/dmu at w; ``base_point``: the
        shell's evaluation at w's shell unknowns, if already done (it must carry dF/dmu
        for ``derivative``)."""
        base = self.base
        wb = self.base_w(w)
        Pb = base.evaluate(wb, derivative) if base_point is None else base_point
        x = base.x_of_w(wb)
        N, k, mc = self.N, self.k, self.mc
        P, pi, nu = w[self.sP], w[self.sPi], w[self.sNu]
        zeta = self.zeta_of(w)
        mu = float(w[-1])
        h, dh = self.thickness_at_gaps(mu)
        G, Gp, (pieces, dG) = self._gaps(P, h, dh if derivative else None, 3)
        if k:
            # coordinates of the midline and their gradient D (k x N, zero on lam)
            grad_a, hpp, hpf = self.geometry.cell_coefficients(x)
            lvals = np.where(self._Dl_one, 1.0,
                             self._Dl_sign * grad_a.ravel()[self._Dl_flat])
            Dl = LocalGradient(np.bincount(self._Dl_inv, lvals, minlength=self._Dl_nnz),
                               self._Dl_pattern)
            Ddata = full_gradient(self, Dl)  # (made on first use)
            rt, zt = self.geometry.positions(x)  # p(x): the translation is added below
            px = np.empty(k)
            px[0::2], px[1::2] = rt[self.pnodes], zt[self.pnodes]
            # curvature of zt weighted by pi_z: -C_l times the cell Hessian of a_l
            n = base.disc.n
            C = np.zeros(n)
            # (zt of the last node is fixed: no cell after it; the points are distinct)
            C[self._p_inner] = pi[1::2][self._inner]
            C = np.cumsum(C)
            negC = -C  # (KKTSystem.cell_hessian_data of these terms, its nonzero part)
            hb_data = Pb.data + cell_gather(base.kkt, n) @ np.concatenate([negC * hpp,
                                                                            negC * hpf])
        else:  # no gaps: the shell's own equations
            Dl = LocalGradient(np.zeros(0), self._Dl_pattern)
            Ddata, px, hb_data = np.zeros(0), np.zeros(0), Pb.data
        hb = KKTPoint(Pb.F, None, Pb.Fmu, data=hb_data, pattern=Pb._pattern)
        if pieces:
            wS = np.concatenate([(-nu[idx, None, None] * hess).ravel()
                                 for idx, _, hess, _ in pieces])
            S = np.bincount(self._S_flat, wS, minlength=k * k).reshape(k, k)
        else:
            S = np.zeros((k, k))
        # residuals
        Dt_pi = Dl.rmatvec(up_transpose(pi))
        F = np.empty(self.size)
        F[:N] = Pb.F
        F[:N] += Dt_pi
        F[self.sP] = -pi - Gp.T @ nu
        F[self.sPi] = px + self.uz * zeta - P
        hn = h[self._hnode]
        if self.smoothing is None:
            F[self.sNu] = -G
            rowG, diag = -np.ones(mc), None
        else:  # smoothed Fischer-Burmeister: gap/h + nu - sqrt((gap/h)^2 + nu^2 + 2 s^2)
            gh = G / hn
            s2 = 2 * self.smoothing**2
            r = np.sqrt(gh**2 + nu**2 + s2)
            # without cancellation: r - nu = (gh^2 + s2)/(r + nu), r - gh likewise
            r_nu = np.where(nu > 0, (gh**2 + s2) / (r + np.maximum(nu, 0)), r - nu)
            r_gh = np.where(gh > 0, (nu**2 + s2) / (r + np.maximum(gh, 0)), r - gh)
            F[self.sNu] = gh - r_nu
            rowG, diag = (r_gh / r) / hn, r_nu / r
        if self.o:
            F[self.sZ] = self.uz @ pi
        Fmu = None
        if derivative:
            Fmu = np.zeros(self.size)
            Fmu[:N] = Pb.Fmu
            fP = np.zeros(k)
            if pieces and pieces[0][3] is not None:
                wP = np.concatenate([(-nu[idx, None] * dgrad).ravel()
                                     for idx, _, _, dgrad in pieces])
                fP = np.bincount(self._P_flat, wP, minlength=k)
            Fmu[self.sP] = fP
            if self.smoothing is None:
                Fmu[self.sNu] = -dG
            else:  # d(gap/h)/dmu, the thickness moving with mu too
                dhn = dh[self._hnode]
                Fmu[self.sNu] = rowG * (dG - G * dhn / hn)
        rowg = -Gp if self.smoothing is None else rowG[:, None] * Gp
        out = ContactPoint(F, None, Fmu, Pb, hb, Dl, S, Gp, G,
                           units_of(self, Pb, Ddata, np.abs(pi)))
        out._Ddata, out._D_pattern = Ddata, (self._D_indices, self._D_indptr, (k, N))
        out.row_gap = rowg if mc else np.zeros((0, k))
        out.diag = np.zeros(mc) if diag is None else diag
        out._system = self
        return out

    def _jacobian(self, P: "ContactPoint") -> sps.csc_matrix:
        """The sparse Jacobian of an evaluation, assembled when asked for (the banded
        solves need its parts alone):

            [[Hb, ., D^T, ., .], [., S, -I, -Gp^T, .], [D, -I, ., ., u],
             [., Gr, ., Dn, .], [., ., u^T, ., .]]

        (the unknowns z, P, pi, nu, zeta; Gr the gaps' rows, Dn their diagonal)."""
        k, mc, o = self.k, self.mc, self.o
        hb = P.hb
        if mc == 0 and k == 0:
            return hb.J.tocsc()
        ind = hb._pattern[0]
        if self._jpattern is None or self._jpattern[0] is not ind:
            self._jpattern = (ind,) + jacobian_pattern(self, hb)
            _, _, indices, indptr, _, _ = self._jpattern
            self._jtemplate = sps.csc_matrix((np.zeros(len(indices)), indices, indptr),
                                             shape=(self.size, self.size))
            self._jtemplate.has_sorted_indices  # (checked once: kept on every copy)
        _, perm, indices, indptr, (iS, jS), (aG, cG) = self._jpattern
        vals = [hb.data, P.Ddata, P.S[iS, jS], -np.ones(k), -P.Gp[aG, cG], P.Ddata,
                -np.ones(k), P.row_gap[aG, cG]]
        if self.smoothing is not None:
            vals.append(P.diag)
        if o:
            iu = np.flatnonzero(self.uz)
            vals += [self.uz[iu], self.uz[iu]]
        # a shallow copy of the pattern's matrix with these values (its structure checked
        # once, when the pattern was made)
        J = copy.copy(self._jtemplate)
        J.data = np.concatenate(vals)[perm]
        return J

    def residual(self, w: np.ndarray) -> ContactPoint:
        return self.evaluate(w, derivative=False)

    def factor(self, P: ContactPoint) -> "ContactFactor":
        return ContactFactor(self, P)

    def bordered(self, P: ContactPoint, row: np.ndarray):
        return bordered_matrix(P, row)

    def check(self, w: np.ndarray, P: ContactPoint, floor: bool = True) -> Acceptance:
        """casshell's acceptance rule on the shell's stationarity (with the contact
        forces among the terms that balance) and the contact equations: the
        coordinates' stationarity relative to its terms, the coordinates' and the gaps'
        residuals absolutely (lengths per unit length, as the compatibility residual)."""
        nf, N = self.nf, self.N
        rel = float(np.max(np.abs(P.F[:nf]) / P.units)) if nf else 0.0
        res = float(np.max(np.abs(P.F[nf:N]))) if N > nf else 0.0
        if self.k:
            pi, nu = w[self.sPi], w[self.sNu]
            scale = np.abs(pi) + np.abs(P.Gp.T) @ np.abs(nu) + 1e-300
            rel = max(rel, float(np.max(np.abs(P.F[self.sP]) / np.maximum(scale, 1e-8 * max(1.0, scale.max())))))
            res = max(res, float(np.max(np.abs(P.F[self.sPi]))))
        if self.mc:
            res = max(res, float(np.max(np.abs(P.F[self.sNu]))))
        if self.o:
            zs = float(np.sum(np.abs(w[self.sPi][1::2]))) + 1e-300
            rel = max(rel, abs(float(P.F[self.sZ][0])) / max(zs, 1e-8))
        turn = turning(self.base.disc.split(self.x_of_w(w)).psit)
        return accept(rel, res, floor=None, tol=STATIONARITY_TOL, turn=turn)

    # ------------------------------------------------------------ results
    def strong(self, w: np.ndarray, P: ContactPoint) -> list[int]:
        """The gaps in contact at w (P its evaluation): force above the scaled gap (all
        of them without smoothing)."""
        if self.smoothing is None or not self.mc:
            return list(range(self.mc))
        h = self.geometry.thickness(self.base.pvec(float(w[-1])))[0]
        nu = w[self.sNu]
        return [a for a, g in enumerate(self.gaps) if nu[a] > P.gap_values[a] / h[g.node]]

    def n_negative(self, P: ContactPoint, w: np.ndarray | None = None) -> int:
        """Negative eigenvalues of the Hessian reduced to the tangent space of every
        active constraint, those in contact with smoothing (-1 if undetermined)."""
        try:
            if self.smoothing is not None and w is not None:
                idx = self.strong(w, P)
                if not idx:  # none in contact: the shell's own inertia
                    neg = self.base.kkt.negative_curvature(P.base)
                    if neg < 0:
                        raise np.linalg.LinAlgError("undetermined inertia of the shell block")
                    return neg
                key = tuple(self.gaps[a] for a in idx)  # (its structure: built once per set)
                hard = self._hard.get(key)
                if hard is None:
                    hard = ContactSystem(self.base, self.geometry, list(key))
                    self._hard[key] = hard
                hard.zeta = self.zeta_of(w) if self.o else self.zeta
                wh = hard.extend(self.base_w(w), nu=w[self.sNu][idx],
                                 zeta=self.zeta_of(w))
                # (the shell's evaluation at the same unknowns is the point's own)
                return hard.n_negative(hard.evaluate(wh, derivative=False, base_point=P.base))
            if self.smoothing is not None:  # (its equations are not symmetric)
                raise ValueError("the stability with smoothing needs the state w")
            return self.factor(P).negative() - self.m - self.k - self.mc
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            return -1

    def forces(self, w: np.ndarray) -> np.ndarray:
        """The ring force of each active gap, (2 pi t / c) nu (C = 1 units)."""
        t = float(self.base.pvec(float(w[-1]))[self.base.scene.names.index("t")])
        return 2 * math.pi * t / self.base.c * w[self.sNu]

    def pressure(self, w: np.ndarray, which=None) -> np.ndarray:
        """The contact pressure at the nodes (force per unit area of the deformed
        midsurface, the nodes' shares of the conical bands between them): the ring
        forces of the active gaps (or of those in ``which``) at their nodes (a
        self-contact force on its node, the part pressed against the segment)."""
        return self.pressures(w, which, smoothed=False)[0]

    def pressures(self, w: np.ndarray, which=None, smoothed: bool = True):
        """(:meth:`pressure`, the same smoothed in s or None without ``smoothed``): the
        smoothed one (:func:`casshell.discrete.contact.smoothed_pressure`, the ring
        forces at their nodes' s) is the profile that converges with the mesh, which
        the nodal one does not."""
        rt, zt = self.positions(w)
        area = node_areas(rt, zt)
        F = self.forces(w)
        idx = [a for a in range(len(self.gaps)) if which is None or a in which]
        at = np.array([self.gaps[a].node for a in idx], dtype=int)
        out = np.bincount(at, F[idx], minlength=len(rt))
        with np.errstate(divide="ignore", invalid="ignore"):
            nodal = np.where(area > 0, out / area, 0.0)
        if not smoothed:
            return nodal, None
        nodes = self.geometry.nodes
        return nodal, smoothed_pressure(nodes, rt, zt, nodes[at], F[idx], area=area)
