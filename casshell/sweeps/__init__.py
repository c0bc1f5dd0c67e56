"""Parameter sweeps: traces over grids of scene parameters on Dask, resumable from a
checkpoint store, collected in a labelled xarray Dataset (netCDF).  See
:func:`casshell.sweeps.runner.sweep`."""
from .grid import parse_range
from .runner import Sweep, load_sweep, sweep

__all__ = ["sweep", "load_sweep", "Sweep", "parse_range"]
