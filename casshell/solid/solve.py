"""Equilibria of the 3D body (:mod:`casshell.solid.system`): Newton on the KKT equations
from a shell solution, the inertia of the saddle-point matrix, and the spherically
symmetric reference solution."""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse.linalg as spla

from ..errors import InputError, SolverError
from ..linalg.banded import apply_abs
from ..linalg.sparse import sparse_lu
from ..solvers.newton import newton
from .system import GAUSS, _lagrange

__all__ = ["equilibrium", "shell_start", "sphere_reference", "State3D"]

RESIDUAL_TOL = 1e-10  # the largest KKT residual of an accepted state (energies are O(t))


class State3D:
    """A converged state of a :class:`SolidSystem`: unknowns ``w`` (free positions,
    multipliers), the fixed values ``xfix``, energy, residual, the number of negative
    eigenvalues of the reduced Hessian (``n_negative``, -1 if undetermined), the smallest
    principal stretch, and Newton's iterations (``n_negative`` None where not computed:
    ``equilibrium(..., inertia=False)``; ``K`` the KKT matrix at w)."""

    def __init__(self, system, w, xfix, energy, residual, n_negative, stretch, iterations,
                 seconds):
        self.system, self.w, self.xfix = system, w, xfix
        self.energy, self.residual, self.n_negative = energy, residual, n_negative
        self.stretch, self.iterations, self.seconds = stretch, iterations, seconds

    @property
    def x(self) -> np.ndarray:
        return self.system.positions(self.w, self.xfix)

    def grid(self):
        """(R, Z) as (2 ns + 1, 2 nz + 1) arrays over (s, xi)."""
        sy = self.system
        x = self.x
        return (x[0::2].reshape(sy.nJ, sy.nI).T, x[1::2].reshape(sy.nJ, sy.nI).T)

    def midline(self):
        """(s, R, Z) of the image of zeta0 = 0 (the undeformed midsurface zeta = 0), by the
        Q2 interpolation across the thickness at each node column (a node row with the
        intrinsic faces)."""
        R, Z = self.grid()
        sy = self.system
        x0 = sy.xi_mid  # per node column
        e = np.minimum(((x0 + 0.5) * sy.nz).astype(int), sy.nz - 1)  # the element across
        j = 2 * e
        a, b = sy.xi[j], sy.xi[j + 2]
        t = 2 * (x0 - a) / (b - a) - 1
        wts = (0.5 * t * (t - 1), 1 - t * t, 0.5 * t * (t + 1))
        cols = np.arange(sy.nI)
        Rm = sum(wts[q] * R[cols, j + q] for q in range(3))
        Zm = sum(wts[q] * Z[cols, j + q] for q in range(3))
        sc = sy.scene  # (held with the anterior pole's midline point at its place)
        return sy.s, Rm, Zm + (float(sc.midline(sc.length)[1]) - Zm[-1])

    @property
    def d(self) -> float:
        """Posterior displacement with the anterior pole's midline point at its undeformed
        place (d's convention): the midline's axial extent against the undeformed one,
        which does not depend on where the body is held."""
        _, _, Z = self.midline()
        sc = self.system.scene
        return float((Z[0] - Z[-1]) - (float(sc.midline(0.0)[1]) - float(sc.midline(sc.length)[1])))

    def pressure_at(self, s: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """The multipliers' field p (the Lagrangian's term is int (J - 1) p dV0) at
        points (s, xi): linear in each element's (sigma, tau) (P1disc) or the bilinear
        interpolant of the corner values (Q1)."""
        sy = self.system
        s, xi = np.asarray(s, float), np.asarray(xi, float)
        a = np.clip(np.searchsorted(sy.s_nodes, s, side="right") - 1, 0, sy.ns - 1)
        b = np.clip(((xi + 0.5) * sy.nz).astype(int), 0, sy.nz - 1)
        sig = 2 * (s - sy.s_nodes[a]) / (sy.s_nodes[a + 1] - sy.s_nodes[a]) - 1
        tau = 2 * (xi - sy.xi[2 * b]) / (sy.xi[2 * b + 2] - sy.xi[2 * b]) - 1
        c = self.multipliers / sy.cscale
        if sy.pressure == "Q1":
            return sum(0.25 * (1 + i * sig) * (1 + j * tau)
                       * c[(a + (i > 0)) + (sy.ns + 1) * (b + (j > 0))]
                       for j in (-1, 1) for i in (-1, 1))
        e = a * sy.nz + b
        return c[3 * e] + c[3 * e + 1] * sig + c[3 * e + 2] * tau

    def transfer(self, other) -> tuple[np.ndarray, np.ndarray]:
        """This state carried onto another system of the same body (another mesh, its
        parameters set): all positions by the tensor-product not-a-knot cubic spline
        interpolant over the (s, xi) node grid (linear where it has fewer than four
        nodes across), and multipliers representing this state's pressure field (Q1:
        at the corner nodes; P1disc: its value at each element's centre and its
        differences across the element's halves).  A start for Newton on ``other``."""
        from scipy.interpolate import CubicSpline, RegularGridInterpolator

        sy = self.system
        R, Z = self.grid()
        x = np.empty(2 * other.n_nodes)
        for comp, F in ((0, R), (1, Z)):
            if sy.nJ >= 4:  # the tensor-product not-a-knot cubic: one direction at a time
                G = CubicSpline(sy.s, F, axis=0)(other.s)
                x[comp::2] = CubicSpline(sy.xi, G, axis=1)(other.xi).T.ravel()
            else:
                pts = np.stack(np.meshgrid(other.s, other.xi, indexing="ij"), -1).reshape(-1, 2)
                f = RegularGridInterpolator((sy.s, sy.xi), F, method="linear")
                x[comp::2] = f(pts).reshape(other.nI, other.nJ).T.ravel()
        x[0::2].reshape(other.nJ, other.nI)[:, [0, -1]] = 0.0
        if other.pressure == "Q1":
            sg, xg = np.meshgrid(other.s_nodes, other.xi[0::2], indexing="ij")
            c = self.pressure_at(sg.T.ravel(), xg.T.ravel())  # row a + (ns + 1) b
        else:
            ea, eb = np.divmod(np.arange(other.n_el), other.nz)
            s0, s1 = other.s_nodes[ea], other.s_nodes[ea + 1]
            x0, x1 = other.xi[2 * eb], other.xi[2 * eb + 2]
            sm, xm = 0.5 * (s0 + s1), 0.5 * (x0 + x1)

            def p(u, v):
                return self.pressure_at(sm + 0.5 * u * (s1 - s0), xm + 0.5 * v * (x1 - x0))
            c = np.stack([p(0, 0), p(0.5, 0) - p(-0.5, 0), p(0, 0.5) - p(0, -0.5)], 1).ravel()
        return x, c * other.cscale

    @property
    def multipliers(self) -> np.ndarray:
        """The constraints' multipliers (the pressure field's coefficients)."""
        return self.w[self.system.n_free:]


def shell_start(system, s, rt, zt, psit) -> np.ndarray:
    """Nodal positions from a shell shape: the point at zeta0 of the normal through the
    deformed midline at s, at distance zeta0 (the deformed thickness equals the intrinsic
    one to leading order)."""
    from scipy.interpolate import CubicSpline

    sy = system
    r_ = CubicSpline(s, rt)(sy.s)
    z_ = CubicSpline(s, zt)(sy.s)
    p_ = CubicSpline(s, psit)(sy.s)
    z0 = sy.zeta0_nodes  # (nI, nJ): zeta0 of each node
    R = r_[:, None] - z0 * np.sin(p_)[:, None]
    Z = z_[:, None] + z0 * np.cos(p_)[:, None]
    R[0, :] = R[-1, :] = 0.0
    x = np.empty(2 * sy.n_nodes)
    x[0::2], x[1::2] = R.T.ravel(), Z.T.ravel()
    return x


def equilibrium(system, x0: np.ndarray, lam0: np.ndarray | None = None, max_iter: int = 40,
                inertia: bool = True) -> State3D:
    """Newton on the KKT equations of ``system`` (parameters set) from positions x0
    (all nodes; the fixed ones are taken from it) and multipliers lam0 (default zero);
    the inertia at the solution with ``inertia``.  Raises SolverError if it does not
    converge."""
    t0 = time.perf_counter()
    sy = system
    if sy.geo is None:
        raise InputError("set the system's parameters first (set_params)")
    xfix = np.asarray(x0, float).copy()
    w0 = np.concatenate([xfix[sy.free], np.zeros(sy.m) if lam0 is None else lam0])
    confirmed = {}  # the last confirmed point and its evaluation (newton returns it)

    def linearise(w):
        _, G, K, _ = sy.evaluate(w, xfix)
        return G, lambda rhs: kkt_solve(sy, K, rhs)

    def confirm(w):
        confirmed.update(w=w, out=sy.evaluate(w, xfix))
        return float(np.max(np.abs(confirmed["out"][1]))) <= RESIDUAL_TOL

    got = newton(w0, linearise, max_iter=max_iter, confirm=confirm)
    if got is None:
        raise SolverError("Newton's method on the 3D KKT equations did not converge")
    w, it = got
    e, G, K, st = confirmed["out"] if confirmed.get("w") is w else sy.evaluate(w, xfix)
    res = float(np.max(np.abs(G)))
    if res > RESIDUAL_TOL:
        raise SolverError(f"the 3D KKT residual stays at {res:.2g}")
    nneg = sy.inertia(K) if inertia else None  # (the factorisation at w itself)
    out = State3D(sy, w, xfix, e, res, nneg, float(np.min(st)), it, time.perf_counter() - t0)
    out.K = K  # the KKT matrix at w (for an inertia asked later)
    return out


SOLVE_TOL = 1e-8  # the componentwise backward error accepted of a Newton step's solve


def kkt_solve(system, K, rhs: np.ndarray) -> np.ndarray:
    """K^-1 rhs by the system's banded LDL^T (:meth:`SolidSystem.factor`), checked by
    its componentwise backward error; SuperLU where that exceeds SOLVE_TOL.  Raises
    LinAlgError if K is singular."""
    fac = system.factor(K)
    out = fac.solve(rhs)
    Kx, scale = apply_abs(K, out)
    if not (np.all(np.isfinite(out))
            and np.max(np.abs(Kx - rhs) / (scale + np.abs(rhs) + 1e-300)) <= SOLVE_TOL):
        try:
            out = sparse_lu(K).solve(rhs)
        except RuntimeError as exc:
            raise np.linalg.LinAlgError(str(exc)) from None
    if not np.all(np.isfinite(out)):
        raise np.linalg.LinAlgError("singular KKT matrix")
    return out


def sphere_reference(t: float, f: float, k0: float, points: int = 200) -> dict:
    """The spherically symmetric equilibrium of the sphere scene (uniform f, k0) by
    quadrature: the material sphere zeta0 has deformed radius rho(zeta0) with
    rho^3 = rho_o^3 - 3 f^2 int_{-h0/2}^{zeta0} (1 - k0 x)^2 dx (det F = 1), stretches
    lambda = rho / (f (1 - k0 zeta0)) twice and lambda^-2 radially, and the outer radius
    rho_o where dE/drho_o = 0 (the faces traction free).  Returns the energy, rho at the
    midsurface, the outer and inner radii, and d (anterior pole held at z = 1)."""
    from scipy.optimize import brentq

    if not (t > 0 and f > 0 and math.isfinite(t) and math.isfinite(f) and math.isfinite(k0)):
        raise InputError(f"sphere_reference needs t > 0, f > 0 and a finite k0, not "
                         f"t={t!r}, f={f!r}, k0={k0!r}")
    h0 = t / f**2
    if abs(k0) * h0 / 2 >= 1:
        raise InputError(f"|eta| = |k0| h0 / 2 = {abs(k0) * h0 / 2:.4g} >= 1: a face is "
                         "constricted")
    x, wq = np.polynomial.legendre.leggauss(points)
    z0 = 0.5 * h0 * x
    wq = 0.5 * h0 * wq
    q = 1 - k0 * z0

    def cum(z):  # int_{-h0/2}^{z} (1 - k0 x)^2 dx
        a = -0.5 * h0
        return (z - a) - k0 * (z * z - a * a) + k0 * k0 * (z**3 - a**3) / 3

    def rho(ro, z):
        return np.cbrt(ro**3 - 3 * f * f * cum(z))

    def energy(ro):
        lam = rho(ro, z0) / (f * q)
        return 4 * math.pi * np.sum(wq * 0.5 * (2 * lam**2 + lam**-4 - 3) * f * f * q * q)

    def slope(ro):
        rr = rho(ro, z0)
        lam = rr / (f * q)
        return 4 * math.pi * np.sum(wq * 2 * (lam - lam**-5) / (f * q) * ro**2 / rr**2 * f * f * q * q)

    lo = np.cbrt(3 * f * f * cum(0.5 * h0)) * (1 + 1e-9)  # the inner face at radius 0
    hi = 10.0 * (f + h0)
    ro = brentq(slope, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=500)
    mid = float(rho(ro, 0.0))
    return {"energy": float(energy(ro)), "rho_mid": mid, "rho_outer": float(ro),
            "rho_inner": float(rho(ro, 0.5 * h0)), "d": 2.0 - 2.0 * mid}


def nodal_mass(system) -> np.ndarray:
    """The lumped L2 mass of the position unknowns over the intrinsic volume (per
    free unknown): the integrals of the Q2 functions over the intrinsic volume (row sums
    of the consistent mass; the volume element's factor r makes the axis nodes' masses
    tiny, so the metric weights modes at the axis little)."""
    sy = system
    gp = GAUSS[0]
    dV = sy.gauss_volumes()
    w = np.zeros(sy.n_nodes)
    for a in range(3):
        for b in range(3):
            Ns, _ = _lagrange(gp[a])
            Nt, _ = _lagrange(gp[b])
            for j in range(3):
                for i in range(3):
                    np.add.at(w, sy.el_nodes[:, i + 3 * j], Ns[i] * Nt[j] * dV[:, a + 3 * b])
    return np.repeat(w, 2)[sy.free]


def lowest_modes(state: State3D, k: int = 4, sigma: float = -1e-3):
    """The k eigenvalues of the reduced Hessian at ``state`` nearest ``sigma`` in the L2
    metric of :func:`nodal_mass` and their eigenvectors (all 2 n_nodes positions, zero
    at the fixed ones), ascending: shift-invert Lanczos, each solve one with the KKT
    matrix [[H - sigma M, A^T], [A, 0]] (its result lies in the constraints' null
    space)."""
    import scipy.sparse as sps

    sy = state.system
    _, _, K, _ = sy.evaluate(state.w, state.xfix)
    M = nodal_mass(sy)
    nf = sy.n_free
    shift = sps.diags(np.concatenate([M, np.zeros(sy.m)]))
    lu = sparse_lu(K - sigma * shift)
    H = K.tocsc()[:nf, :nf]
    op = spla.LinearOperator((nf, nf), dtype=float, matvec=lambda x: lu.solve(
        np.concatenate([np.ravel(x), np.zeros(sy.m)]))[:nf])
    lam, V = spla.eigsh(H, k, sps.diags(M), sigma=sigma, which="LM", OPinv=op)
    order = np.argsort(lam)
    full = np.zeros((2 * sy.n_nodes, k))
    full[sy.free] = V[:, order]
    return lam[order], full


def most_negative_mode(state: State3D, rel: float = 0.02):
    """The most negative eigenvalue of the reduced Hessian at ``state`` in the metric of
    :func:`nodal_mass` and its eigenvector, as :func:`lowest_modes` gives them (k = 1);
    None where the reduced Hessian has no negative eigenvalue or an inertia cannot be
    decided.  The eigenvalue is first bracketed by the inertia of K - sigma M (Sylvester:
    the count of eigenvalues below sigma, from the banded LDL^T of the KKT matrix
    shifted on its diagonal), by factors of 4 in sigma and then bisection to ``rel``;
    shift-invert Lanczos at the bracket's lower end then converges in a few steps (at a
    shift far below the spectrum, as in ``lowest_modes(state, k=1, sigma=-1e6)``, the
    shifted eigenvalues cluster and Lanczos needs thousands of solves)."""
    sy = state.system
    _, _, K, _ = sy.evaluate(state.w, state.xfix)
    K = K.tocsc()
    K.sort_indices()
    M = np.concatenate([nodal_mass(sy), np.zeros(sy.m)])
    cols = np.repeat(np.arange(K.shape[1]), np.diff(K.indptr))
    diag = np.flatnonzero(K.indices == cols)  # every diagonal entry is in the pattern
    dm = np.zeros_like(K.data)
    dm[diag] = M[K.indices[diag]]
    band = sy.band()

    def below(sigma: float) -> int:  # eigenvalues below sigma (-1: undetermined)
        neg = band.negative(K.data - sigma * dm)
        return -1 if neg < 0 else neg - sy.m

    n0 = below(0.0)
    if n0 <= 0:
        return None
    hi, lo = 0.0, -1.0
    while True:
        c = below(lo)
        if c < 0:
            return None
        if c == 0:
            break
        hi, lo = lo, 4.0 * lo
        if lo < -1e15:
            return None
    while hi - lo > rel * abs(lo):  # bisection: lo has none below, hi at least one
        mid = 0.5 * (lo + hi)
        c = below(mid)
        if c < 0:
            break
        lo, hi = (mid, hi) if c == 0 else (lo, mid)
    lam, V = lowest_modes(state, k=1, sigma=lo - rel * abs(lo))
    return lam, V


def face_stretches(state: State3D) -> dict:
    """The principal stretches on both faces at every node column: the stretch along
    the face (in the meridional plane), the hoop stretch and the normal one (their
    product is 1), from the Q2 field along the face; keys ``s``, ``inner`` and
    ``outer`` (zeta0 > 0 and < 0), each a dict of arrays ``along``, ``hoop``,
    ``normal``."""
    sy = state.system
    R, Z = state.grid()
    p = sy.params
    vals = sy._geometry(sy.s, p)
    f0s, f0p, k0s, k0p, r = vals[:5]
    c, dc, h, dh = sy.face_map(sy.s, p, vals)
    out = {"s": sy.s}
    for name, j0, tau in (("inner", sy.nJ - 3, 1.0), ("outer", 0, -1.0)):  # (face row: j0 + 1 + tau)
        along, hoop, normal = (np.full(sy.nI, np.nan) for _ in range(3))
        jrow = j0 + (2 if tau > 0 else 0)
        for i in range(sy.nI):
            a = min(i // 2, sy.ns - 1)  # the element along s holding node i
            i0 = 2 * a
            sig = (i - i0) - 1.0
            Ns, dNs = _lagrange(sig)
            ds = sy.s_nodes[a + 1] - sy.s_nodes[a]
            xs = [sum(dNs[q] * F[i0 + q, jrow] for q in range(3)) * 2 / ds for F in (R, Z)]
            xi = sy.xi[jrow]
            z0 = c[i] + xi * h[i]
            A = f0s[i] * (1 - k0s[i] * z0)
            # the stretch of the face curve xi = +-1/2 itself: its intrinsic length element
            # is hypot(A, zeta0') ds (the intrinsic faces tilt where h0 changes), its
            # deformed one |x_s| at fixed xi.  The face being traction free, its normal is
            # a principal direction, so this is a principal stretch
            along[i] = float(np.hypot(*xs) / np.hypot(A, dc[i] + xi * dh[i]))
            if r[i] > 1e-9:
                hoop[i] = R[i, jrow] / (f0p[i] * r[i] * (1 - k0p[i] * z0))
            else:  # on the axis: the hoop stretch equals the meridional one (regularity)
                hoop[i] = along[i]
            normal[i] = 1.0 / (along[i] * hoop[i])
        out[name] = {"along": along, "hoop": hoop, "normal": normal}
    return out
