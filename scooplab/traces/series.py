"""Named time series of one logged trial, and where an experiment declares which ones its trials have.

A `TraceSpec` (an experiment's ``traces = "module:attr"``, `scooplab.registry.Experiment`) gives, for a trial of
its scenes, the series worth comparing (`Series`: times in s on the trial's own clock, values in `unit`, a
`group` naming the figure it goes in) and the scalar figures a reader checks by eye (`figures`). Without one,
every numeric field of the trial's `obs` channel is a series of its own group.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from scooplab.log.trial_log import TrialLog
from scooplab.log.units import unit_of


@dataclass
class Series:
    """One series: `t` (s, the trial's clock, strictly increasing) and `v` (in `unit`), drawn in `group`.
    `relative`: compared as the change from its value at the alignment event (a height whose zero differs
    between a rig's base frame and a scene's table)."""

    t: np.ndarray
    v: np.ndarray
    unit: str
    group: str
    relative: bool = False


class TraceSpec(Protocol):
    GROUPS: dict[str, str]  # group -> figure title, in drawing order

    def series(self, log: TrialLog) -> dict[str, Series]: ...

    def figures(self, series: dict[str, Series], t0: float, window: tuple[float, float],
                params: dict[str, Any]) -> dict[str, tuple[float, str]]: ...


def field_series(log: TrialLog, name: str, channels: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray] | None:
    """(time_s, values) of field `name` from the first channel that has it (those in `channels` first), or None."""
    order = [c for c in channels if c in log.channels] + [c for c in log.channels if c not in channels]
    for c in order:
        ch = log.channels[c]
        if name in ch.fields and len(ch):
            return ch.time_s, ch.column(name)
    return None


class ObsSpec:
    """The default: every field of the `obs` channel, one group each."""

    GROUPS: dict[str, str] = {}

    def series(self, log: TrialLog) -> dict[str, Series]:
        obs = log.channels.get("obs")
        if obs is None or not len(obs):
            return {}
        return {f: Series(obs.time_s, obs.column(f), unit_of(obs, f), f) for f in obs.fields if f != "t"}

    def figures(self, series, t0, window, params) -> dict[str, tuple[float, str]]:
        return {}


def spec_for(scene: str) -> TraceSpec:
    """The trace spec of the experiment that declares `scene`, else `ObsSpec`."""
    from scooplab import registry

    exp = registry.owner("scenes", scene)
    target = getattr(exp, "traces", None) if exp is not None else None
    return registry.load_object(target) if target else ObsSpec()
