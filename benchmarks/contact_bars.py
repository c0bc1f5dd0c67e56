"""Do the error bars of results with contact cover their error?  For Volvox cases in
contact (both models), the trace with contact from k = 0 (one mesh each) on n = 100,
200, 400 and 1600; at n = 400:

* a solve's d and E at the end (``solve(..., contact=True)`` is the end of this trace):
  the bar from n/2 alone (``"contact-2"``, |v(400) - v(200)|) and from n/2 and n/4
  (``"contact-3"``, the larger of |v(400) - v(200)| and |v(200) - v(100)|), against the
  error |v(400) - v(1600)|;
* the folds and the first contact of a trace with ``levels=2`` (the bar |v(400) -
  v(200)|) against |v(400) - v(1600)|, where the four meshes have the same folds.

The n = 1600 values have errors of their own (about 16 times smaller for a second-order
quantity, irregular for d with contact), so an error/bar ratio near 1 is not decided.
Saves benchmarks/results/contact_bars.json.  Run from the repository root:

    python benchmarks/contact_bars.py [--quick] [--out FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "contact_bars.json")
CASES = (("classical", 0.8, 6.0), ("classical", 0.8, 8.0), ("classical", 0.9, 10.0),
         ("classical", 0.9, 12.0), ("large-bending", 0.8, 8.0), ("large-bending", 0.9, 12.0))
MESHES = (100, 200, 400, 1600)


def run(model, w, k, n):
    import casshell

    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        br = casshell.trace("volvox", model, "k", 0.0, k, params={"w": w}, n=n, levels=1,
                            contact=True, progress=False)
    first = next((e for e in br.contact["events"] if e["kind"] == "contact"), None)
    end = br.points[-1]
    return {"n": n, "complete": br.complete, "k_end": end.value, "d": end.d, "energy": end.energy,
            "in_contact": br.contact["points"][-1]["in_contact"],
            "folds": [[f.value, f.d] for f in br.folds],
            "first_contact": None if first is None else [first["value"], first["d"]],
            "seconds": time.perf_counter() - t}


def ratios(r):
    """error / bar of the n = 400 values (module docstring)."""
    a, b, c, ref = (r[str(n)] for n in MESHES)  # 100, 200, 400, 1600
    out = {}
    for key in ("d", "energy"):
        err = abs(c[key] - ref[key])
        bar2 = abs(c[key] - b[key])
        bar3 = max(bar2, abs(b[key] - a[key]))
        out[key] = {"error": err, "bar_contact2": bar2, "bar_contact3": bar3,
                    "error_over_bar2": err / bar2 if bar2 else None,
                    "error_over_bar3": err / bar3 if bar3 else None}
    if len({len(x["folds"]) for x in (a, b, c, ref)}) == 1:
        out["folds"] = [{"k_error": abs(fc[0] - fr[0]), "k_bar": abs(fc[0] - fb[0]),
                         "d_error": abs(fc[1] - fr[1]), "d_bar": abs(fc[1] - fb[1])}
                        for fb, fc, fr in zip(b["folds"], c["folds"], ref["folds"])]
    if all(x["first_contact"] for x in (b, c, ref)):
        out["first_contact"] = {
            "k_error": abs(c["first_contact"][0] - ref["first_contact"][0]),
            "k_bar": abs(c["first_contact"][0] - b["first_contact"][0])}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="the first two cases only")
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args()
    cases = CASES[:2] if a.quick else CASES
    res = []
    for model, w, k in cases:
        r = {str(n): run(model, w, k, n) for n in MESHES}
        row = {"model": model, "w": w, "k": k, "runs": r}
        if all(x["complete"] for x in r.values()):
            row["at_400"] = ratios(r)
        res.append(row)
        q = row.get("at_400")
        if q:
            print(f"{model:14s} w={w:g} k={k:g}: d error {q['d']['error']:.2e}, bar n/2 "
                  f"{q['d']['bar_contact2']:.2e} (x{q['d']['error_over_bar2'] or 0:.2f}), "
                  f"bar n/2,n/4 {q['d']['bar_contact3']:.2e} (x{q['d']['error_over_bar3'] or 0:.2f}); "
                  f"E error {q['energy']['error']:.2e}, bars {q['energy']['bar_contact2']:.2e} / "
                  f"{q['energy']['bar_contact3']:.2e}"
                  + "".join(f"; fold k error {f['k_error']:.2e} bar {f['k_bar']:.2e}"
                            for f in q.get("folds", []))
                  + ("" if "first_contact" not in q else
                     f"; first contact k error {q['first_contact']['k_error']:.2e} bar "
                     f"{q['first_contact']['k_bar']:.2e}"), flush=True)
        else:
            print(f"{model} w={w:g} k={k:g}: not every mesh reached the end", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump({"what": "error / bar of results with contact at n = 400 against n = 1600",
                   "meshes": MESHES, "cases": res}, fh, indent=1)


if __name__ == "__main__":
    main()
