"""Does the contact pressure converge?  The contact at the end of a trace with contact
(volvox, classical, w = 0.8, k = 0 .. 8, one mesh) on n = 100, 200, 400, 800 (and
--fine: 1600), compared between n and 2n:

* node by node: the pressure (ring force over the node's area) at their common nodes
  over the contact zone of either (max and RMS), and the profile's node-to-node
  oscillation (the mean |second difference| over the zone relative to its mean);
* as a measure: the ring forces of the active gaps at their nodes' s form a force
  distribution along the sheet; its cumulative force C(s) compared by the largest
  difference (Kolmogorov) and by the integral of |C_n - C_2n| over s (Wasserstein-1,
  the norm dual to Lipschitz test functions), and the force-weighted mean s;
* the total contact force.

Each with its observed order log2(e(n, 2n) / e(2n, 4n)).  A Kirchhoff-Love shell
pressed against a surface carries concentrated ring forces where the contact zone
ends (the shear force jumps there), besides a distributed pressure: its contact force
is a measure, which converges in the weak norms, not node by node.

Saves benchmarks/results/contact_pressure.json.  Run from the repository root:

    python benchmarks/contact_pressure.py [--fine] [--w 0.8] [--k 8]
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


def profile(n, w, k):
    import casshell
    from casshell.continuation.contacttrace import contact_solution

    warnings.simplefilter("ignore")
    t = time.perf_counter()
    br = casshell.trace("volvox", "classical", "k", 0, k,
                        params={"w": w}, n=n, levels=1, contact=True,
                        progress=False)
    sol = contact_solution(br, -1)
    p = np.asarray(sol.contact["pressure"], dtype=float)
    s = np.asarray(sol.s)
    gaps = [(float(s[g[1]]), float(g[3])) for g in sol.contact["gaps"]]  # (s of its node,
    return {"n": n, "s": s.tolist(), "pressure": p.tolist(), "gaps": gaps,  # ring force)
            "force": float(sol.contact["force"]), "k": float(br.points[-1].value),
            "seconds": time.perf_counter() - t}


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
    a = ap.parse_args()
    ns = [100, 200, 400, 800] + ([1600] if a.fine else [])
    prof = [profile(n, a.w, a.k) for n in ns]
    diffs = [difference(x, y) for x, y in zip(prof[:-1], prof[1:])]
    for d, x, y in zip(diffs, prof[:-1], prof[1:]):
        d.update(weak_difference(x, y) or {})
    orders = {}
    for key in ("max", "rms", "force", "kolmogorov", "wasserstein1", "centroid"):
        orders[key] = [math.log2(d1[key] / d2[key]) if d1.get(key) and d2.get(key) else None
                       for d1, d2 in zip(diffs[:-1], diffs[1:])]
    out = {"what": f"contact pressure at the end of volvox classical w = {a.w}, k = 0..{a.k}, "
                   f"one mesh, n = {ns}",
           "differences": [{"n": x["n"], "2n": y["n"], **d} for x, y, d in zip(prof, prof[1:], diffs)],
           "orders": orders,
           "oscillation": {p["n"]: oscillation(p) for p in prof},
           "profiles": prof}
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump(out, fh, indent=1)
    print(json.dumps({k: out[k] for k in ("differences", "orders", "oscillation")}, indent=1))


if __name__ == "__main__":
    main()
