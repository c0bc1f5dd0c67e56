"""The axisymmetric 3D incompressible neo-Hookean body (docs/model.md, section 7f).

The body is described in the intrinsic coordinates (s, phi, zeta0) of the paper
(eq:intmetric after the change of coordinates that follows it): s the undeformed
midline's arclength, zeta0 the intrinsic normal coordinate, positive on the side of
the normal n = (-sin psi, cos psi) (inside the Volvox sphere).  In them the intrinsic
metric is diagonal, with scale factors

    A = f0s (1 - k0s zeta0),   B = f0phi r (1 - k0phi zeta0),   1,

and det F0 = 1 makes the intrinsic volume element dV0 = A B ds dphi dzeta0 the
undeformed one.  For deformed positions (R, Z)(s, zeta0) the elastic deformation
gradient F = F~ F0^-1 (eq:F) is, in the orthonormal intrinsic basis
(E_s, E_phi, N) and the deformed (e_R, e_phi, e_Z),

    F = [[R_s / A, 0, R_zeta0], [0, R / B, 0], [Z_s / A, 0, Z_zeta0]]

(derivatives at fixed zeta0): the undeformed geometry cancels between F~ and F0 except
through r.  The energy is (C/2) int (I1 - 3) dV0 with C = 1, over the full angle (the
shell energies' normalisation), and incompressibility is det F = 1.

The body's faces are the intrinsic ones, zeta0 = -h0/2 and +h0/2 with h0 = t/(f0s f0phi)
(the paper's choice, eq:h: the undeformed faces then sit asymmetrically about the
midsurface); ``faces="undeformed"`` places them at the undeformed zeta = -t/2, +t/2
instead (a different body), mapped to zeta0 by intrinsic volume conservation.  Each face
is traction free.

Discretisation: the section s in [0, L], zeta0 = c(s) + xi h(s), xi in [-1/2, 1/2], is
cut into ns x nz rectangles in (s, xi) (s nodes from the scene's mesh, adapted to its
steps; xi uniform).  Positions are biquadratic (Q2) and incompressibility is imposed in
each element against linear functions of the element's coordinates (1, sigma, tau): the
Q2/P1-discontinuous mixed element, inf-sup stable (the multipliers are the pressure
field).  Quadrature: 3 x 3 Gauss points.  On the axis (the poles, s = 0 and s = L) R = 0
at every node; the anterior pole's midline point keeps its undeformed axial position (d's
convention).  Element energies, constraints and their derivatives come from one CasADi
function mapped over the elements and compiled; the numpy assembly of the KKT matrix
is shared by Newton and by the inertia.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import scipy.sparse as sps

from ..errors import InputError
from ..jit import compiled
from ..kernels import BufferedFunction
from ..linalg.ldlt import SmallPivot, SymmetricBand, dense_negative
from ..linalg.sparse import sparse_lu

__all__ = ["SolidSystem", "element_function", "deformation_gradient", "GAUSS"]

_G = math.sqrt(3.0 / 5.0)
GAUSS = (np.array([-_G, 0.0, _G]), np.array([5.0, 8.0, 5.0]) / 9.0)


def _lagrange(x):
    """The quadratic Lagrange functions at -1, 0, 1 and their derivatives at x."""
    return ([0.5 * x * (x - 1), 1 - x * x, 0.5 * x * (x + 1)], [x - 0.5, -2 * x, x + 0.5])


def deformation_gradient(Rs, Zs, Rz, Zz, R, A, B):
    """F in the bases of the module docstring from the derivatives at fixed zeta0
    (R_s, Z_s, R_zeta0, Z_zeta0), R and the scale factors A, B (B includes r).
    Returns (I1, det F)."""
    I1 = (Rs * Rs + Zs * Zs) / (A * A) + Rz * Rz + Zz * Zz + (R / B) ** 2
    J = (R / B) * (Rs * Zz - Rz * Zs) / A
    return I1, J


PRESSURES = ("Q1", "P1disc")


def _pressure_functions(pressure: str, sig, tau):
    """The pressure space's functions on one element at (sigma, tau): Q1, the four
    bilinear corner functions (corner order (-1, -1), (1, -1), (-1, 1), (1, 1));
    P1disc, 1, sigma, tau."""
    if pressure == "Q1":
        return [0.25 * (1 + i * sig) * (1 + j * tau) for j in (-1, 1) for i in (-1, 1)]
    return [1.0, sig, tau]


def element_function(pressure: str = "P1disc") -> ca.Function:
    """One Q2 element: inputs x (R at its 9 nodes, then Z; node a = i + 3 j, i along s),
    box (s_a, s_b, xi_c, xi_d), geo (9 x 9: per Gauss point f0s, f0phi, k0s, k0phi, r,
    c, c', h, h') and the (scaled) multipliers lam of its pressure functions q
    (:func:`_pressure_functions`); outputs the energy, its gradient, the integrals
    int (J - 1) q dV0, their Jacobian, the Hessian of energy + lam . integrals
    (18 x 18) and the element's smallest principal stretch at its Gauss points."""
    nq = 4 if pressure == "Q1" else 3
    x = ca.SX.sym("x", 18)
    box = ca.SX.sym("box", 4)
    geo = ca.SX.sym("geo", 9, 9)
    lam = ca.SX.sym("lam", nq)
    gp, gw = GAUSS
    ds, dxi = box[1] - box[0], box[3] - box[2]
    energy = 0
    cons = [0] * nq
    smallest = ca.inf
    for a in range(3):
        for b in range(3):
            k = a + 3 * b
            sig, tau = gp[a], gp[b]
            Ns, dNs = _lagrange(sig)
            Nt, dNt = _lagrange(tau)
            N = [Ns[i] * Nt[j] for j in range(3) for i in range(3)]
            Nsig = [dNs[i] * Nt[j] for j in range(3) for i in range(3)]
            Ntau = [Ns[i] * dNt[j] for j in range(3) for i in range(3)]
            xi = box[2] + 0.5 * (1 + tau) * dxi
            f0s, f0p, k0s, k0p, r, c, dc, h, dh = (geo[q, k] for q in range(9))
            R = sum(N[i] * x[i] for i in range(9))
            xs = [sum(Nsig[i] * x[i + 9 * comp] for i in range(9)) * 2 / ds for comp in (0, 1)]
            xx = [sum(Ntau[i] * x[i + 9 * comp] for i in range(9)) * 2 / dxi for comp in (0, 1)]
            z0 = c + xi * h
            A = f0s * (1 - k0s * z0)
            B = f0p * r * (1 - k0p * z0)
            back = (dc + xi * dh) / h  # d xi / ds at fixed zeta0 is -back
            Rs, Zs = xs[0] - xx[0] * back, xs[1] - xx[1] * back
            Rz, Zz = xx[0] / h, xx[1] / h
            I1, J = deformation_gradient(Rs, Zs, Rz, Zz, R, A, B)
            dV = gw[a] * gw[b] * 0.25 * ds * dxi * A * B * h
            energy = energy + 0.5 * (I1 - 3) * dV * 2 * math.pi
            for q, w in enumerate(_pressure_functions(pressure, sig, tau)):
                cons[q] = cons[q] + (J - 1) * w * dV
            # the smallest principal stretch: of the meridional 2 x 2 block and R / B
            a11, a21, a12, a22 = Rs / A, Zs / A, Rz, Zz
            tr = a11 * a11 + a21 * a21 + a12 * a12 + a22 * a22
            det = a11 * a22 - a12 * a21
            low = ca.sqrt(ca.fmax(0.5 * tr - ca.sqrt(ca.fmax(0.25 * tr * tr - det * det, 0)), 0))
            smallest = ca.fmin(smallest, ca.fmin(low, R / B))
    c = ca.vertcat(*cons)
    lag = energy + ca.dot(lam, c)
    H = ca.hessian(lag, x)[0]
    return ca.Function(f"solid_q2_{pressure.lower()}_element", [x, box, geo, lam],
                       [energy, ca.gradient(energy, x), c, ca.jacobian(c, x), H, smallest],
                       ["x", "box", "geo", "lam"], ["e", "g", "c", "Jc", "H", "stretch"])


_ELEMENT: dict = {}


def _element(pressure: str) -> ca.Function:
    """The element function, built once per process and compiled once per machine."""
    if pressure not in _ELEMENT:
        _ELEMENT[pressure] = compiled(element_function(pressure))
    return _ELEMENT[pressure]


class SolidSystem:
    """The discretised body on nodes ``s_nodes`` (ns + 1 element ends along s) with
    ``nz`` elements across, for a scene: built once per mesh and reused for any
    parameters (:meth:`set_params` evaluates the intrinsic geometry at the Gauss points).

    Unknowns: the free nodal positions (R, Z) (``free``), then the multipliers of the
    constraints (``m``): ``pressure="Q1"`` (Taylor-Hood Q2/Q1, continuous bilinear
    pressure: one constraint per element corner node) or ``"P1disc"`` (Q2/P1
    discontinuous: three per element).  The constraints are the integrals
    int (J - 1) q dV0 divided by int q dV0 (Q1: over the node's elements; P1disc: by the
    element's volume), so that each is a mean volume change."""

    def __init__(self, scene, s_nodes, nz: int, faces: str = "intrinsic",
                 pressure: str = "P1disc"):

        if pressure not in PRESSURES:
            raise InputError(f"pressure must be one of {', '.join(PRESSURES)}, not {pressure!r}")
        self.pressure = pressure
        self.nq = 4 if pressure == "Q1" else 3
        if faces not in ("intrinsic", "undeformed"):
            raise InputError(f"faces must be 'intrinsic' or 'undeformed', not {faces!r}")
        if not scene.closed:
            raise InputError("the 3D body is built for closed shells (poles at both ends)")
        if not (isinstance(nz, (int, np.integer)) and nz >= 1):
            raise InputError(f"nz must be a positive integer, not {nz!r}")
        self.scene = scene
        self.faces = faces
        self.s_nodes = np.asarray(s_nodes, float)
        self.ns, self.nz = len(self.s_nodes) - 1, int(nz)
        ns, nz = self.ns, self.nz
        # the Q2 grid: (2 ns + 1) x (2 nz + 1) nodes, node (i, j) = i + (2 ns + 1) j
        mid = 0.5 * (self.s_nodes[:-1] + self.s_nodes[1:])
        self.s = np.empty(2 * ns + 1)
        self.s[0::2], self.s[1::2] = self.s_nodes, mid
        self.xi = np.linspace(-0.5, 0.5, 2 * nz + 1)
        self.nI, self.nJ = 2 * ns + 1, 2 * nz + 1
        self.n_nodes = self.nI * self.nJ
        ea, eb = np.meshgrid(np.arange(ns), np.arange(nz), indexing="ij")
        ea, eb = ea.ravel(), eb.ravel()  # element (a, b), a along s
        self.n_el = len(ea)
        loc = [(i, j) for j in range(3) for i in range(3)]
        nodes = np.stack([(2 * ea + i) + self.nI * (2 * eb + j) for i, j in loc], 1)
        self.el_nodes = nodes
        self.el_dofs = np.concatenate([2 * nodes, 2 * nodes + 1], 1)  # (n_el, 18): R then Z
        self.box = np.stack([self.s_nodes[ea], self.s_nodes[ea + 1],
                             self.xi[2 * eb], self.xi[2 * eb + 2]], 0)
        gp = GAUSS[0]
        sq = np.empty((self.n_el, 9))
        for k, (a, b) in enumerate(loc):
            sq[:, k] = self.s_nodes[ea] + 0.5 * (1 + gp[a]) * (self.s_nodes[ea + 1] - self.s_nodes[ea])
        self.s_gauss = sq
        # fixed: R = 0 on the axis; Z of the anterior pole's midline node
        fixed = np.zeros(2 * self.n_nodes, bool)
        for j in range(self.nJ):
            fixed[2 * (0 + self.nI * j)] = True
            fixed[2 * (self.nI - 1 + self.nI * j)] = True
        self.anchor = 2 * ((self.nI - 1) + self.nI * nz) + 1
        fixed[self.anchor] = True
        self.fixed = fixed
        self.free = np.flatnonzero(~fixed)
        self.n_free = len(self.free)
        if pressure == "Q1":  # corner (a + i, b + j) of element (a, b): row a + i + (ns + 1)(b + j)
            self.el_rows = np.stack([(ea + i) + (ns + 1) * (eb + j) for j in (0, 1) for i in (0, 1)], 1)
            self.m = (ns + 1) * (nz + 1)
            self.row_column = np.tile(np.arange(ns + 1), nz + 1)  # the row's corner column
        else:
            self.el_rows = 3 * np.arange(self.n_el)[:, None] + np.arange(3)[None, :]
            self.m = 3 * self.n_el
            self.row_column = np.repeat(ea, 3)  # the element's first corner column
        self.cscale = np.ones(self.m)
        self._where = -np.ones(2 * self.n_nodes, int)
        self._where[self.free] = np.arange(self.n_free)
        self.geo = None
        self.params = None

        self._mapped = BufferedFunction(_element(pressure).map(self.n_el))
        self._assembly()

    # ------------------------------------------------------------------ geometry
    def _geometry_function(self):
        """(s, p) -> (f0s, f0phi, k0s, k0phi, r, psi, curvature of the midline)."""
        if not hasattr(self, "_geofun"):
            sc = self.scene
            s = ca.SX.sym("s")
            pv = ca.SX.sym("p", len(sc.params))
            p = {n: pv[i] for i, n in enumerate(sc.names)}
            r, z, psi = sc.midline(s)
            f0s, f0p, k0s, k0p = sc.intrinsic(s, p)
            h0 = p["t"] / (f0s * f0p)
            out = ca.vertcat(f0s, f0p, k0s, k0p, r, h0, ca.jacobian(h0, s), psi,
                             ca.jacobian(psi, s))
            self._geofun = ca.Function("solid_geometry", [s, pv], [ca.densify(out)])
        return self._geofun

    def set_params(self, p: dict) -> None:
        """The intrinsic geometry at the Gauss points for parameters ``p`` (resolved)."""
        sg = self.s_gauss.ravel()
        vals = self._geometry(sg, p)
        f0s, f0p, k0s, k0p, r = vals[:5]
        c, dc, h, dh = self.face_map(sg, p, vals)
        self.geo = np.stack([f0s, f0p, k0s, k0p, r, c, dc, h, dh], 0)  # per element a
        #                                 9 x 9 block (rows: quantities, columns: Gauss points)
        self.params = dict(p)
        # the faces' and the midsurface's position in xi at the nodes
        c_n, _, h_n, _ = self.face_map(self.s, p)
        self.xi_mid = -c_n / h_n  # zeta0 = 0 (the image of the undeformed midsurface)
        self.zeta0_nodes = c_n[:, None] + self.xi[None, :] * h_n[:, None]  # (nI, nJ)
        dV = self.gauss_volumes()
        gp = GAUSS[0]
        qv = np.stack([sum(dV[:, a + 3 * b] * _pressure_functions(self.pressure, gp[a], gp[b])[q]
                           for a in range(3) for b in range(3)) for q in range(self.nq)])
        scale = np.zeros(self.m)  # int q dV0 per constraint (nq, ne per element above)
        if self.pressure == "Q1":
            np.add.at(scale, self.el_rows.ravel(), qv.T.ravel())
        else:
            scale[self.el_rows.ravel()] = np.repeat(qv[0], 3)
        self.cscale = scale

    def gauss_volumes(self) -> np.ndarray:
        """(n_el, 9): the intrinsic volume weight of each element's Gauss point
        (a + 3 b), w_a w_b (ds dxi / 4) A B h as in :func:`element_function`."""
        gp, gw = GAUSS
        f0s, f0p, k0s, k0p, r, c, _, h, _ = self.geo.reshape(9, self.n_el, 9)
        ds = (self.box[1] - self.box[0])[:, None]
        dxi = (self.box[3] - self.box[2])[:, None]
        a, b = np.arange(9) % 3, np.arange(9) // 3
        xi = self.box[2][:, None] + 0.5 * (1 + gp[b])[None, :] * dxi
        z0 = c + xi * h
        return (gw[a] * gw[b])[None, :] * 0.25 * ds * dxi * f0s * (1 - k0s * z0) \
            * f0p * r * (1 - k0p * z0) * h

    def _geometry(self, s: np.ndarray, p: dict) -> np.ndarray:
        """(f0s, f0phi, k0s, k0phi, r, h0, h0', psi, psi') at arclengths s."""
        s = np.asarray(s, float).ravel()
        maps = self.__dict__.setdefault("_geomaps", {})
        if s.size not in maps:
            maps[s.size] = BufferedFunction(self._geometry_function().map(s.size))
        return maps[s.size](s[None, :], np.asarray(self.scene.vector(p), float).reshape(-1, 1))

    def face_map(self, s: np.ndarray, p: dict, vals: np.ndarray | None = None):
        """(c, c', h, h') with zeta0 = c + xi h the map of xi in [-1/2, 1/2] onto the
        body at arclengths s: the intrinsic faces, c = 0 and h = h0 = t/(f0s f0phi); or
        the undeformed faces zeta = -t/2, +t/2, whose zeta0 follow from intrinsic volume
        conservation G0(zeta0) = G(zeta) with
        G0(x) = f0s f0phi (x - (k0s + k0phi) x^2/2 + k0s k0phi x^3/3) and
        G(y) = y - (kaps + kapphi) y^2/2 + kaps kapphi y^3/3 (the undeformed curvatures;
        Newton from the flat guess), and their derivatives along s by central
        differences."""
        s = np.asarray(s, float)
        vals = self._geometry(s, p) if vals is None else vals
        if self.faces == "intrinsic":
            h0, dh0 = vals[5], vals[6]
            return np.zeros_like(h0), np.zeros_like(h0), h0, dh0

        def faces(sv):
            f0s, f0p, k0s, k0p, r, _, _, psi, kap = self._geometry(sv, p)
            kphi = np.where(r > 1e-12, np.sin(psi) / np.where(r > 1e-12, r, 1.0), kap)
            out = []
            for y in (-0.5 * p["t"], 0.5 * p["t"]):
                G = y - (kap + kphi) * y * y / 2 + kap * kphi * y**3 / 3
                x = G / (f0s * f0p)
                for _ in range(60):
                    g0 = f0s * f0p * (x - (k0s + k0p) * x * x / 2 + k0s * k0p * x**3 / 3) - G
                    step = g0 / (f0s * f0p * (1 - k0s * x) * (1 - k0p * x))
                    x = x - step
                    if np.max(np.abs(step)) < 1e-15:
                        break
                out.append(x)
            lo, hi = out
            return 0.5 * (lo + hi), hi - lo

        L = self.scene.length
        eps = 1e-6
        up, dn = np.clip(s + eps, 0, L), np.clip(s - eps, 0, L)
        c, h = faces(s)
        cp, hp = faces(up)
        cm, hm = faces(dn)
        return c, (cp - cm) / (up - dn), h, (hp - hm) / (up - dn)

    # ------------------------------------------------------------------ assembly
    def _assembly(self):
        """Index arrays of the KKT matrix [[H, Jc^T], [Jc, 0]] over the free unknowns:
        where each element contribution goes among the nonzeros of the matrix's fixed
        CSC pattern (sorted indices), and of the gradient."""
        loc = self._where[self.el_dofs]  # (ne, 18), -1 for fixed
        hr = np.repeat(loc, 18, axis=1)
        hc = np.tile(loc, (1, 18))
        keep_h = (hr >= 0) & (hc >= 0)
        crow = self.n_free + self.el_rows  # (ne, nq)
        jr = np.repeat(crow, 18, axis=1)  # (ne, 18 nq): constraint q, dof k -> q * 18 + k
        jc = np.tile(loc, (1, self.nq))
        keep_j = jc >= 0
        self._keep = (keep_h, keep_j)
        N = self.n_free + self.m
        diag = np.arange(self.n_free, N)  # (the multipliers' zero diagonal, stored: the
        #                                    LDL^T needs it in the pattern)
        rows = np.concatenate([hr[keep_h], jr[keep_j], jc[keep_j], diag]).astype(np.int64)
        cols = np.concatenate([hc[keep_h], jc[keep_j], jr[keep_j], diag]).astype(np.int64)
        key = cols * N + rows
        uniq, slot = np.unique(key, return_inverse=True)
        self._slot, self._nnz = slot.ravel(), len(uniq)
        self._indices = (uniq % N).astype(np.int32)
        self._indptr = np.searchsorted(uniq // N, np.arange(N + 1)).astype(np.int32)
        ok = loc >= 0
        self._gslot = (loc[ok], ok)
        self._band = None

    def banded_order(self) -> np.ndarray:
        """A permutation of the KKT unknowns along s: the free positions of each node
        column, and each multiplier right after the last node column it couples to
        (node column 2a + 2 for corner column a, or for element column a).  Every multiplier then follows the positions it constrains, so an
        LDL^T factorisation without pivoting meets no structural zero pivot, and the
        fill stays within a band of a few node columns."""
        if not hasattr(self, "_order"):
            # the node column of each position unknown: dof 2 (i + nI j) + comp -> i
            col = np.tile(np.repeat(np.arange(self.nI), 2), self.nJ)
            key_x = 2.0 * col[self.free]  # (node column i -> 2 i)
            # a multiplier of corner column a after node column 2a + 2 (its last one)
            key_l = 2.0 * np.minimum(2 * self.row_column + 2, self.nI - 1) + 1
            self._order = np.argsort(np.concatenate([key_x, key_l]), kind="stable")
        return self._order

    def positions(self, w: np.ndarray, xfix: np.ndarray) -> np.ndarray:
        """All 2 n_nodes positions from the unknowns ``w`` and the fixed values."""
        x = xfix.copy()
        x[self.free] = w[:self.n_free]
        return x

    def evaluate(self, w: np.ndarray, xfix: np.ndarray):
        """(energy, KKT residual, KKT matrix, per-element smallest stretch) at w."""
        x = self.positions(w, xfix)
        nq = self.nq
        scaled = w[self.n_free:] / self.cscale
        lam = scaled[self.el_rows].T  # (nq, ne): each element's share of the multipliers
        e, g, c, Jc, H, stretch = self._mapped(x[self.el_dofs].T, self.box, self.geo, lam)
        N = self.n_free + self.m
        gl, ok = self._gslot
        Jr = Jc.reshape(nq, self.n_el, 18)  # (nq, ne, 18): row q of element e
        contrib = (Jr * lam.reshape(nq, self.n_el, 1)).sum(0)  # stationarity: g + Jc^T lam
        G = np.zeros(N)
        G[:self.n_free] = np.bincount(gl, weights=(g.T + contrib)[ok], minlength=self.n_free)
        Jr = Jr / self.cscale[self.el_rows].T[:, :, None]
        jdata = Jr.transpose(1, 0, 2).reshape(self.n_el, 18 * nq)
        cc = np.bincount(self.el_rows.ravel(), weights=c.reshape(nq, self.n_el).T.ravel(),
                         minlength=self.m)
        G[self.n_free:] = cc / self.cscale
        Hd = H.reshape(18, self.n_el, 18).transpose(1, 0, 2).reshape(self.n_el, 324)
        kh, kj = self._keep
        jv = jdata[kj]
        vals = np.concatenate([Hd[kh], jv, jv, np.zeros(self.m)])
        data = np.bincount(self._slot, weights=vals, minlength=self._nnz)
        K = sps.csc_matrix((data, self._indices, self._indptr), shape=(N, N))
        K.has_sorted_indices = True
        return float(np.sum(e)), G, K, np.asarray(stretch).ravel()

    def band(self):
        """The banded LDL^T layout (:class:`casshell.linalg.ldlt.SymmetricBand`) of the
        KKT matrix's pattern in :meth:`banded_order`, built once per system."""
        if self._band is None:
            N = self.n_free + self.m
            keys = np.empty(N)
            keys[self.banded_order()] = np.arange(N)
            self._band = SymmetricBand(self._indices, self._indptr, keys, N)
        return self._band

    def factor(self, K):
        """A factorisation of the KKT matrix K for solves (``solve``), with its
        ``negative`` pivots: the banded LDL^T, or SuperLU where a pivot is too small
        (``negative`` None then)."""
        try:
            return self.band().factor(K.data)
        except SmallPivot:
            return _SuperLU(K)

    def inertia(self, K, factor=None) -> int:
        """The number of negative eigenvalues of the Hessian reduced to the constraints'
        null space: the negative pivots of a banded LDL^T of the KKT matrix in
        :meth:`banded_order` less the number of constraints (Gould's inertia theorem);
        where a pivot is too close to zero for a factorisation without pivoting, a
        dense Bunch-Kaufman LDL^T decides (up to DENSE_INERTIA unknowns).  -1 if
        undetermined.  ``factor``: a factorisation of K from :meth:`factor` (reused)."""
        neg = getattr(factor, "negative", None)
        if neg is None:
            neg = self.band().negative(K.data)
        if neg >= 0:
            return neg - self.m
        if K.shape[0] > DENSE_INERTIA:
            return -1
        return dense_negative(K) - self.m


DENSE_INERTIA = 12000  # the largest KKT matrix whose inertia a dense LDL^T decides


class _SuperLU:
    """SuperLU of a KKT matrix (the fallback of :meth:`SolidSystem.factor`)."""

    negative = None

    def __init__(self, K):
        self.lu = sparse_lu(K)

    def solve(self, b):
        return self.lu.solve(b)
