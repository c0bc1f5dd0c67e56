"""Non-axisymmetric stability (the public names in one place): :func:`stability`,
:func:`stability_along` and their results (:mod:`casshell.azimuthal.api`), the mode
system (:mod:`casshell.azimuthal.system`), one mode's spectrum
(:mod:`casshell.azimuthal.spectrum`) and the node functions of the models' general
densities (:mod:`casshell.azimuthal.density`)."""
from __future__ import annotations

from .api import (MODES_PER_INTERVAL, BranchStability, Stability, _first_unstable, max_mode,
                  stability, stability_along)
from .spectrum import ModeSpectrum, mode_spectrum
from .system import MOVE_LIMIT, SHAPE_LIMIT, ModeSystem, rigid_motions, system_of

__all__ = ["stability", "stability_along", "Stability", "BranchStability", "ModeSpectrum",
           "ModeSystem", "mode_spectrum", "rigid_motions", "system_of", "max_mode",
           "MODES_PER_INTERVAL", "SHAPE_LIMIT", "MOVE_LIMIT"]
