"""Figures: traced branches (:mod:`.branches`) and single equilibria (:mod:`.shapes`).
matplotlib is imported on first drawing only."""
from .branches import bifurcation_diagram, energy_diagram, save
from .shapes import coefficient_figure, figure5, profile_figure, shape_figure

__all__ = ["bifurcation_diagram", "energy_diagram", "save", "coefficient_figure",
           "figure5", "profile_figure", "shape_figure"]
