"""A custom scene in a few lines: a hemispherical cap with a free edge and a band of
wedge-shaped cells, solved with both energy models.

Run:  python examples/custom_scene.py
"""
import math

import casadi as ca

import casshell


def midline(s):  # unit hemisphere from the pole (s = 0) to the equator (s = pi/2)
    return ca.sin(s), -ca.cos(s), s


def intrinsic(s, p):  # a smoothed band of intrinsic curvature kb around s = sb
    band = 0.5 * (ca.tanh((s - p["sb"] + 0.1) / 0.03) - ca.tanh((s - p["sb"] - 0.1) / 0.03))
    k0s = 1 + (p["kb"] - 1) * band
    return 1 + 0 * s, 1 + 0 * s, k0s, 1 + 0 * s


cap = casshell.Scene(
    name="cap", length=math.pi / 2, midline=midline, intrinsic=intrinsic,
    params=(casshell.Param("t", 0.1, "thickness", lower=0),
            casshell.Param("kb", -3.0, "curvature of the band"),
            casshell.Param("sb", 0.8, "centre of the band", lower=0.1, upper=1.4)),
    ends=(casshell.POLE, casshell.FREE),
    features=lambda p: [(p["sb"] - 0.1, 0.03), (p["sb"] + 0.1, 0.03)],
)

if __name__ == "__main__":
    for model in ("classical", "large-bending"):
        sol = casshell.solve(cap, model, n=400, params={"kb": -3.0})
        print(sol)
