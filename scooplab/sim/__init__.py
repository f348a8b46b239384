"""Simulated plants (PyBullet), registered by scene name.

Every plant honours one small interface, shared with the rig (`scooplab.hw`):
`reset(params, random_state) -> obs`, `observe() -> obs`, `apply(cmd)`, `advance()` (one control tick),
`truth() -> dict`, `bodies()` / `poses()` for drawing, `diverged() -> reason | None`, `close()`, and the
class attributes `PARAMS`, `obs_fields`, `truth_fields`.
"""

from __future__ import annotations

from scooplab.params import Param

# Scene name -> "module:Class", imported lazily so that `scooplab validate` never loads pybullet.
SCENES: dict[str, str] = {
    "tactile_ball": "scooplab.sim.tactile_ball:TactileBallPlant",
    "ddh_scoop": "scooplab.sim.ddh_scoop:DDHScoopPlant",
    "ddh_rig": "scooplab.hw.rig_plant:RigPlant",  # the real rig (or its emulation): same fields as ddh_scoop
}


def plant_class(scene: str):
    """The plant class registered for `scene` (imports its module)."""
    import importlib

    module, _, cls = SCENES[scene].partition(":")
    return getattr(importlib.import_module(module), cls)


def scene_params(scene: str) -> dict[str, Param]:
    """The parameters a scene declares."""
    return plant_class(scene).PARAMS
