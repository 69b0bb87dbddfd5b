"""Scenes by name. ``make_case("dam-break", dim=2, l0=0.00365)`` resolves a case."""

from __future__ import annotations

from typing import Any

from mpscupy.errors import InputError
from mpscupy.scenes.base import Case, Initial, Scene
from mpscupy.scenes.dam_break import DamBreak
from mpscupy.scenes.droplet import Droplet
from mpscupy.scenes.hydrostatic import Hydrostatic
from mpscupy.scenes.impinging_jets import ImpingingJets

SCENES: dict[str, Scene] = {}


def register(scene: Scene) -> Scene:
    SCENES[scene.name] = scene
    return scene


for _s in (Hydrostatic(), DamBreak(), Droplet(), ImpingingJets()):
    register(_s)


def get_scene(name: str) -> Scene:
    """The scene called ``name``; an unknown name is an InputError listing the known ones."""
    try:
        return SCENES[name]
    except KeyError:
        raise InputError(f"unknown scene {name!r}; choose one of {', '.join(sorted(SCENES))}") from None


def make_case(name: str, values: dict[str, Any] | None = None, **kwargs: Any) -> Case:
    """Resolve scene ``name`` with parameter values (a dict and/or keywords)."""
    scene = get_scene(name)
    merged = {**(values or {}), **kwargs}
    return Case(scene=scene, params=scene.resolve(merged), overrides=merged)


__all__ = ["SCENES", "Case", "Initial", "Scene", "get_scene", "make_case", "register"]
