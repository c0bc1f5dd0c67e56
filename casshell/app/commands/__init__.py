"""The command line's commands, one module each (:mod:`casshell.app.cli` builds the parser).

Every module ``casshell.app.commands.<name>`` has ``arguments(parser)``, which adds the
command's options, and ``run(args) -> int``, which does the work and returns the exit
status.  A module imports what its command needs, and only it: the parser imports
the module of the command being run alone (``casshell solve`` does not load what
``casshell sweep`` or the plots need).
"""
from __future__ import annotations

__all__ = ["COMMANDS", "module_name"]

#: (command, one-line help), in the order of ``casshell --help``
COMMANDS: tuple[tuple[str, str], ...] = (
    ("solve", "one equilibrium: extrapolated energy and d with error bars"),
    ("trace", "follow equilibria in one parameter: folds, stability, Maxwell points"),
    ("equilibria", "all the equilibria at given parameters (deflation), with stability and "
                   "error bars"),
    ("stability", "stability against non-axisymmetric modes m of an equilibrium, or along a "
                  "branch in k (--trace)"),
    ("solve3d", "the 3D incompressible neo-Hookean body: d and energy with error bars and "
                "stability, against the shell theories"),
    ("animate", "the inversion as a movie (.gif, .mp4): shapes beside the (k, d) diagram, "
                "along the lowest-energy or the quasistatic path"),
    ("critical-width", "bend width where the (k, d) curve becomes multivalued"),
    ("folds", "the fold curve in two parameters and its cusp"),
    ("fit", "which parameters (and which theory) give a measured midline: fitted values "
            "with intervals, residual, identifiability"),
    ("sweep", "trace over a grid of parameters on Dask (resumable; netCDF out)"),
    ("phase", "phase diagram of a sweep file (coexisting equilibria, folds, Maxwell points)"),
    ("reproduce", "rebuild the paper's Volvox results (section IV, Fig. 3) and a report"),
    ("bench", "run a benchmark script of the source checkout (benchmarks/)"),
    ("cache", "the disk cache of compiled kernels ($CASSHELL_CACHE)"),
    ("scenes", "list the built-in scenes and their parameters"),
)


def module_name(command: str) -> str:
    """The module of a command (``critical-width``: ``casshell.app.commands.critical_width``)."""
    return f"{__name__}.{command.replace('-', '_')}"
