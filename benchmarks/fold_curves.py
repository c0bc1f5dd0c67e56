"""Fold curves of the Volvox scene in (k, w), both models, n = 400: their cost, their cusps
against casshell.critical_width, w* - w0* with its error bar, and their folds against
the folds of one-parameter traces at w = 0.7, 0.8, 0.9 on the same mesh; the Maxwell
curves (cost, and against the Maxwell points of those traces); the cusps as the
thickness t varies from 0.05 to 0.25 (cost, and against cusps located afresh).

Run:  python benchmarks/fold_curves.py [--out FILE]
Writes benchmarks/results/fold_curves.json.
"""
import argparse
import sys
import time
from pathlib import Path

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import casshell  # noqa: E402
from accuracy import machine_info, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
MODELS = ("classical", "large-bending")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(RESULTS / "fold_curves.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = {"machine": machine_info(), "models": {}}
    cusps = {}
    for model in MODELS:
        out = {}
        for levels in (3, 1):
            casshell.fold_curve("volvox", model, levels=levels, lo=0.55, hi=0.9)  # warm
            t = time.perf_counter()
            fc = casshell.fold_curve("volvox", model, levels=levels, lo=0.55, hi=0.9)
            sec = time.perf_counter() - t
            c = fc.cusp
            out[f"levels_{levels}"] = {
                "seconds": sec, "points": len(fc.points), "pieces": fc.pieces, "ends": fc.ends,
                "w_range": [min(fc.column("value2")), max(fc.column("value2"))],
                "cusp": {"w": c.value2, "error_w": c.error.get("value2"), "k": c.value,
                         "error_k": c.error.get("value"), "d": c.d, "error_d": c.error.get("d"),
                         "w_mesh": c.value2_mesh}}
            if levels == 1:
                agree = []
                for w in (0.7, 0.8, 0.9):
                    br = casshell.trace("volvox", model, "k", 0.0, 12.0, params={"w": w}, levels=1,
                                        progress=False, contact=False)
                    on_curve = fc.folds_at(w)  # every fold of the trace is on a curve
                    for f in br.folds:
                        d, k = min(on_curve, key=lambda q: abs(q[0] - f.d))
                        agree.append({"w": w, "k_curve": k, "k_trace": f.value,
                                      "difference_k": abs(k - f.value), "d": d,
                                      "curve_folds_at_w": len(on_curve)})
                out["one_parameter_folds"] = agree
            else:
                cusps[model] = c
        cw = casshell.critical_width("volvox", model, progress=False,
                                     bracket=(0.5, 0.65) if model == "classical" else (0.55, 0.7))
        c = cusps[model]
        out["critical_width"] = {"w": cw.w, "error_w": cw.error_estimate["w"],
                                 "difference_to_cusp": abs(cw.w - c.value2),
                                 "within_its_error_bar": abs(cw.w - c.value2) <= cw.error_estimate["w"]}
        t = time.perf_counter()
        mc = casshell.maxwell_curve("volvox", model, levels=3, lo=0.5, hi=0.9)
        sec = time.perf_counter() - t
        agree = []
        for w in (0.7, 0.8, 0.9):
            p = min(mc.points, key=lambda q: abs(q.value2 - w))
            br = casshell.trace("volvox", model, "k", 0.0, 12.0, params={"w": p.value2}, levels=1,
                                progress=False, contact=False)
            m = casshell.maxwell_points(br)[0]
            agree.append({"w": p.value2, "k_curve_mesh": p.value_mesh, "k_trace": m.value,
                          "difference_k": abs(p.value_mesh - m.value), "k": p.value,
                          "error_k": p.error.get("value")})
        out["maxwell_curve"] = {"seconds": sec, "points": len(mc.points), "ends": mc.ends,
                                "lowest": mc.points[0].to_dict("k", "w"),
                                "against_traces": agree}
        print(f"   Maxwell curve {sec:.2f} s, {len(mc.points)} points, ends {mc.ends}")
        for a in agree:
            print(f"   w = {a['w']:.2f}: Maxwell k {a['k_curve_mesh']:.10f} vs trace "
                  f"{a['k_trace']:.10f} (difference {a['difference_k']:.1e}); extrapolated "
                  f"{a['k']:.8f} +- {a['error_k']:.1e}")
        t = time.perf_counter()
        cc = casshell.cusp_curve("volvox", model, levels=3)
        sec = time.perf_counter() - t
        checks = []
        for tv in (0.1, 0.25):
            if tv in cc.values and cc.cusps[cc.values.index(tv)] is not None:
                fresh = casshell.fold_curve("volvox", model, levels=3, hi=0.8, params={"t": tv},
                                            others=False).cusp
                got = cc.cusps[cc.values.index(tv)]
                checks.append({"t": tv, "w_continued": got.value2, "w_fresh": fresh.value2,
                               "difference": abs(got.value2 - fresh.value2),
                               "error_w": got.error.get("value2")})
        out["cusp_in_t"] = {"seconds": sec, **{k: v for k, v in cc.summary().items()
                                               if k in ("cusps", "ends")}, "against_fresh": checks}
        print(f"   cusp in t: {sec:.2f} s; ends {cc.ends}")
        for v, q in zip(cc.values, cc.cusps):
            print(f"     t = {v:g}: " + ("-" if q is None else
                  f"w = {q.value2:.7f} +- {q.error.get('value2'):.1e}, k = {q.value:.5f}"))
        for q in checks:
            print(f"     t = {q['t']}: continued {q['w_continued']:.9f} vs fresh "
                  f"{q['w_fresh']:.9f} ({q['difference']:.1e})")
        res["models"][model] = out
        print(f"{model}: fold curve {out['levels_3']['seconds']:.2f} s (3 meshes, "
              f"{out['levels_3']['points']} points, w {out['levels_3']['w_range']}), "
              f"{out['levels_1']['seconds']:.2f} s (1 mesh); cusp w = {c.value2:.8f} +- "
              f"{c.error.get('value2'):.1e}, k = {c.value:.6f}; critical_width "
              f"{cw.w:.8f} +- {cw.error_estimate['w']:.1e}")
        for a in out["one_parameter_folds"]:
            print(f"   w = {a['w']}: fold k {a['k_curve']:.10f} vs trace {a['k_trace']:.10f} "
                  f"(difference {a['difference_k']:.1e})")
    a, b = cusps["large-bending"], cusps["classical"]
    diff = a.value2 - b.value2
    bar = a.error.get("value2") + b.error.get("value2")
    res["w_star_minus_w0_star"] = {"value": diff, "error": bar}
    print(f"w* - w0* = {diff:.8f} +- {bar:.1e}")
    lb = {q["t"]: q for q in res["models"]["large-bending"]["cusp_in_t"]["cusps"] if "w" in q}
    cl = {q["t"]: q for q in res["models"]["classical"]["cusp_in_t"]["cusps"] if "w" in q}
    res["difference_in_t"] = [{"t": tv, "w_star_minus_w0_star": lb[tv]["w"] - cl[tv]["w"],
                               "error": (lb[tv]["error"]["w"] or 0) + (cl[tv]["error"]["w"] or 0)}
                              for tv in sorted(set(lb) & set(cl))]
    for q in res["difference_in_t"]:
        print(f"   t = {q['t']:g}: w* - w0* = {q['w_star_minus_w0_star']:.7f} +- {q['error']:.1e}")
    path = write_results(res, args.out, t0)
    print(f"wrote {path}")
    return res


if __name__ == "__main__":
    main()
