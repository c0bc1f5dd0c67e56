"""Contact: traces with contact checked point by point, the closed-form pressure of a
sphere held by a rigid wall, and the command-line solve of the issue.

* Traces with contact, n = 400, one mesh: classical w = 0.8 (k = 0..12) and
  large-bending w = 0.9 (k up to the constriction limit): every point's shape through
  the independent geometric check (casshell.geometry.contact_check, on the stored
  unknowns), the folds, the contact events, the cost; the contact-free branch of the
  same width for comparison (its points that pass through themselves).
* The sphere (classical, t = 0.1, f = 1.1) held by the wall its undeformed outer face
  touches: contact pressure against the closed form at n = 50 ... 400, observed order.
* `casshell solve volvox --model classical --set w=0.8 --set k=8 --contact --out FILE`.
* With and without contact, w = 0.6 and 0.8, both models, k = 0..8 (``--compare``):
  the folds and Maxwell points with error bars (contact: two meshes, n and n/2; without:
  the default three), d and E at k = 8, and the cost per point of one-mesh traces at
  n (the contact-free one the fastest of three).

Run:  python benchmarks/contact.py [--n N] [--all-widths] [--compare] [--out FILE]
Writes benchmarks/results/contact.json.
"""
import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _p in (Path(__file__).resolve().parents[1], Path(__file__).resolve().parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import numpy as np  # noqa: E402

import casshell  # noqa: E402
from accuracy import machine_info, write_results  # noqa: E402
from casshell.continuation.contact import ContactSystem  # noqa: E402
from casshell.continuation.core import Continuer, State  # noqa: E402
from casshell.continuation.system import ShellSystem  # noqa: E402
from casshell.discrete.contact import ContactGeometry, Gap  # noqa: E402
from casshell.discrete.layout import Layout  # noqa: E402
from casshell.geometry import contact_check, deformed_thickness  # noqa: E402
from casshell.problem.contact import ContactSpec  # noqa: E402
from casshell.problem.models import get_model  # noqa: E402
from casshell.problem.scenes import get_scene  # noqa: E402
from casshell.problem.scenes.sphere import sphere_in_wall_pressure  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
CASES = (("classical", 0.8), ("large-bending", 0.9))


def checked(br) -> dict:
    """The independent geometric check of every stored shape of a branch."""
    sc, lay = br.scene, Layout(br.n)
    z_end = float(sc.midline(float(br.nodes[-1]))[1])
    gaps, crossing = [], 0
    for pt, (x, _lam) in zip(br.points, br.states):
        p = sc.resolve({}, w=float(br.params["w"]), k=pt.value)
        g = sc.evaluate(br.nodes, p)
        h = deformed_thickness(p["t"], g["f0s"], g["f0phi"])
        chk = contact_check(lay.split(x).rt, lay.deformed_z(br.nodes, x, z_end), h)
        gaps.append(chk["min_gap"])
        crossing += chk["self_intersects"]
    return {"points": len(br.points), "min_gap": float(min(gaps)), "crossing_points": crossing,
            "points_below_zero": int(sum(v < 0 for v in gaps))}


def traces(n: int, cases=CASES) -> dict:
    out = {}
    for model, w in cases:
        t = time.perf_counter()
        br = casshell.trace("volvox", model, "k", 0.0, 12.0,
                            params={"w": w}, n=n, levels=1, contact=True,
                            progress=False)
        sec = time.perf_counter() - t
        free = casshell.trace("volvox", model, "k", 0.0, 12.0, params={"w": w}, n=n, levels=1,
                              progress=False, contact=False)
        ev = br.contact["events"]
        out[f"{model} w={w:g}"] = {
            "seconds": sec, "stopped": br.stopped, "check": checked(br),
            "folds": [{"k": f.value, "d": f.d} for f in br.folds],
            "events": len(ev), "first_contact": next(({"k": e["value"], "d": e["d"]}
                                                      for e in ev if e["kind"] == "contact"), None),
            "largest_in_contact": max(c["in_contact"] for c in br.contact["points"]),
            "stable_in_contact": all(p.n_negative == 0 for p, c in zip(br.points, br.contact["points"])
                                     if c["in_contact"] and p.d > 1.15),
            "without_contact": {"crossing_points": int(sum(p.self_intersects for p in free.points)),
                                "points": len(free.points),
                                "folds": [{"k": f.value, "d": f.d} for f in free.folds]}}
        r = out[f"{model} w={w:g}"]
        print(f"{model} w={w:g}: {sec:.1f} s, {r['check']['points']} points, min gap "
              f"{r['check']['min_gap']:.3g}, {r['check']['crossing_points']} crossing "
              f"(without contact: {r['without_contact']['crossing_points']} of "
              f"{r['without_contact']['points']}); folds {r['folds']}; first contact "
              f"{r['first_contact']}; {br.stopped}")
    return out


def _bar(value, err) -> list:
    return [float(value), float(err)]


def _summary(br, k_end: float) -> dict:
    """Folds, Maxwell points and the equilibria at k_end of a branch, with error bars."""
    from casshell.continuation.analysis import equilibria_at, maxwell_points

    folds = [{"k": _bar(f.value, f.error.value), "d": _bar(f.d, f.error.d)} for f in br.folds]
    maxw = [{"k": _bar(m.value, m.error.value), "energy": _bar(m.energy, m.error.energy),
             "d_from": m.d_from, "d_to": m.d_to} for m in maxwell_points(br)]
    if br.contact is None:
        at = [{"d": _bar(e.d, e.error.d), "energy": _bar(e.energy, e.error.energy),
               "n_negative": e.n_negative, "self_intersects": e.self_intersects,
               "min_gap": e.min_gap} for e in equilibria_at(br, k_end)]
    else:  # the trace ends at k_end; its coarse level too: the difference as error bar
        pt, lv = br.points[-1], (br.levels[0].points[-1] if br.levels else None)
        at = [{"d": _bar(pt.d, abs(pt.d - lv.d) if lv else float("nan")),
               "energy": _bar(pt.energy, abs(pt.energy - lv.energy) if lv else float("nan")),
               "n_negative": pt.n_negative, "self_intersects": pt.self_intersects,
               "min_gap": pt.min_gap, "in_contact": br.contact["points"][-1]["in_contact"]}]
        crossings = int(np.sum(np.diff(np.sign(br.values() - k_end)) != 0))
        at[0]["other_crossings_of_k_end"] = crossings
    return {"folds": folds, "maxwell": maxw, "at_k": at, "stopped": br.stopped}


def compare(n: int, widths=(0.6, 0.8), k_end: float = 8.0) -> dict:
    """With and without contact: folds, Maxwell points, d and E at k_end, cost per
    point (module docstring)."""
    out = {}
    for model in ("classical", "large-bending"):
        for w in widths:
            kw = dict(params={"w": w}, n=n, progress=False)
            free = casshell.trace("volvox", model, "k", 0.0, k_end, contact=False, **kw)
            withc = casshell.trace("volvox", model, "k", 0.0, k_end, levels=2, contact=True, **kw)
            free_times = []
            for _ in range(3):
                t = time.perf_counter()
                one = casshell.trace("volvox", model, "k", 0.0, k_end, levels=1, contact=False, **kw)
                free_times.append((time.perf_counter() - t) / len(one.points))
            t = time.perf_counter()
            onec = casshell.trace("volvox", model, "k", 0.0, k_end, levels=1, contact=True, **kw)
            per_c = (time.perf_counter() - t) / len(onec.points)
            r = {"without": _summary(free, k_end), "with": _summary(withc, k_end),
                 "cost_per_point_ms": {"without": 1e3 * min(free_times), "with": 1e3 * per_c,
                                       "ratio": per_c / min(free_times),
                                       "points": {"without": len(one.points),
                                                  "with": len(onec.points)}}}
            out[f"{model} w={w:g}"] = r
            print(f"{model} w={w:g}:")
            for key in ("without", "with"):
                q = r[key]
                print(f"  {key:8s} folds " + ", ".join(
                    f"k={f['k'][0]:.4f}±{f['k'][1]:.1e} d={f['d'][0]:.4f}" for f in q["folds"])
                    + "; Maxwell " + ", ".join(f"k={m['k'][0]:.4f}±{m['k'][1]:.1e}" for m in q["maxwell"])
                    + f"; at k={k_end:g}: " + ", ".join(
                        f"d={e['d'][0]:.6f}±{e['d'][1]:.1e} E={e['energy'][0]:.6f}±{e['energy'][1]:.1e}"
                        + f" gap {e['min_gap']:.2g}" + (" crossing" if e["self_intersects"] else "")
                        for e in q["at_k"]))
            c = r["cost_per_point_ms"]
            print(f"  cost per point {c['without']:.2f} ms without, {c['with']:.1f} ms with "
                  f"contact ({c['ratio']:.0f}x)")
    return out


def sphere() -> dict:
    sc, md, t, f = get_scene("sphere"), get_model("classical"), 0.1, 1.1
    wall = 1 + t / 2
    exact = sphere_in_wall_pressure("classical", t, f, 1.0, wall)
    rows = []
    for n in (50, 100, 200, 400):
        base = ShellSystem(sc, md, "f", sc.resolve({}, t=t, f=1.0, k0=1.0), n)
        geom = ContactGeometry(base.disc, base.nodes, ContactSpec(self_contact=False, axis=False,
                                                                  wall=wall))
        cs = ContactSystem(base, geom, [Gap("wall", i) for i in range(1, n)])
        w = cs.extend(np.append(base.kkt.z_from(base.disc.initial_guess(base.nodes),
                                                np.zeros(base.m)), 1.0))
        t0 = time.perf_counter()
        st = Continuer(cs, mu_scale=0.2).fixed(State(w, cs.evaluate(w), 0, 0.0), f)
        sec = time.perf_counter() - t0
        pr = cs.pressure(st.w)
        i = int(np.argmin(np.abs(base.nodes - np.pi / 2)))
        rows.append({"n": n, "pressure_equator": float(pr[i]), "closed_form": exact,
                     "relative_error": abs(pr[i] / exact - 1), "seconds": sec})
    for a, b in zip(rows[:-1], rows[1:]):
        b["observed_order"] = float(np.log2(a["relative_error"] / b["relative_error"]))
    for r in rows:
        print(f"sphere in a wall n={r['n']}: p = {r['pressure_equator']:.10f} vs "
              f"{r['closed_form']:.10f} (relative error {r['relative_error']:.2e}"
              + (f", order {r['observed_order']:.2f}" if "observed_order" in r else "") + ")")
    return {"rows": rows}


def cli() -> dict:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "sol.json"
        t = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "casshell.app.cli", "solve", "volvox",
                              "--model", "classical", "--set", "w=0.8", "--set", "k=8",
                              "--contact", "--out", str(out)], capture_output=True, text=True)
        sec = time.perf_counter() - t
        sol = casshell.Solution.load(out)
    r = {"exit": res.returncode, "seconds": sec, "converged": sol.converged,
         "self_intersects": sol.self_intersects, "min_gap": sol.min_gap, "d": sol.d,
         "energy": sol.energy, "in_contact": sol.contact["in_contact"],
         "force": sol.contact["force"], "max_pressure": float(np.max(sol.contact["pressure"])),
         "file_arrays": {k: len(v) for k, v in (("s", sol.s), ("rt", sol.rt), ("zt", sol.zt),
                                                ("thickness", sol.thickness),
                                                ("pressure", sol.contact["pressure"]))}}
    print(f"casshell solve --contact: exit {r['exit']}, {sec:.1f} s, d = {r['d']:.6f}, "
          f"E = {r['energy']:.6f}, {r['in_contact']} nodes in contact, min gap {r['min_gap']:.3g}")
    return r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(RESULTS / "contact.json"))
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--compare", action="store_true",
                    help="only the comparison with and without contact (w = 0.6, 0.8)")
    ap.add_argument("--all-widths", action="store_true",
                    help="trace both models at w = 0.5 ... 0.9 (a reliability run, minutes)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cases = tuple((m, w) for m in ("classical", "large-bending") for w in (0.5, 0.6, 0.7, 0.8, 0.9)) \
        if args.all_widths else CASES
    if args.compare:
        out = args.out if args.out != str(RESULTS / "contact.json") else str(RESULTS / "contact_compare.json")
        print("wrote", write_results({"machine": machine_info(), "n": args.n,
                                      "compare": compare(args.n)}, out, t0))
        return
    res = {"machine": machine_info(), "traces": traces(args.n, cases), "sphere": sphere(),
           "cli": cli()}
    print("wrote", write_results(res, args.out, t0))


if __name__ == "__main__":
    main()
