"""The general (non-axisymmetric) energy densities and the node functions of the modes'
second variation.

The densities are the energy models' own (:meth:`casshell.EnergyModel.general_density`:
the classical and large-bending energies in tensorial form, docs/model.md section 7e);
a registered model that defines one is covered.  The node function is the
density at one interior node of the discretisation as a function of the node's *jet*:
the cylindrical components (R, V, Z) of the deformed position at the nodes i-1, i, i+1
and their first and second derivatives in phi, all taken at one phi.  The energy is
invariant under rotations about the axis, so the density at (s_i, phi) is this function
of the jet at phi and does not depend on phi otherwise; about an axisymmetric shape the
jet is the same at every phi (R = r, V = 0, Z = z, no phi-derivatives), so the Hessian of
the density in the jet is one 27 x 27 matrix per node for every m.  A mode's amplitudes
enter the jet linearly, J = J0 + (C cos m phi + S sin m phi) q, so the phi-integral of
the second variation is pi (C^T G C + S^T G S) (2 pi C^T G C for m = 0), exactly: the
phi-dependence is contracted in closed form instead of sampled.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..errors import InputError
from ..jit import compiled
from ..kernels import BufferedFunction

__all__ = ["jet_maps", "node_function", "form_function", "axisymmetric_function", "node", "form",
           "axisymmetric", "general_density", "JET", "AXISYMMETRIC"]

JET = 27  # per node k = 0, 1, 2 (i-1, i, i+1): (R, V, Z, R', V', Z', R'', V'', Z'')


def _density_at_node(density, X, Xp, Xpp, sk, c2, intr, r, t):
    """The density at an interior node from the deformed positions X of the nodes i-1,
    i, i+1 and their phi-derivatives Xp, Xpp (3-vectors): X_s by the one-sided
    differences either side (the two densities averaged), X_ss by the three-point
    second difference (weights c2), X_sphi and X_phiphi likewise."""
    Xss = sum(c2[k] * X[k] for k in range(3))
    Xph, Xphph = Xp[1], Xpp[1]
    dens = 0
    for lo, hi in ((0, 1), (1, 2)):
        inv = 1.0 / (sk[hi] - sk[lo])
        Xs = (X[hi] - X[lo]) * inv
        Xsp = (Xp[hi] - Xp[lo]) * inv
        nrm = ca.cross(Xs, Xph)
        n = nrm / ca.norm_2(nrm)
        a = ca.vertcat(ca.horzcat(ca.dot(Xs, Xs), ca.dot(Xs, Xph)),
                       ca.horzcat(ca.dot(Xs, Xph), ca.dot(Xph, Xph)))
        b = ca.vertcat(ca.horzcat(ca.dot(Xss, n), ca.dot(Xsp, n)),
                       ca.horzcat(ca.dot(Xsp, n), ca.dot(Xphph, n)))
        dens = dens + 0.5 * density(a, b, intr[0], intr[1], intr[2], intr[3], r, t)
    return dens


def _common_symbols():
    return [ca.SX.sym("sk", 3), ca.SX.sym("c2", 3), ca.SX.sym("intr", 4), ca.SX.sym("r"),
            ca.SX.sym("t")]


def jet_expression(density):
    """(density, arguments, names): the density at one interior node (module docstring)
    as an expression of the jet J (:data:`JET` entries: per node k = 0, 1, 2 the
    cylindrical components (R, V, Z), their first and their second phi-derivatives; the
    second derivatives of the outer nodes do not enter), the stencil's arclengths sk,
    the second-difference weights c2, the intrinsic geometry (f0s, f0phi, k0s, k0phi),
    the undeformed radius r and the thickness t.  In the frame (e_r, e_phi, e_z) at phi,
    X = (R, V, Z), X_phi = (R' - V, V' + R, Z') and
    X_phiphi = (R'' - 2 V' - R, V'' + 2 R' - V, Z'')."""
    J = ca.SX.sym("J", JET)
    rest = _common_symbols()
    X, Xp, Xpp = [], [], []
    for k in range(3):
        R, V, Z, R1, V1, Z1, R2, V2, Z2 = ca.vertsplit(J[9 * k:9 * k + 9])
        X.append(ca.vertcat(R, V, Z))
        Xp.append(ca.vertcat(R1 - V, V1 + R, Z1))
        Xpp.append(ca.vertcat(R2 - 2 * V1 - R, V2 + 2 * R1 - V, Z2))
    dens = _density_at_node(density, X, Xp, Xpp, *rest)
    return dens, [J] + rest, ["J", "sk", "c2", "intr", "r", "t"]


def node_function(density, name: str, expression=None) -> ca.Function:
    """The node's density (:func:`jet_expression`, or ``expression`` if already built)
    with its gradient and (dense) Hessian in the jet."""
    dens, args, names = expression or jet_expression(density)
    H, g = ca.hessian(dens, args[0])
    return ca.Function(f"azimuthal_jet_{name}", args, [dens, g, ca.densify(H)], names,
                       ["e", "g", "H"])


AXISYMMETRIC = [9 * k + c for k in range(3) for c in (0, 2)]  # R, Z of the 3 nodes in the jet


def axisymmetric_function(density, name: str, expression=None) -> ca.Function:
    """The node's density with its gradient and Hessian in the six jet entries R, Z of
    the nodes i-1, i, i+1 only (:data:`AXISYMMETRIC`), the rest of the jet zero: what
    Newton on the axisymmetric energy needs, at a fraction of the full Hessian's cost."""
    dens, args, names = expression or jet_expression(density)
    y = ca.SX.sym("y", len(AXISYMMETRIC))
    J = ca.SX.zeros(JET)
    for j, pos in enumerate(AXISYMMETRIC):
        J[pos] = y[j]
    dens = ca.substitute([dens], [args[0]], [J])[0]
    H, g = ca.hessian(dens, y)
    return ca.Function(f"azimuthal_axi_{name}", [y] + args[1:], [dens, g, ca.densify(H)],
                       ["y"] + names[1:], ["e", "g", "H"])


def form_function(density, name: str, expression=None) -> ca.Function:
    """The node's second derivative d^2/de^2 density(J + e dJ) at e = 0 in one direction
    dJ of the jet, by forward over forward differentiation, without forming the
    Hessian: for a rigid motion the perturbations of the strains cancel in each
    difference before they are squared, so this quadratic form measures the discrete
    energy's invariance rather than the rounding of the Hessian (which carries
    eps |H| |dJ|^2)."""
    dens, args, names = expression or jet_expression(density)
    dJ = ca.SX.sym("dJ", JET)
    form = ca.jtimes(ca.jtimes(dens, args[0], dJ), args[0], dJ)
    return ca.Function(f"azimuthal_jet_form_{name}", [dJ] + args, [form], ["dJ"] + names,
                       ["e2"])


def jet_maps(m: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(C, S, weight): a node's jet perturbation by the amplitudes q of its stencil
    (u, v, w at the nodes i-1, i, i+1) in mode m is (C cos m phi + S sin m phi) q, and
    the phi-integral of a quadratic form Q of it is weight (C^T Q C + S^T Q S).  For
    m >= 1, u cos, v sin, w cos (weight pi); for m = 0, u, v (torsion) and w uniform in
    phi (weight 2 pi, S = 0)."""
    C = np.zeros((JET, 9))
    S = np.zeros((JET, 9))
    for k in range(3):
        for c in range(3):
            col, val, d1, d2 = 3 * k + c, 9 * k + c, 9 * k + 3 + c, 9 * k + 6 + c
            if m == 0:
                C[val, col] = 1.0
            elif c == 1:  # v sin(m phi): (sin, m cos, -m^2 sin)
                S[val, col], C[d1, col], S[d2, col] = 1.0, m, -float(m) ** 2
            else:  # u, w cos(m phi): (cos, -m sin, -m^2 cos)
                C[val, col], S[d1, col], C[d2, col] = 1.0, -m, -float(m) ** 2
    return C, S, (2 * math.pi if m == 0 else math.pi)


def reference_node_function(density, name: str) -> ca.Function:
    """The density at one node as a function of the amplitudes q (9: u, v, w at the
    nodes i-1, i, i+1) at one phi, with its gradient and Hessian in q, the positions
    written out in Cartesian components at that phi: the direct route (sampled in phi
    by the trapezoidal rule on 2m + 4 points, which integrates the second variation's
    trigonometric polynomials exactly), kept as an independent check of the jet's
    closed-form phi-integral.  Arguments q, base ((r, z) of the three nodes), sk, c2,
    intr, r, t, phi, m, torsion (1: v uniform in phi, m = 0)."""
    q = ca.SX.sym("q", 9)
    base = ca.SX.sym("base", 6)
    rest = _common_symbols()
    phi, m, torsion = ca.SX.sym("phi"), ca.SX.sym("m"), ca.SX.sym("torsion")
    cu = ca.cos(m * phi)
    cv = torsion + (1 - torsion) * ca.sin(m * phi)
    X, Xp, Xpp = [], [], []
    for k in range(3):
        R = base[2 * k] + q[3 * k] * cu
        V = q[3 * k + 1] * cv
        Z = base[2 * k + 1] + q[3 * k + 2] * cu
        Xk = ca.vertcat(R * ca.cos(phi) - V * ca.sin(phi), R * ca.sin(phi) + V * ca.cos(phi), Z)
        Xpk = ca.jacobian(Xk, phi)
        X.append(Xk)
        Xp.append(Xpk)
        Xpp.append(ca.jacobian(Xpk, phi))
    dens = _density_at_node(density, X, Xp, Xpp, *rest)
    H, g = ca.hessian(dens, q)
    return ca.Function(f"azimuthal_node_{name}", [q, base] + rest + [phi, m, torsion],
                       [dens, g, H])


_FUNCTIONS: dict = {}  # (kind, model, size) -> the compiled map, called through buffers


def general_density(model):
    """A model's general density (:meth:`casshell.EnergyModel.general_density`); raises
    InputError for a model without one."""
    if not model.has_general_density:
        raise InputError(f"model {model.name!r} defines no non-axisymmetric density "
                         f"(EnergyModel.general_density): its stability against azimuthal "
                         f"modes cannot be examined")
    return model.general_density


def _mapped(kind: str, model, size: int):
    key = (kind, model.name, id(model), size)
    if key not in _FUNCTIONS:
        base = (kind, model.name, id(model))
        if base not in _FUNCTIONS:  # the node function, compiled once per machine
            build = {"node": node_function, "form": form_function,
                     "axisymmetric": axisymmetric_function}[kind]
            name = "".join(ch if ch.isalnum() else "_" for ch in model.name)
            expr = ("expression", model.name, id(model))  # (built once for the three;
            if expr not in _FUNCTIONS:  # the model kept with it, so that its id stays its)
                _FUNCTIONS[expr] = (model, jet_expression(general_density(model)))
            _FUNCTIONS[base] = compiled(build(None, name, _FUNCTIONS[expr][1]),
                                        optimise="-O1")  # (megabytes of C: jit.compiled)
        _FUNCTIONS[key] = BufferedFunction(_FUNCTIONS[base].map(size))
    return _FUNCTIONS[key]


def node(model, size: int):
    """The node function (:func:`node_function`) of ``model``'s general density mapped
    over ``size`` nodes: compiled once per machine (:func:`casshell.jit.compiled`;
    interpreted without a compiler), called through buffers."""
    return _mapped("node", model, size)


def axisymmetric(model, size: int):
    """The axisymmetric node function (:func:`axisymmetric_function`) mapped over
    ``size`` nodes, like :func:`node`."""
    return _mapped("axisymmetric", model, size)


def form(model, size: int):
    """The quadratic form's node function (:func:`form_function`) mapped over ``size``
    columns, like :func:`node`."""
    return _mapped("form", model, size)
