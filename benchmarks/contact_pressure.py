"""Does the contact pressure converge?  The contact at the end of a trace with contact
(volvox, classical, w = 0.8, k = 0 .. 8, one mesh) on n = 100, 200, 400, 800 (and
--fine: 1600), compared between n and 2n:

* the pressure as casshell reports it (``Solution.contact["pressure"]``): the ring
  forces smoothed by a Gaussian in s of width ``PRESSURE_WIDTH`` (0.02), and of widths
  0.01 and 0.04 besides; at the common nodes over the contact zone (where either
  exceeds 1e-3 of its largest value), the largest difference and the L2 norm of the
  difference over the zone (the trapezoid rule on the coarser mesh), relative to the
  largest pressure;
* node by node: each node's ring force over its area (``nodal_pressure``) at their
  common nodes (max and RMS), and the profile's node-to-node oscillation (the mean
  |second difference| over the zone relative to its mean);
* as a measure: the ring forces of the active gaps at their nodes' s form a force
  distribution along the sheet; its cumulative force C(s) compared by the largest
  difference (Kolmogorov) and by the integral of |C_n - C_2n| over s (Wasserstein-1),
  and the force-weighted mean s;
* the total contact force, d and E.

Each with its observed order log2(e(n, 2n) / e(2n, 4n)).  A Kirchhoff-Love shell
pressed against another carries concentrated ring forces where the contact zone
ends (the shear force jumps there), besides a small distributed pressure: its contact
force is a measure, and the nodes collocation puts it on change with the mesh.  Tested
against a fixed smooth kernel it converges; node by node it does not.

Saves benchmarks/results/contact_pressure.json.  Run from the repository root:

    python benchmarks/contact_pressure.py [--fine] [--w 0.8] [--k 8] [--model classical]
        [--out benchmarks/results/contact_pressure.json]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "contact_pressure.json")


WIDTHS = (0.01, 0.02, 0.04)


def profile(n, w, k, model="classical"):
    import casshell
    from casshell.continuation.contacttrace import contact_solution

    warnings.simplefilter("ignore")
    t = time.perf_counter()
    br = casshell.trace("volvox", model, "k", 0, k,
                        params={"w": w}, n=n, levels=1, contact=True,
                        progress=False)
    sol = contact_solution(br, -1)
    s = np.asarray(sol.s)
    gaps = [(float(s[g[1]]), float(g[3])) for g in sol.contact["gaps"]]  # (s of its node,
    return {"n": n, "s": s.tolist(), "rt": np.asarray(sol.rt).tolist(),  # ring force)
            "zt": np.asarray(sol.zt).tolist(),
            "pressure": np.asarray(sol.contact["nodal_pressure"], dtype=float).tolist(),
            "smoothed": np.asarray(sol.contact["pressure"], dtype=float).tolist(),
            "pressure_width": sol.contact["pressure_width"], "gaps": gaps,
            "force": float(sol.contact["force"]), "d": float(sol.d), "energy": float(sol.energy),
            "k": float(br.points[-1].value), "complete": bool(br.complete),
            "stopped": br.stopped, "seconds": time.perf_counter() - t}


def smoothed_difference(a, b, width):
    """The smoothed pressures of a (n) and b (2n) at width ``width`` compared at the
    common nodes over the contact zone: the largest difference and the L2 norm of the
    difference over the zone (trapezoid rule on a's nodes), both relative to b's
    largest pressure."""
    from casshell.discrete.contact import smoothed_pressure

    def p(x):
        g = np.asarray(x["gaps"], dtype=float).reshape(-1, 2)
        return smoothed_pressure(np.asarray(x["s"]), np.asarray(x["rt"]), np.asarray(x["zt"]),
                                 g[:, 0], g[:, 1], width)

    sa, sb = np.asarray(a["s"]), np.asarray(b["s"])
    pa, pb = p(a), p(b)
    j = np.clip(np.searchsorted(sb, sa), 0, len(sb) - 1)
    common = np.abs(sb[j] - sa) <= 1e-12 * max(1.0, float(sb[-1]))
    ia, ib = np.flatnonzero(common), j[common]
    scale = float(np.max(pb))
    zone = (pa[ia] > 1e-3 * scale) | (pb[ib] > 1e-3 * scale)
    d = (pa[ia] - pb[ib])[zone]
    sz = sa[ia][zone]
    l2 = float(np.sqrt(np.trapezoid(d**2, sz))) if len(d) > 1 else 0.0
    return {"width": width, "zone_nodes": int(zone.sum()),
            "zone": [float(sz[0]), float(sz[-1])] if len(sz) else None,
            "max_relative": float(np.max(np.abs(d))) / scale if len(d) else 0.0,
            "l2_relative": l2 / scale, "largest": scale}


def difference(a, b):
    """Max and RMS of the pressure difference at the common nodes of a (n) and b (2n),
    over the nodes where either presses."""
    sa, sb = np.asarray(a["s"]), np.asarray(b["s"])
    pa, pb = np.asarray(a["pressure"]), np.asarray(b["pressure"])
    j = np.searchsorted(sb, sa)
    j = np.clip(j, 0, len(sb) - 1)
    common = np.abs(sb[j] - sa) <= 1e-12 * max(1.0, float(sb[-1]))
    ia, ib = np.flatnonzero(common), j[common]
    zone = (pa[ia] > 0) | (pb[ib] > 0)
    d = pa[ia][zone] - pb[ib][zone]
    scale = float(np.max(np.abs(pb)))
    return {"common_nodes": int(len(ia)), "zone_nodes": int(zone.sum()),
            "max": float(np.max(np.abs(d))) if len(d) else 0.0,
            "rms": float(np.sqrt(np.mean(d**2))) if len(d) else 0.0,
            "max_relative": float(np.max(np.abs(d)) / scale) if len(d) and scale else 0.0,
            "force": abs(a["force"] - b["force"])}


def cumulative(a):
    """The force distribution along s as a step function: (breakpoints, C) with C the
    ring force of the gaps at nodes s <= each breakpoint (sorted)."""
    g = sorted(a["gaps"])
    return np.array([x for x, _ in g]), np.cumsum([f for _, f in g])


def weak_difference(a, b):
    """Distances between the force distributions of a and b as measures along s: the
    largest difference of their cumulative forces (Kolmogorov) and its integral over s
    (Wasserstein-1, the norm dual to Lipschitz test functions: it converges where the
    force is a measure, point forces at the zone's ends included), and the difference
    of the force-weighted mean s (the centroid of the contact)."""
    xa, ca = cumulative(a)
    xb, cb = cumulative(b)
    if not len(xa) or not len(xb):
        return None
    x = np.union1d(xa, xb)

    def at(xs, cs, q):
        i = np.searchsorted(xs, q, side="right") - 1
        return np.where(i >= 0, cs[np.clip(i, 0, None)], 0.0)

    da = at(xa, ca, x) - at(xb, cb, x)
    w1 = float(np.sum(np.abs(da[:-1]) * np.diff(x)))
    ma = sum(s * f for s, f in a["gaps"]) / sum(f for _, f in a["gaps"])
    mb = sum(s * f for s, f in b["gaps"]) / sum(f for _, f in b["gaps"])
    return {"kolmogorov": float(np.max(np.abs(da))), "wasserstein1": w1,
            "centroid": abs(ma - mb), "zone": [float(min(xa[0], xb[0])), float(max(xa[-1], xb[-1]))]}


def oscillation(a):
    p = np.asarray(a["pressure"])
    idx = np.flatnonzero(p > 0)
    if len(idx) < 3:
        return None
    zone = p[idx[0]:idx[-1] + 1]
    return float(np.mean(np.abs(np.diff(zone, 2))) / max(np.mean(zone), 1e-300))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fine", action="store_true")
    ap.add_argument("--w", type=float, default=0.8)
    ap.add_argument("--k", type=float, default=8.0)
    ap.add_argument("--model", default="classical")
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args()
    ns = [100, 200, 400, 800] + ([1600] if a.fine else [])
    prof = [profile(n, a.w, a.k, a.model) for n in ns]
    for p in prof:
        if not p["complete"]:
            print(f"n = {p['n']}: the trace stopped at k = {p['k']:.6g} ({p['stopped']}): "
                  "its profile is not at the asked k")
    diffs = [difference(x, y) for x, y in zip(prof[:-1], prof[1:])]
    for d, x, y in zip(diffs, prof[:-1], prof[1:]):
        d.update(weak_difference(x, y) or {})
        d["d"] = abs(x["d"] - y["d"])
        d["energy"] = abs(x["energy"] - y["energy"])
        d["smoothed"] = {str(wd): smoothed_difference(x, y, wd) for wd in WIDTHS}

    def order(key, sub=None):
        def get(d):
            return d["smoothed"][str(sub[0])][sub[1]] if sub else d.get(key)
        return [math.log2(get(d1) / get(d2)) if get(d1) and get(d2) else None
                for d1, d2 in zip(diffs[:-1], diffs[1:])]

    orders = {key: order(key) for key in ("max", "rms", "force", "kolmogorov", "wasserstein1",
                                          "centroid", "d", "energy")}
    for wd in WIDTHS:
        for what in ("max_relative", "l2_relative"):
            orders[f"smoothed {wd:g} {what}"] = order(None, (wd, what))
    out = {"what": f"contact pressure at the end of volvox {a.model} w = {a.w}, k = 0..{a.k}, "
                   f"one mesh, n = {ns}",
           "differences": [{"n": x["n"], "2n": y["n"], **d} for x, y, d in zip(prof, prof[1:], diffs)],
           "orders": orders,
           "oscillation": {p["n"]: oscillation(p) for p in prof},
           "seconds": {p["n"]: p["seconds"] for p in prof},
           "profiles": prof}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(out, fh, indent=1)
    rows = [("smoothed p (0.02), max / largest", lambda d: d["smoothed"]["0.02"]["max_relative"]),
            ("smoothed p (0.02), L2 / largest", lambda d: d["smoothed"]["0.02"]["l2_relative"]),
            ("smoothed p (0.01), max / largest", lambda d: d["smoothed"]["0.01"]["max_relative"]),
            ("smoothed p (0.04), max / largest", lambda d: d["smoothed"]["0.04"]["max_relative"]),
            ("nodal p, max / largest", lambda d: d["max_relative"]),
            ("Wasserstein-1", lambda d: d.get("wasserstein1")),
            ("total force", lambda d: d["force"]), ("d", lambda d: d["d"]),
            ("E", lambda d: d["energy"])]
    print("n -> 2n:".ljust(36) + "".join(f"{x['n']}/{y['n']}".rjust(11) for x, y in zip(prof, prof[1:])))
    for name, get in rows:
        vals = [get(d) for d in diffs]
        print(name.ljust(36) + "".join(("-" if v is None else f"{v:.2e}").rjust(11) for v in vals)
              + "   orders " + " ".join("-" if (u is None or v is None or not u or not v)
                                         else f"{math.log2(u / v):.2f}"
                                         for u, v in zip(vals[:-1], vals[1:])))
    print("seconds per trace: " + ", ".join(f"n = {p['n']}: {p['seconds']:.1f}" for p in prof))


if __name__ == "__main__":
    main()
