"""Controllers: pure step functions, registered by name. None imports a simulator or a driver."""

from __future__ import annotations

from typing import Any

from scooplab.controllers.base import Controller, Phase
from scooplab.controllers.predictive import Predictive
from scooplab.controllers.reactive import Reactive

REGISTRY: dict[str, type[Controller]] = {c.name: c for c in (Predictive, Reactive)}


def make(name: str, params: dict[str, Any]) -> Controller:
    """A fresh controller; `params` holds the merged trial parameters (its own and the scene's)."""
    return REGISTRY[name](params)


__all__ = ["Controller", "Phase", "REGISTRY", "make"]
