"""``casshell reproduce``: rebuild section IV of the paper (and Fig. 3) with a report.

Stages, each timed and announced with an overall progress line (stage i of N, elapsed,
time left):

1. Fig. 3, the coefficient functions of eta (eq:coeffs, eq:coeffs2);
2. Fig. 5a-f: the two invagination stages (kb = -2, w = 0.2) and (kb = -8.5, w = 0.5),
   both models, with energies, their split, d and error estimates;
3. Fig. 5g: (k, d) branches for w = 0.3 ... 0.9, both models, with folds, stability
   and Maxwell points;
4. the fold curves of both models in (w, k), their cusps (the critical widths w* and
   w0*), the Maxwell curves and the cusps as t varies: the phase diagram;
5. Fig. 5g with contact, the critical widths with contact;
6. the bistable region as an energy landscape; 7. the non-axisymmetric modes along the
   branches; 8. the shell theories against the 3D body (stages 6-8 in a second process
   beside 1-5 when the machine has two cores);
9. checks of the paper's statements, each with the numbers behind it;
10. ``report.md``, ``report.html`` (figures embedded) and ``results.json``.

``quick`` uses coarse meshes and looser tolerances (for smoke tests and CI); the
numbers are then rougher, and the report says so.  Modules: :mod:`.settings`,
:mod:`.paper`, :mod:`.withcontact`, :mod:`.extensions`, :mod:`.statements`,
:mod:`.writeup`, :mod:`.runner`.
"""
from __future__ import annotations

import platform
import time
from dataclasses import asdict
from pathlib import Path

from ...files import check_folder
from ...results import versions, write_json
from ...viz import save as save_figure
from ...viz.phase import fold_curve_diagram
from . import extensions, paper, withcontact
from .runner import Lanes
from .settings import FULL, QUICK, Settings
from .statements import paper_statements
from .writeup import write_report

__all__ = ["Settings", "FULL", "QUICK", "reproduce", "STAGES"]

STAGES = ("Fig. 3 coefficients", "Fig. 5a-f solves", "Fig. 5g branches",
          "fold and Maxwell curves, cusps", "Fig. 5g with contact", "energy landscape",
          "non-axisymmetric modes", "3D check of the shell theories", "statements", "report")
_SIDE = (("energy landscape", extensions.landscape),
         ("non-axisymmetric modes", extensions.modes),
         ("3D check of the shell theories", extensions.solid))


def reproduce(out: str | Path = "casshell-out", quick: bool = False,
              progress: bool | None = True, jobs: int | None = None) -> dict:
    """Run every stage into ``out``; returns the results written to results.json.
    ``progress``: the stage lines and the stages' bars (None: the lines, and bars only
    on a terminal or in a notebook; False: nothing); ``jobs``: processes (None: two
    where the machine has two cores, else one)."""
    st = QUICK if quick else FULL
    out = check_folder(out)  # before any computation: the folders exist and take files
    check_folder(out / "branches")
    t0 = time.perf_counter()
    lanes = Lanes(list(STAGES), st.expected_seconds, _SIDE, (out, st, False),
                  progress is not False, jobs)
    try:
        lanes.start_side()
        with lanes.stage("Fig. 3 coefficients"):
            fig3 = paper.fig3(out)
        with lanes.stage("Fig. 5a-f solves"):
            fig5 = paper.fig5(out, st, progress)
        with lanes.stage("Fig. 5g branches"):
            fig5g = paper.fig5g(out, st, progress)
        with lanes.stage("fold and Maxwell curves, cusps"):
            phase = paper.phase(out, st, fig5g)
            crit = paper.critical(phase)
        with lanes.stage("Fig. 5g with contact"):
            contact = withcontact.branches_with_contact(out, st, progress, fig5g,
                                                        fig5g.pop("_objects"))
            contact["cusp_states"] = paper.cusp_gaps(crit, st.n_contact)
            contact["critical_with_contact"] = {
                m: withcontact.critical_bar(m, crit[m]["w"], st.n_contact,
                                            1e-6 if not st.quick else 1e-4)
                for m, q in contact["cusp_states"].items()
                if q["min_gap"] < withcontact._NEAR_CONTACT}
            contact["verdicts"] = withcontact.verdicts(contact, crit, fig5g)
            curves, maxwell, constriction, cusps_t = phase.pop("_draw")  # with where contact starts
            starts = {m: [(float(w), r["first_contact"]["k"]) for w, r in rs.items()
                          if r["first_contact"]] for m, rs in contact["branches"].items()}
            save_figure(fold_curve_diagram(curves, maxwell, constriction, cusps_in=cusps_t,
                                           contact_starts=starts), phase["figure"])
        side = lanes.finish_side()
        with lanes.stage("statements"):
            statements = paper_statements(fig3, fig5, fig5g, crit)
        timing = {name: lanes.timing[name] for name in STAGES if name in lanes.timing}
        with lanes.stage("report"):
            md, ht = write_report(out, st, fig3, fig5, fig5g, crit, statements, timing,
                                  time.perf_counter() - t0, phase, contact,
                                  side["energy landscape"], side["non-axisymmetric modes"],
                                  side["3D check of the shell theories"])
    finally:
        lanes.close()
    timing = {name: lanes.timing[name] for name in STAGES if name in lanes.timing}
    results = {"settings": asdict(st), "versions": versions(), "platform": platform.platform(),
               "fig3": fig3, "fig5": {k: v for k, v in fig5.items() if k != "_objects"},
               "fig5g": fig5g, "critical_widths": crit, "fold_curves": phase,
               "contact": contact, "landscape": side["energy landscape"],
               "modes": side["non-axisymmetric modes"],
               "solid3d": side["3D check of the shell theories"],
               "statements": statements, "timing_seconds": timing,
               "wall_seconds": time.perf_counter() - t0, "parallel": lanes.parallel,
               "report": [str(md), str(ht)]}
    write_json(out / "results.json", results)
    return results
