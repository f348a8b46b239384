"""Buffers a trial's channels in preallocated numpy arrays; the encoders run once, at the end.

The recorder knows channels, fields and events, nothing about papers or scenes. `record` is on the hot path
(once per channel per control tick): one row assignment into a preallocated array, no allocation.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scooplab.log.trial_log import Body, Channel, Event, TrialLog
from scooplab.log.units import declared


class Recorder:
    """Collects per-tick rows and events for one trial.

    Args:
        channels: name -> field names; each channel may be recorded at its own ticks. Declared `Fields`
            (`scooplab.log.units`) bring their units, labels and state names into the log.
        capacity: most rows any channel will get (the trial's tick budget).
        control_timestep_s: seconds per tick, for the time column.
    """

    def __init__(self, channels: dict[str, tuple[str, ...]], capacity: int, control_timestep_s: float):
        self.dt = control_timestep_s
        self.fields = dict(channels)
        self._declared = {k: declared(f) for k, f in channels.items()}
        self._values = {k: np.empty((capacity, len(f))) for k, f in channels.items()}
        self._ticks = {k: np.empty(capacity, dtype=np.int64) for k in channels}
        self._n = dict.fromkeys(channels, 0)
        self.events: list[Event] = []

    def record(self, channel: str, tick: int, row) -> None:
        """Append one row (a sequence of floats in the channel's field order) at `tick`."""
        i = self._n[channel]
        self._values[channel][i] = row
        self._ticks[channel][i] = tick
        self._n[channel] = i + 1

    def event(self, tick: int, kind: str, detail: dict[str, Any]) -> None:
        self.events.append(Event(tick=tick, time_s=tick * self.dt, kind=kind, detail=detail))

    def finish(self, meta: dict[str, Any], geometry: list[Body], attachments: dict[str, bytes],
               scenery: list[Body] = ()) -> TrialLog:
        """The TrialLog of everything recorded (arrays trimmed to their length, not copied twice)."""
        channels = {}
        for k, fields in self.fields.items():
            n = self._n[k]
            tick = self._ticks[k][:n].copy()
            units, labels, states = self._declared[k]
            channels[k] = Channel(fields=tuple(fields), tick=tick, time_s=tick * self.dt,
                                  values=self._values[k][:n].copy(), units=units, labels=labels, states=states)
        return TrialLog(meta=meta, channels=channels, events=list(self.events), geometry=geometry,
                        attachments=attachments, scenery=list(scenery))
