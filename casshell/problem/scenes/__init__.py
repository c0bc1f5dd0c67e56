"""Built-in scenes, looked up by name."""
from __future__ import annotations

from ...errors import InputError
from ..scene import Scene
from .sphere import sphere, sphere_exact
from .twocap import two_cap
from .volvox import volvox

__all__ = ["SCENES", "get_scene", "sphere", "sphere_exact", "two_cap", "volvox"]

SCENES: dict[str, Scene] = {sc.name: sc for sc in (sphere, volvox, two_cap)}


def get_scene(scene: str | Scene) -> Scene:
    """The scene object for a name (or the scene itself)."""
    if isinstance(scene, Scene):
        return scene
    try:
        return SCENES[scene]
    except KeyError:
        raise InputError(
            f"unknown scene {scene!r}; built-in scenes: {', '.join(SCENES)}") from None
