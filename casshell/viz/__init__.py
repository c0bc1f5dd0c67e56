"""Figures: traced branches (:mod:`.branches`) and single equilibria (:mod:`.shapes`).
matplotlib is imported on first drawing only.  Importing it registers the figures of
the results' rich display (:mod:`.display`)."""
from . import display  # (registers the notebook figures)
from .branches import bifurcation_diagram, energy_diagram, save
from .shapes import coefficient_figure, figure5, profile_figure, shape_figure

__all__ = ["display", "bifurcation_diagram", "energy_diagram", "save", "coefficient_figure",
           "figure5", "profile_figure", "shape_figure"]
