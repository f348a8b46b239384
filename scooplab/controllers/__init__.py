"""Controllers: pure step functions, registered by name. None imports a simulator or a driver."""

from __future__ import annotations

from typing import Any

from scooplab.controllers.base import Controller, Phase
from scooplab.controllers.direct_pinch import DirectPinch
from scooplab.controllers.predictive import Predictive
from scooplab.controllers.reactive import Reactive
from scooplab.controllers.scooping import Scooping

REGISTRY: dict[str, type[Controller]] = {c.name: c for c in (Predictive, Reactive, Scooping, DirectPinch)}


def for_scene(scene: str) -> dict[str, type[Controller]]:
    """The controllers that drive `scene` (whose observations and commands they speak)."""
    return {name: c for name, c in REGISTRY.items() if scene in c.SCENES}


def make(name: str, params: dict[str, Any]) -> Controller:
    """A fresh controller; `params` holds the merged trial parameters (its own and the scene's)."""
    return REGISTRY[name](params)


__all__ = ["Controller", "Phase", "REGISTRY", "for_scene", "make"]
