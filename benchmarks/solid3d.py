"""The shell theories against the axisymmetric 3D incompressible neo-Hookean body.

1. Convergence of the 3D solver along and across the shell: the sphere against its
   radial solution by quadrature (f = 0.9, k0 = 1), Volvox (k = 2, w = 0.2) against
   its finest mesh; observed orders from successive halvings.
2. The small-strain limit (fp = 0.97, k = 1.5, w = 0.2; t = 0.15, 0.075, 0.0375): both
   theories must tend to 3D as t -> 0; observed orders.  Then the comparison at
   (k = 2, w = 0.2), t = 0.15: d, E and midlines of both theories
   against 3D, and the faces' convention (intrinsic against undeformed faces).
3. The error of each theory against t at fixed eta (t = 0.15, 0.075, 0.0375 with
   k = 2, 4, 8) at w = 0.2 and w = 0.5, with observed orders.
4. The error against eta at t = 0.15, w = 0.2 (k up to the constriction limit 8.53),
   where 3D states exist and are stable.
5. Along k at w = 0.5, 0.7 and 0.9: the 3D states on several meshes, the onset of
   their instability (inertia of the saddle-point system) and where the compressed
   face reaches the creasing stretch, against the shell theories' d and their folds
   (the jumps).
6. The time of one point at the comparison's resolution.

Run:  python benchmarks/solid3d.py [--quick]
Writes benchmarks/results/solid3d.json and solid3d.png.
"""
import argparse
import json
import math
import sys
import time
from pathlib import Path

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import numpy as np  # noqa: E402

import casshell  # noqa: E402
from accuracy import machine_info  # noqa: E402
from casshell.solid import solve3d, sphere_reference, trace3d  # noqa: E402
from casshell.solid.api import error_row, shell_curves  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def _orders(errors):
    return [math.log2(a / b) if a > 0 and b > 0 else None for a, b in zip(errors, errors[1:])]


def sphere_convergence(along=(16, 32, 64, 128), across=(1, 2, 4, 8)):
    from casshell.problem.scenes.sphere import sphere
    from casshell.solid.solve import equilibrium, shell_start
    from casshell.solid.system import SolidSystem

    t, f, k0 = 0.15, 0.9, 1.0
    ref = sphere_reference(t, f, k0)

    def run(ns, nz):
        sy = SolidSystem(sphere, np.linspace(0, math.pi, ns + 1), nz, pressure="P1disc")
        sy.set_params(sphere.resolve({"t": t, "f": f, "k0": k0}))
        s = np.linspace(0, math.pi, 401)
        rm = ref["rho_mid"]
        st = equilibrium(sy, shell_start(sy, s, rm * np.sin(s), -rm * np.cos(s) + 1 - rm, s))
        return {"ns": ns, "nz": nz, "energy_error": abs(st.energy - ref["energy"]) / ref["energy"],
                "d_error": abs(st.d - ref["d"]), "n_negative": st.n_negative}

    a = [run(ns, 8) for ns in along]
    b = [run(256, nz) for nz in across]
    out = {"reference": ref, "along": a, "across": b}
    for key, rows in (("along", a), ("across", b)):
        out[key + "_orders"] = {q: _orders([r[q] for r in rows]) for q in ("energy_error", "d_error")}
    return out


def volvox_convergence(along=(64, 128, 256, 512), across=(2, 4, 8, 16)):
    rows_a = [solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=ns, nz=8, error_estimate=False)
              for ns in along]
    rows_b = [solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=256, nz=nz, error_estimate=False)
              for nz in across]

    def table(rows):
        best = rows[-1]
        out = [{"ns": r.ns, "nz": r.nz, "d": r.d, "energy": r.energy, "seconds": r.seconds,
                "d_change": abs(r.d - best.d), "energy_change": abs(r.energy - best.energy)}
               for r in rows]
        # observed orders from three successive meshes: log2 |v1 - v2| / |v2 - v3|
        orders = {}
        for q in ("d", "energy"):
            v = [getattr(r, q) for r in rows]
            orders[q] = [math.log2(abs(v[i] - v[i + 1]) / abs(v[i + 1] - v[i + 2]))
                         if abs(v[i + 1] - v[i + 2]) > 0 else None for i in range(len(v) - 2)]
        return {"rows": out, "orders": orders}

    return {"along": table(rows_a), "across": table(rows_b)}


def comparison(k, w, t=0.15, faces=True, **extra):
    r = solve3d("volvox", params={"k": k, "w": w, "t": t, **extra})
    out = {"k": k, "w": w, **error_row(r)}
    if faces:
        u = solve3d("volvox", params={"k": k, "w": w, "t": t}, faces="undeformed")
        out["undeformed_faces"] = {"d": u.d, "d_error": u.error["d"], "energy": u.energy,
                                   "d_change": u.d - r.d}
    return out


def along_k(w, meshes, k0, k1, step):
    traces = []
    for ns, nz in meshes:
        tr = trace3d("volvox", "large-bending", "k", k0, k1, step, n=ns, params={"w": w}, nz=nz,
                     tol=2e-3)
        traces.append({"ns": ns, "nz": nz, **tr.to_dict()})
        o, c = tr.onset, tr.crease
        print(f"  w = {w}, {ns} x {nz}: onset {o['value'] if o else None}, crease "
              f"{c['value'] if c else None} ({tr.seconds:.0f} s; {tr.stopped})", flush=True)
    return {"w": w, "traces": traces, "shells": shell_curves("volvox", {"w": w}, k1, progress=False)}


def figure(out, path):
    from casshell.viz.branches import save
    from casshell.viz.solid import shell_errors_figure

    save(shell_errors_figure(out["eta"], out["thickness"], out["along_k"]), path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer meshes and points")
    ap.add_argument("--out", default=str(RESULTS / "solid3d.json"))
    args = ap.parse_args(argv)
    out = {"machine": machine_info()}
    t0 = time.perf_counter()
    out["sphere"] = sphere_convergence(*(((16, 32, 64), (1, 2, 4)) if args.quick else ()))
    print("sphere convergence:", json.dumps({k: out["sphere"][k] for k in ("along_orders", "across_orders")}),
          flush=True)
    out["volvox_convergence"] = volvox_convergence(*(((64, 128, 256), (2, 4, 8)) if args.quick else ()))
    print("volvox convergence:", json.dumps({k: v["orders"] for k, v in out["volvox_convergence"].items()}),
          flush=True)
    out["limit"] = [comparison(1.5, 0.2, t, faces=False, fp=0.97) for t in (0.15, 0.075, 0.0375)]
    for m in ("classical", "large-bending"):
        for q in ("d_error", "energy_error_rel"):
            print(f"limit, {m} {q}:", [f"{r[m][q]:+.2e}" for r in out["limit"]], "orders",
                  _orders([abs(r[m][q]) for r in out["limit"]]), flush=True)
    out["comparison"] = comparison(2.0, 0.2)
    print("comparison:", json.dumps(out["comparison"]), flush=True)
    out["thickness"] = {}
    for w in (0.2, 0.5):
        rows = []
        for t, k in ((0.15, 2.0), (0.075, 4.0), (0.0375, 8.0)):
            rows.append(comparison(k, w, t, faces=False))
            r = rows[-1]
            print(f"  w = {w} t = {t} k = {k}: stable {r['stable']}, d3 {r['d3']:.6f}; classical "
                  f"{r['classical']['d_error']:+.2e}, large-bending {r['large-bending']['d_error']:+.2e}",
                  flush=True)
        out["thickness"][str(w)] = rows
    out["eta"] = []
    for k in ((1.0, 4.0, 7.0) if args.quick else (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)):
        try:
            r = comparison(k, 0.2, faces=False)
        except casshell.errors.CasshellError as exc:
            print(f"  eta: k = {k}: {exc}", flush=True)
            continue
        out["eta"].append(r)
        print(f"  eta {r['max_abs_eta']:.3f} (k = {k}): stable {r['stable']}, stretch "
              f"{r['smallest_stretch']:.3f}; classical {r['classical']['d_error']:+.2e}, "
              f"large-bending {r['large-bending']['d_error']:+.2e}", flush=True)
    meshes = ((128, 4), (256, 8)) if args.quick else ((128, 4), (256, 4), (256, 8), (512, 8), (256, 16))
    out["along_k"] = [along_k(0.5, meshes, 2.0, 5.0, 0.25)]
    for w in (() if args.quick else (0.7, 0.9)):
        out["along_k"].append(along_k(w, ((256, 8),), 1.0, 6.5, 0.25))
    t1 = time.perf_counter()
    r = solve3d("volvox", params={"k": 2.0, "w": 0.2})
    out["one_point_seconds"] = time.perf_counter() - t1
    out["total_seconds"] = time.perf_counter() - t0
    print(f"one point at {r.ns} x {r.nz} with error bars: {out['one_point_seconds']:.1f} s", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    from casshell.results import to_json

    Path(args.out).write_text(to_json(out))
    figure(out, Path(args.out).with_suffix(".png"))
    print("wrote", args.out, "and", Path(args.out).with_suffix(".png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
