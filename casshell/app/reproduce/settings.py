"""The settings of ``casshell reproduce``: meshes, widths and the stages' sizes (full and
``--quick``), and the constants its verdicts use."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Settings", "FULL", "QUICK", "MODELS", "FIG5_POINTS", "THICKNESSES"]


FIG5_POINTS = ((-2.0, 0.2), (-8.5, 0.5))
MODELS = ("large-bending", "classical")


@dataclass(frozen=True)
class Settings:
    n_solve: int
    n_trace: int
    n_critical: int
    widths: tuple
    critical_error: bool
    quick: bool
    trace_max_step: float = 0.04
    trace_levels: int = 3  # nested meshes of the Fig. 5g traces (1: no error bars)
    n_contact: int = 200
    # the mesh of the shape in contact drawn with its pressure (one trace more; fine
    # enough for the pressure's smoothing width, docs/model.md section 7b), 0: the
    # branch's own
    n_contact_shape: int = 400
    contact_widths: tuple = (0.5, 0.6, 0.7, 0.8, 0.9)
    n_modes: int = 200
    modes: int = 4
    modes_widths: tuple = (0.5, 0.7, 0.9)
    modes_every: int = 1
    solid_mesh: tuple = (256, 8)  # the 3D check's elements along x across
    solid_ks: tuple = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)  # t = 0.15, w = 0.2
    solid_ts: tuple = (0.15, 0.075, 0.0375)  # with k = 0.3 / t (eta fixed), w = 0.2
    solid_trace: tuple = ((0.5, 2.0, 5.0), (0.7, 2.0, 7.0))  # (w, k0, k1), step 0.25
    # the stages' seconds measured on this settings' run (benchmarks/results/reproduce*),
    # for the progress line's estimate of the time left
    expected: tuple = ()

    @property
    def expected_seconds(self) -> dict:
        return dict(self.expected)


FULL = Settings(n_solve=400, n_trace=400, n_critical=400,
                widths=(0.3, 0.5, 0.6, 0.7, 0.8, 0.9), critical_error=True,
                quick=False, modes_every=2,
                expected=(("Fig. 3 coefficients", 1.1), ("Fig. 5a-f solves", 1.7),
                          ("Fig. 5g branches", 5.8), ("fold and Maxwell curves, cusps", 22),
                          ("Fig. 5g with contact", 33), ("energy landscape", 7.3),
                          ("non-axisymmetric modes", 11), ("3D check of the shell theories", 40),
                          ("statements", 0.1), ("report", 0.1)))  # (seconds of a measured run)


QUICK = Settings(n_solve=200, n_trace=100, n_critical=100,
                 widths=(0.3, 0.5, 0.6, 0.7, 0.8, 0.9), critical_error=False,
                 quick=True, trace_max_step=0.08, trace_levels=1, n_contact=100, n_contact_shape=0,
                 contact_widths=(0.8, 0.9),
                 n_modes=120, modes=4, modes_widths=(0.5, 0.7, 0.9), modes_every=2,
                 solid_mesh=(128, 4), solid_ks=(1.0, 3.0, 5.0, 7.0, 8.0), solid_ts=(0.15, 0.075),
                 solid_trace=((0.5, 3.0, 5.0),),
                 expected=(("Fig. 3 coefficients", 1.4), ("Fig. 5a-f solves", 3.8),
                           ("Fig. 5g branches", 6), ("fold and Maxwell curves, cusps", 12),
                           ("Fig. 5g with contact", 8), ("energy landscape", 18),
                           ("non-axisymmetric modes", 12), ("3D check of the shell theories", 8),
                           ("statements", 0.1), ("report", 0.1)))


THICKNESSES = (0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25)

_NEAR_CONTACT = 1.5e-3  # a gap below 1 % of the thickness (0.15) is contact within the
#                        discretisation (the classical cusp's: +2.8e-4 at n = 200,
#                        -7.4e-4 at n = 400)
