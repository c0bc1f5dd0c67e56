"""Energy models, one per module, and their registry.

``classical`` (eq:edens2, :mod:`.classical`) and ``large-bending`` (eq:edensk,
:mod:`.large_bending`) are built in.  Another model is a subclass of
:class:`EnergyModel` in a file of its own, registered with :func:`register` (then known
by name to the API and the command line) or passed as an instance wherever a model is
taken.
"""
from __future__ import annotations

from ...errors import InputError
from .base import EnergyModel, quadratic_parts
from .classical import Classical
from .large_bending import LargeBending

__all__ = ["EnergyModel", "MODELS", "get_model", "register", "quadratic_parts",
           "Classical", "LargeBending"]

MODELS: dict[str, EnergyModel] = {}


def register(model: EnergyModel) -> EnergyModel:
    """Make ``model`` known by its name (an instance of an :class:`EnergyModel` subclass)."""
    if not isinstance(model, EnergyModel):
        raise InputError(f"register() takes an EnergyModel instance, not {type(model).__name__}")
    if model.name in MODELS and MODELS[model.name] is not model:
        raise InputError(f"an energy model named {model.name!r} is registered already")
    MODELS[model.name] = model
    return model


register(Classical())
register(LargeBending())


def get_model(model: str | EnergyModel) -> EnergyModel:
    """The energy model for a name, or the model itself."""
    if isinstance(model, EnergyModel):
        return model
    try:
        return MODELS[model]
    except (KeyError, TypeError):
        raise InputError(f"unknown model {model!r}; choose one of: {', '.join(MODELS)}") from None
