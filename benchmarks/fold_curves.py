"""Fold curves of the Volvox scene in (k, w), both models, n = 400: their cost, their cusps
against casshell.critical_width, w* - w0* with its error bar, and their folds against
the folds of one-parameter traces at w = 0.7, 0.8, 0.9 on the same mesh.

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
                "seconds": sec, "points": len(fc.points),
                "w_range": [min(fc.column("value2")), max(fc.column("value2"))],
                "cusp": {"w": c.value2, "error_w": c.error.get("value2"), "k": c.value,
                         "error_k": c.error.get("value"), "d": c.d, "error_d": c.error.get("d"),
                         "w_mesh": c.value2_mesh}}
            if levels == 1:
                agree = []
                for w in (0.7, 0.8, 0.9):
                    br = casshell.trace("volvox", model, "k", 0.0, 12.0, w=w, levels=1,
                                        progress=False)
                    for d, k in fc.folds_at(w):
                        f = min(br.folds, key=lambda f: abs(f.d - d))
                        agree.append({"w": w, "k_curve": k, "k_trace": f.value,
                                      "difference_k": abs(k - f.value), "d": d})
                out["one_parameter_folds"] = agree
            else:
                cusps[model] = c
        cw = casshell.critical_width("volvox", model, progress=False,
                                     bracket=(0.5, 0.65) if model == "classical" else (0.55, 0.7))
        c = cusps[model]
        out["critical_width"] = {"w": cw.w, "error_w": cw.error_estimate["w"],
                                 "difference_to_cusp": abs(cw.w - c.value2),
                                 "within_its_error_bar": abs(cw.w - c.value2) <= cw.error_estimate["w"]}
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
    path = write_results(res, args.out, t0)
    print(f"wrote {path}")
    return res


if __name__ == "__main__":
    main()
